"""TVGD fingertip force labels and the FSR sensor model.

A label file ``tactile/pcdXXXXcpos_force.txt`` has 5 lines per grasp: the 4 corners ``x y`` of a
positive rectangle, then ``left right``, the two fingertip sensor voltages.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..grasp import GraspRectangles
from ._text import group_rows, read_number_rows
from .atomic import write_text_atomic
from .errors import DataFormatError


@dataclass(frozen=True)
class FSRModel:
    """Force-sensing resistor read-out U = k * F + b, and the network target (U - offset) / scale.

    Defaults are the TVGD paper's calibration (k = -0.126 V/N, b = 5.084 V); pass your own
    sensor's constants through the config.
    """

    k: float = -0.126
    b: float = 5.084
    target_offset: float = 2.5
    target_scale: float = 2.5

    def volts_to_newtons(self, u):
        return (np.asarray(u, dtype=np.float64) - self.b) / self.k

    def newtons_to_volts(self, f):
        return self.k * np.asarray(f, dtype=np.float64) + self.b

    def volts_to_target(self, u):
        return (np.asarray(u, dtype=np.float64) - self.target_offset) / self.target_scale

    def target_to_volts(self, t):
        return np.asarray(t, dtype=np.float64) * self.target_scale + self.target_offset

    def target_to_newtons(self, t):
        return self.volts_to_newtons(self.target_to_volts(t))


def force_label_path(cpos_path) -> Path:
    """``root/pcd0100cpos.txt`` -> ``root/tactile/pcd0100cpos_force.txt``."""
    p = Path(cpos_path)
    return p.parent / "tactile" / f"{p.stem}_force.txt"


def read_force_labels(path, volt_range: tuple[float, float] = (0.0, 6.0)):
    """Force-labelled grasps: corners ``(N, 4, 2)`` and voltages ``(N, 2)``; NaN groups skipped.

    Returns ``(corners, volts, n_skipped)``.
    """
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
                                        f"range [{volt_range[0]:g}, {volt_range[1]:g}] V", lineno + 4)
        corners.append(block[:4])
        volts.append(u)
    if skipped:
        warnings.warn(f"{path}: skipped {skipped} force-labelled grasp(s) containing NaN", stacklevel=2)
    return np.array(corners).reshape(-1, 4, 2), np.array(volts).reshape(-1, 2), skipped


def attach_forces(rectangles: GraspRectangles, corners, volts, path, tolerance: float = 0.5) -> GraspRectangles:
    """Copy each labelled grasp's voltages onto the positive rectangle with the same corners.

    A labelled grasp that matches no rectangle means the two files do not belong together: error.
    """
    forces = rectangles.forces.copy()
    for i, (c, u) in enumerate(zip(corners, volts)):
        dist = np.abs(rectangles.corners - c).max(axis=(1, 2)) if len(rectangles) else np.array([])
        if len(dist) == 0 or dist.min() > tolerance:
            raise DataFormatError(path, f"force-labelled grasp {i + 1} (corners starting {c[0].tolist()}) "
                                        "matches no rectangle of the cpos file")
        forces[int(dist.argmin())] = u
    return GraspRectangles(rectangles.corners, forces)


def write_force_labels(path, rectangles: GraspRectangles) -> None:
    """Write the rectangles that carry a force label in the TVGD 5-lines-per-grasp layout."""
    lines = []
    for corners, u in zip(rectangles.corners, rectangles.forces):
        if not np.isfinite(u).all():
            continue
        lines += [f"{x:.3f} {y:.3f}" for x, y in corners]
        lines.append(f"{u[0]:.4f} {u[1]:.4f}")
    write_text_atomic(path, "\n".join(lines) + "\n")
