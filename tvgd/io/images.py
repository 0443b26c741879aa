"""RGB and depth images: PNG / TIFF through OpenCV, checked on the way in."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .atomic import atomic_path
from .errors import DataFormatError, SettingsError


def _imread(path: Path, what: str, kind: str) -> np.ndarray:
    if not path.is_file():
        raise DataFormatError(path, f"{what} not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataFormatError(path, f"cannot be decoded as {kind}")
    return img


def read_rgb(path) -> np.ndarray:
    """An RGB image as ``(H, W, 3) uint8`` (OpenCV reads BGR; converted here)."""
    path = Path(path)
    img = _imread(path, "RGB image", "an image")
    if img.dtype != np.uint8:
        raise DataFormatError(path, f"expected an 8-bit RGB image, got dtype {img.dtype}")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    elif img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    else:
        raise DataFormatError(path, f"expected 3 colour channels, got {img.shape[2]}")
    return img


def read_depth(path, allow_invalid: bool = False) -> np.ndarray:
    """A depth image as ``(H, W) float32`` metres from a float TIFF (LZW-compressed ones too).

    Non-finite pixels are an error unless ``allow_invalid``: datasets ship inpainted depth.
    """
    path = Path(path)
    img = _imread(path, "depth image", "a TIFF image")
    if img.ndim != 2:
        raise DataFormatError(path, f"expected a single-channel depth image, got shape {img.shape}")
    if img.dtype not in (np.float32, np.float64):
        raise DataFormatError(path, f"expected float depth in metres, got dtype {img.dtype}")
    img = img.astype(np.float32)
    if not allow_invalid and not np.isfinite(img).all():
        raise DataFormatError(path, f"{int((~np.isfinite(img)).sum())} non-finite depth pixels; "
                                    "inpaint them first (data_tools/cornell_pcd_to_depth.py does)")
    problem = depth_unit_problem(img) or depth_range_problem(img)
    if problem:
        raise DataFormatError(path, f"{problem}; convert the file to metres")
    return img


# the most of an image that may lie outside (0, MAX_PLAUSIBLE_DEPTH] m: a raw sensor frame has holes
# (zeros) on dark, shiny and shadowed surfaces, never over half of a scene
MAX_OUT_OF_RANGE_SHARE = 0.5


def depth_range_problem(depth: np.ndarray) -> str | None:
    """Why ``depth`` cannot be a scene in metres (more than half of its finite pixels at or below
    0 m or beyond ``MAX_PLAUSIBLE_DEPTH``: an all-zero, negated or 1e30 image), or None."""
    finite = np.asarray(depth)[np.isfinite(depth)]
    if not finite.size:
        return "no finite depth pixel"
    bad = float(np.mean((finite <= 0) | (finite > MAX_PLAUSIBLE_DEPTH)))
    if bad > MAX_OUT_OF_RANGE_SHARE:
        return (f"{bad:.0%} of its depth pixels lie outside (0, {MAX_PLAUSIBLE_DEPTH:g}] m (at most "
                f"{MAX_OUT_OF_RANGE_SHARE:.0%} may: holes); it cannot be a scene's depth in metres")
    return None


# a depth camera over a table sees it from well under this; a larger median means other units
MAX_PLAUSIBLE_DEPTH = 20.0


def depth_unit_problem(depth: np.ndarray) -> str | None:
    """Why ``depth`` does not look like metres (its median over 20 m, as millimetres give), or None.

    The median is taken over an even sample of about 20,000 pixels (all of a smaller image, or
    of one with few valid pixels in the sample): metres and millimetres lie a factor of 1,000
    apart, and the full median of a camera frame cost the planner a sixth of GG-CNN's forward
    pass (benchmarks/README.md)."""
    flat = np.asarray(depth).ravel()
    sample = flat[::max(1, flat.size // 20000)]
    valid = sample[np.isfinite(sample) & (sample > 0)]
    if valid.size < 100:
        valid = flat[np.isfinite(flat) & (flat > 0)]
    median = float(np.median(valid)) if valid.size else 0.0
    if MAX_PLAUSIBLE_DEPTH < median <= 1000 * MAX_PLAUSIBLE_DEPTH:     # beyond: no unit at all (depth_range_problem)
        return f"median depth {median:.4g} looks like millimetres, not metres (depth is expected in metres)"
    return None


def check_same_size(rgb: np.ndarray, depth: np.ndarray, rgb_path, depth_path) -> None:
    if rgb.shape[:2] != depth.shape[:2]:
        raise DataFormatError(depth_path, f"depth is {depth.shape[1]}x{depth.shape[0]} but the RGB "
                                          f"image {Path(rgb_path).name} is {rgb.shape[1]}x{rgb.shape[0]}")


def write_rgb(path, rgb: np.ndarray) -> None:
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise SettingsError(f"write_rgb needs (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise OSError(f"{path}: OpenCV could not write the image")


def write_depth(path, depth: np.ndarray) -> None:
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim != 2:
        raise SettingsError(f"write_depth needs (H, W), got {depth.shape}")
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), depth):
            raise OSError(f"{path}: OpenCV could not write the TIFF")
