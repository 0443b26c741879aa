"""Cornell point clouds (PCD v0.7 ASCII with an ``index`` field) to depth images."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .errors import DataFormatError


def read_pcd(path) -> dict[str, np.ndarray]:
    """The fields of an ASCII PCD file as 1-D arrays, keyed by field name."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "point cloud not found")
    fields, data_line = None, None
    with path.open() as f:
        for lineno, line in enumerate(f, start=1):
            key, *rest = line.split()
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
        values = np.loadtxt(path, skiprows=data_line, ndmin=2)
    except ValueError as e:
        raise DataFormatError(path, f"unparsable point data: {e}") from None
    if values.shape[1] != len(fields):
        raise DataFormatError(path, f"header names {len(fields)} fields but rows have {values.shape[1]} values")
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
