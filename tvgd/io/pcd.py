"""Cornell point clouds (PCD v0.7 ASCII with an ``index`` field) to depth images."""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np

from ._text import read_utf8
from .errors import DataFormatError


def read_pcd(path) -> dict[str, np.ndarray]:
    """The fields of an ASCII PCD file as 1-D arrays, keyed by field name. The file is UTF-8 (or
    ASCII); blank lines in the header are skipped; an infinite value is refused, naming its line."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "point cloud not found")
    lines = read_utf8(path).splitlines()
    fields, data_line = None, None
    for lineno, line in enumerate(lines, start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        key, *rest = words
        if key == "FIELDS":
            fields = rest
        elif key == "DATA":
            if rest != ["ascii"]:
                raise DataFormatError(path, f"only ASCII PCD is supported, got DATA {' '.join(rest)}", lineno)
            data_line = lineno
            break
    if fields is None or data_line is None:
        raise DataFormatError(path, "not a PCD file (no FIELDS / DATA header)")
    try:
        values = np.loadtxt(io.StringIO("\n".join(lines[data_line:])), ndmin=2)
    except ValueError as e:
        raise DataFormatError(path, f"unparsable point data: {e}") from None
    if values.size == 0:
        values = np.zeros((0, len(fields)))
    if values.shape[1] != len(fields):
        raise DataFormatError(path, f"header names {len(fields)} fields but rows have {values.shape[1]} values")
    infinite = np.isinf(values).any(axis=1)
    if infinite.any():
        raise DataFormatError(path, f"{int(infinite.sum())} points with an infinite value (a point is finite, or NaN "
                                    "for missing)", data_line + 1 + int(np.argmax(infinite)))
    return {name: values[:, i] for i, name in enumerate(fields)}


def inpaint_depth(depth: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """Fill ``missing`` pixels with OpenCV's Navier-Stokes inpainting (on a 1-pixel padded image)."""
    padded = cv2.copyMakeBorder(depth.astype(np.float32), 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    mask = cv2.copyMakeBorder(missing.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    scale = float(np.abs(padded[mask == 0]).max()) or 1.0
    filled = cv2.inpaint(padded / scale, mask, 1, cv2.INPAINT_NS)
    return filled[1:-1, 1:-1] * scale


def pcd_to_depth(path, shape: tuple[int, int] = (480, 640), unit_scale: float = 1000.0) -> np.ndarray:
    """Depth (metres) per pixel = Euclidean distance of the point / ``unit_scale``; gaps inpainted."""
    pts = read_pcd(path)
    for f in ("x", "y", "z", "index"):
        if f not in pts:
            raise DataFormatError(path, f"PCD has no '{f}' field (fields: {', '.join(pts)})")
    h, w = shape
    keep = np.isfinite(pts["x"]) & np.isfinite(pts["y"]) & np.isfinite(pts["z"]) & np.isfinite(pts["index"])
    pts = {k: v[keep] for k, v in pts.items()}             # NaN: a point the camera did not see
    if (pts["index"] != np.round(pts["index"])).any():
        raise DataFormatError(path, "the index field holds non-integer pixel numbers")
    idx = pts["index"].astype(np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= h * w):
        raise DataFormatError(path, f"pixel index {int(idx.max())} outside a {w}x{h} image")
    depth = np.zeros(h * w, dtype=np.float32)
    depth[idx] = np.sqrt(pts["x"] ** 2 + pts["y"] ** 2 + pts["z"] ** 2) / unit_scale
    depth = depth.reshape(h, w)
    missing = ~(depth > 0)
    if missing.all():
        raise DataFormatError(path, "point cloud has no valid points")
    return inpaint_depth(depth, missing) if missing.any() else depth
