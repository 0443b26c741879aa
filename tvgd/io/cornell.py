"""The Cornell grasp dataset layout, optionally with TVGD force labels.

``pcdXXXXr.png`` RGB, ``pcdXXXXd.tiff`` float32 depth (metres), ``pcdXXXXcpos.txt`` /
``pcdXXXXcneg.txt`` rectangles (4 lines ``x y`` each), ``tactile/pcdXXXXcpos_force.txt`` forces.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..grasp import GraspRectangles
from ._text import group_rows, read_number_rows
from .atomic import write_text_atomic
from .errors import DataFormatError, SettingsError
from ..tactile.fsr import FSRModel
from .force import attach_forces, force_label_path, read_force_labels, write_force_labels
from .images import check_same_size, read_depth, read_rgb, write_depth, write_rgb

_CPOS = re.compile(r"^(pcd\d+)cpos\.txt$")


def read_cornell_rectangles(path, allow_empty: bool = False,
                            image_shape: tuple | None = None) -> tuple[GraspRectangles, int]:
    """Rectangles of a ``cpos`` / ``cneg`` file and the number of groups skipped for NaN.

    A group with a NaN is dropped as a whole, so the following rectangles keep their corners.
    With ``image_shape`` (rows, cols), a rectangle that lies entirely outside the image is an error.
    """
    path = Path(path)
    rows = read_number_rows(path, 2)
    if not rows and not allow_empty:
        raise DataFormatError(path, "empty rectangle file")
    kept, skipped = [], 0
    for lineno, block, has_nan in group_rows(path, rows, 4, "4 corner lines per rectangle"):
        if has_nan:
            skipped += 1
            continue
        check_rectangle_shape(block, path, lineno)
        if image_shape is not None:
            check_inside_image(block, image_shape, path, lineno)
        kept.append(block)
    if skipped:
        warnings.warn(f"{path}: skipped {skipped} rectangle(s) containing NaN", stacklevel=2)
    return GraspRectangles(np.array(kept).reshape(-1, 4, 2)), skipped


def write_cornell_rectangles(path, rectangles: GraspRectangles) -> None:
    text = "".join(f"{x:.3f} {y:.3f}\n" for c in rectangles.corners for x, y in c)
    write_text_atomic(path, text)


MAX_CORNER = 1e5        # px: no camera image is this large; beyond it a corner is not a pixel coordinate
MIN_AREA = 1.0          # px^2: a rectangle must cover at least a pixel


def check_rectangle_shape(corners: np.ndarray, path, lineno: int) -> None:
    """Four corners that can be a grasp: pixel coordinates (|x|, |y| <= ``MAX_CORNER``), a convex
    quadrilateral in corner order (no self-crossing: every turn the same way) and an area of at
    least ``MIN_AREA``."""
    c = np.asarray(corners, dtype=np.float64)
    if np.abs(c).max() > MAX_CORNER:
        raise DataFormatError(path, f"rectangle corner at {np.abs(c).max():.4g} px: not a pixel coordinate "
                                    f"(at most {MAX_CORNER:g})", lineno)
    edges = np.roll(c, -1, axis=0) - c
    turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    area = abs(float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]))) / 2
    if area < MIN_AREA:
        raise DataFormatError(path, f"rectangle has an area of {area:.3g} px^2 (at least {MIN_AREA:g} expected: "
                                    "its corners collapse onto a line or a point)", lineno)
    if not ((turns > 0).all() or (turns < 0).all()):
        raise DataFormatError(path, "rectangle's corners cross over themselves (four corners in order around "
                                    "the rectangle expected)", lineno)


def check_inside_image(corners: np.ndarray, image_shape, path, lineno: int) -> None:
    """A rectangle must overlap its image (pixel centres at integer coordinates)."""
    h, w = image_shape[:2]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    if hi[0] < -0.5 or hi[1] < -0.5 or lo[0] > w - 0.5 or lo[1] > h - 0.5:
        raise DataFormatError(path, f"rectangle lies entirely outside the {w}x{h} image "
                                    f"(x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g})", lineno)


@dataclass(frozen=True)
class CornellSample:
    """File paths of one Cornell image; ``name`` is unique within the dataset (e.g. ``01/pcd0100``)."""

    name: str
    rgb: Path
    depth: Path
    cpos: Path
    cneg: Path
    force: Path | None

    @property
    def number(self) -> int:
        return int(re.sub(r"\D", "", self.cpos.name[:-len("cpos.txt")]))


def find_cornell_samples(root) -> list[CornellSample]:
    """All images under ``root`` (any depth of sub-folders), sorted by name.

    Every ``cpos`` file must have its RGB and depth images beside it.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, "Cornell dataset folder not found")
    samples = []
    for cpos in sorted(root.rglob("pcd*cpos.txt")):
        m = _CPOS.match(cpos.name)
        if not m or cpos.parent.name == "tactile":
            continue
        stem = m.group(1)
        rgb, depth = cpos.with_name(f"{stem}r.png"), cpos.with_name(f"{stem}d.tiff")
        for p, what in ((rgb, "RGB image"), (depth, "depth image")):
            if not p.is_file():
                raise DataFormatError(cpos, f"label file has no {what} beside it (expected {p.name}); "
                                            "for point clouds run data_tools/cornell_pcd_to_depth.py first"
                                            if what == "depth image" else
                                            f"label file has no {what} beside it (expected {p.name})")
        force = force_label_path(cpos)
        samples.append(CornellSample(
            name=str(cpos.parent.relative_to(root) / stem) if cpos.parent != root else stem,
            rgb=rgb, depth=depth, cpos=cpos, cneg=cpos.with_name(f"{stem}cneg.txt"),
            force=force if force.is_file() else None))
    if not samples:
        raise DataFormatError(root, "no pcdXXXXcpos.txt label files found")
    return samples


def load_cornell_sample(sample: CornellSample, with_negatives: bool = False, fsr: FSRModel = FSRModel()) -> dict:
    """Images and rectangles of one sample: ``rgb``, ``depth``, ``positives`` (+ fingertip
    voltages, checked against the range of ``fsr``), ``negatives``."""
    rgb = read_rgb(sample.rgb)
    depth = read_depth(sample.depth)
    check_same_size(rgb, depth, sample.rgb, sample.depth)
    positives, skipped = read_cornell_rectangles(sample.cpos, image_shape=rgb.shape)
    if len(positives) == 0:
        raise DataFormatError(sample.cpos, f"all {skipped} rectangles contain NaN")
    if sample.force is not None:
        corners, volts, _ = read_force_labels(sample.force, fsr.voltage_range())
        positives = attach_forces(positives, corners, volts, sample.force)
    out = {"name": sample.name, "rgb": rgb, "depth": depth, "positives": positives, "nan_skipped": skipped}
    if with_negatives:
        out["negatives"] = (read_cornell_rectangles(sample.cneg, allow_empty=True, image_shape=rgb.shape)[0]
                            if sample.cneg.is_file() else GraspRectangles())
    return out


def write_cornell_sample(root, stem: str, rgb, depth, positives: GraspRectangles,
                         negatives: GraspRectangles | None = None) -> None:
    """Write one image in the Cornell + TVGD force layout (voltages from ``positives.volts``)."""
    if not re.fullmatch(r"pcd\d+", stem):
        raise SettingsError(f"Cornell file stems look like 'pcd0100', got {stem!r}")
    root = Path(root)
    write_rgb(root / f"{stem}r.png", rgb)
    write_depth(root / f"{stem}d.tiff", depth)
    write_cornell_rectangles(root / f"{stem}cpos.txt", positives)
    write_cornell_rectangles(root / f"{stem}cneg.txt", negatives if negatives is not None else GraspRectangles())
    if positives.has_force.any():
        write_force_labels(force_label_path(root / f"{stem}cpos.txt"), positives)
