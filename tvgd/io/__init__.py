"""Readers and writers of every file format the project uses. Bad files raise ``DataFormatError``."""

from .atomic import atomic_path, write_text_atomic
from .cornell import (CornellSample, find_cornell_samples, load_cornell_sample, read_cornell_rectangles,
                      write_cornell_rectangles, write_cornell_sample)
from .errors import DataFormatError
from .force import FSRModel, attach_forces, force_label_path, read_force_labels, write_force_labels
from .images import read_depth, read_rgb, write_depth, write_rgb
from .jacquard import (JacquardSample, find_jacquard_samples, load_jacquard_sample, read_jacquard_grasps,
                       write_jacquard_grasps)
from .pcd import inpaint_depth, pcd_to_depth, read_pcd

__all__ = [
    "DataFormatError", "atomic_path", "write_text_atomic", "FSRModel",
    "CornellSample", "find_cornell_samples", "load_cornell_sample", "read_cornell_rectangles",
    "write_cornell_rectangles", "write_cornell_sample",
    "attach_forces", "force_label_path", "read_force_labels", "write_force_labels",
    "read_rgb", "read_depth", "write_rgb", "write_depth",
    "JacquardSample", "find_jacquard_samples", "load_jacquard_sample", "read_jacquard_grasps",
    "write_jacquard_grasps", "read_pcd", "pcd_to_depth", "inpaint_depth",
]
