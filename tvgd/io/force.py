"""TVGD fingertip force labels and the FSR sensor model.

A label file ``tactile/pcdXXXXcpos_force.txt`` has 5 lines per grasp: the 4 corners ``x y`` of a
positive rectangle, then ``left right``, the two fingertip sensor voltages.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..grasp import GraspRectangles
from ..tactile.fsr import FSRModel
from ._text import group_rows, read_number_rows
from .atomic import write_text_atomic
from .errors import DataFormatError


def force_label_path(cpos_path) -> Path:
    """``root/pcd0100cpos.txt`` -> ``root/tactile/pcd0100cpos_force.txt``."""
    p = Path(cpos_path)
    return p.parent / "tactile" / f"{p.stem}_force.txt"


def read_force_labels(path, volt_range: tuple[float, float] | None = None):
    """Force-labelled grasps: corners ``(N, 4, 2)`` and voltages ``(N, 2)``; NaN groups skipped.

    Voltages outside ``volt_range`` (default: ``FSRModel().voltage_range()``, the read-outs of 0 N
    to the sensor's maximum force) are an error. Returns ``(corners, volts, n_skipped)``.
    """
    volt_range = FSRModel().voltage_range() if volt_range is None else volt_range
    path = Path(path)
    rows = read_number_rows(path, 2)
    if not rows:
        raise DataFormatError(path, "empty force label file")
    corners, volts, skipped = [], [], 0
    for lineno, block, has_nan in group_rows(path, rows, 5, "4 corner lines + 1 voltage line per grasp"):
        if has_nan:
            skipped += 1
            continue
        u = block[4]
        if not (volt_range[0] <= u.min() and u.max() <= volt_range[1]):
            raise DataFormatError(path, f"fingertip voltages {u[0]:g} {u[1]:g} outside the sensor's "
                                        f"range [{volt_range[0]:.4g}, {volt_range[1]:.4g}] V (the fsr.* "
                                        "settings: 0 N to fsr.max_force)", lineno + 4)
        corners.append(block[:4])
        volts.append(u)
    if skipped:
        warnings.warn(f"{path}: skipped {skipped} force-labelled grasp(s) containing NaN", stacklevel=2)
    return np.array(corners).reshape(-1, 4, 2), np.array(volts).reshape(-1, 2), skipped


def attach_forces(rectangles: GraspRectangles, corners, volts, path, tolerance: float = 0.5) -> GraspRectangles:
    """Copy each labelled grasp's voltages onto the positive rectangle with the same corners.

    A labelled grasp that matches no rectangle means the two files do not belong together: error.
    Two labels for one rectangle keep the later one, with a warning naming both.
    """
    labels = rectangles.volts.copy()
    labelled_by: dict[int, int] = {}
    for i, (c, u) in enumerate(zip(corners, volts)):
        dist = np.abs(rectangles.corners - c).max(axis=(1, 2)) if len(rectangles) else np.array([])
        if len(dist) == 0 or dist.min() > tolerance:
            raise DataFormatError(path, f"force-labelled grasp {i + 1} (corners starting {c[0].tolist()}) "
                                        "matches no rectangle of the cpos file")
        j = int(dist.argmin())
        if j in labelled_by:
            warnings.warn(f"{path}: force-labelled grasps {labelled_by[j] + 1} and {i + 1} both label rectangle "
                          f"{j + 1}; grasp {i + 1}'s voltages are used", stacklevel=2)
        labelled_by[j] = i
        labels[j] = u
    return GraspRectangles(rectangles.corners, labels)


def write_force_labels(path, rectangles: GraspRectangles) -> None:
    """Write the rectangles that carry a force label in the TVGD 5-lines-per-grasp layout."""
    lines = []
    for corners, u in zip(rectangles.corners, rectangles.volts):
        if not np.isfinite(u).all():
            continue
        lines += [f"{x:.3f} {y:.3f}" for x, y in corners]
        lines.append(f"{u[0]:.4f} {u[1]:.4f}")
    write_text_atomic(path, "\n".join(lines) + "\n")
