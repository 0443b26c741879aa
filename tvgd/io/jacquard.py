"""The Jacquard dataset layout: ``N_<id>_RGB.png``, ``N_<id>_perfect_depth.tiff``, ``N_<id>_grasps.txt``.

Each grasp line is ``x;y;theta_deg;opening;jaw``. Jacquard measures theta clockwise on the image,
so ``phi = -theta``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..grasp import GraspRectangles
from ._text import read_number_rows
from .atomic import write_text_atomic
from .cornell import check_inside_image
from .errors import DataFormatError
from .images import check_same_size, read_depth, read_rgb

_GRASPS = re.compile(r"^(\d+)_(.+)_grasps\.txt$")


def read_jacquard_grasps(path, image_shape: tuple | None = None) -> GraspRectangles:
    """Grasps of a ``_grasps.txt`` file; with ``image_shape``, one entirely outside the image is an error."""
    path = Path(path)
    rows = read_number_rows(path, 5, sep=";")
    if not rows:
        raise DataFormatError(path, "empty grasp file")
    arr = np.array([r[1] for r in rows])
    bad = ~np.isfinite(arr).all(axis=1) | (arr[:, 3] <= 0) | (arr[:, 4] <= 0)
    if bad.any():
        lineno = rows[int(np.argmax(bad))][0]
        raise DataFormatError(path, "grasp with a non-finite value or a non-positive opening / jaw", lineno)
    rects = GraspRectangles.from_params(arr[:, :2], -np.radians(arr[:, 2]), arr[:, 3], arr[:, 4])
    if image_shape is not None:
        for (lineno, _), corners in zip(rows, rects.corners):
            check_inside_image(corners, image_shape, path, lineno)
    return rects


def write_jacquard_grasps(path, rectangles: GraspRectangles) -> None:
    c, a, o, j = rectangles.centers, rectangles.angles, rectangles.openings, rectangles.jaws
    write_text_atomic(path, "".join(f"{ci[0]:.3f};{ci[1]:.3f};{-np.degrees(ai):.4f};{oi:.3f};{ji:.3f}\n"
                                    for ci, ai, oi, ji in zip(c, a, o, j)))


@dataclass(frozen=True)
class JacquardSample:
    name: str
    object_id: str
    rgb: Path
    depth: Path
    grasps: Path


def find_jacquard_samples(root, depth: str = "perfect_depth") -> list[JacquardSample]:
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, "Jacquard dataset folder not found")
    samples = []
    for g in sorted(root.rglob("*_grasps.txt")):
        m = _GRASPS.match(g.name)
        if not m:
            continue
        view, obj = m.groups()
        rgb, dep = g.with_name(f"{view}_{obj}_RGB.png"), g.with_name(f"{view}_{obj}_{depth}.tiff")
        for p, what in ((rgb, "RGB image"), (dep, "depth image")):
            if not p.is_file():
                raise DataFormatError(g, f"grasp file has no {what} beside it (expected {p.name})")
        samples.append(JacquardSample(f"{obj}/{view}", obj, rgb, dep, g))
    if not samples:
        raise DataFormatError(root, "no N_<id>_grasps.txt files found")
    return samples


def load_jacquard_sample(sample: JacquardSample) -> dict:
    rgb = read_rgb(sample.rgb)
    depth = read_depth(sample.depth)
    check_same_size(rgb, depth, sample.rgb, sample.depth)
    return {"name": sample.name, "rgb": rgb, "depth": depth,
            "positives": read_jacquard_grasps(sample.grasps, image_shape=rgb.shape), "nan_skipped": 0}
