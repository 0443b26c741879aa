"""Datasets: HDF5 builders, torch Datasets, the LightningDataModules (grasp images, grasp patches)
and splits.

The torch / Lightning parts are imported on first use, so that dataset-building worker
processes start without importing torch.
"""

from importlib import import_module

from .build import BuildSettings, build_grasp_dataset, read_object_map
from .synthetic import synthetic_box_scene, write_synthetic_cornell

_LAZY = {"GraspDataModule": ".datamodule", "GraspH5Dataset": ".hdf5", "open_grasp_file": ".hdf5",
         "normalise_batch": ".hdf5", "save_dataset_preview": ".preview", "Split": ".splits", "collate_grasps": ".hdf5",
         "split_images": ".splits", "PatchDataModule": ".patches"}

__all__ = ["BuildSettings", "build_grasp_dataset", "read_object_map",
           "synthetic_box_scene", "write_synthetic_cornell", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
