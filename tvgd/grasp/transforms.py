"""Image-space transforms shared by the dataset builder, online augmentation and the planner.

Everything is one 2x3 affine matrix from source pixels to output pixels, so the images and the
rectangles move together exactly.
"""

from __future__ import annotations

import cv2
import numpy as np


def crop_matrix(center, crop_size: float, output_size: int, rotation_deg: float = 0.0,
                zoom: float = 1.0) -> np.ndarray:
    """Affine map: a ``crop_size`` square around ``center``, rotated counter-clockwise (as seen on
    the image) by ``rotation_deg``, zoomed in by ``1/zoom`` (``zoom`` in (0, 1]), resized to
    ``output_size``."""
    cx, cy = float(center[0]), float(center[1])
    s = output_size / (crop_size * zoom)
    t = np.radians(rotation_deg)
    c, si = np.cos(t) * s, np.sin(t) * s
    half = (output_size - 1) / 2.0   # pixel centres sit at integer coordinates (as in OpenCV)
    # p' = s R (p - c) + half, R rotating counter-clockwise in a y-down frame
    return np.array([[c, si, half - c * cx - si * cy],
                     [-si, c, half + si * cx - c * cy]], dtype=np.float64)


def clamped_center(center, image_shape, crop_size: float) -> np.ndarray:
    """Move a crop centre so that the (unrotated) crop stays inside the image where it fits."""
    h, w = image_shape[:2]
    out = []
    for v, extent in ((center[0], w), (center[1], h)):
        half = crop_size / 2.0
        out.append(extent / 2.0 if crop_size >= extent else min(max(v, half), extent - half))
    return np.array(out)


def warp_rgbd(rgb: np.ndarray, depth: np.ndarray, matrix: np.ndarray, output_size: int):
    """Apply ``matrix`` to RGB (uint8) and depth (float32); borders repeat the edge pixels."""
    size = (output_size, output_size)
    flags = cv2.INTER_LINEAR
    rgb_out = cv2.warpAffine(rgb, matrix, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
    depth_out = cv2.warpAffine(depth, matrix, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
    return rgb_out, depth_out


def normalise_rgb(rgb: np.ndarray) -> np.ndarray:
    """``(H, W, 3) uint8`` -> ``(3, H, W) float32``, scaled to [0, 1] and mean-centred per image."""
    x = rgb.astype(np.float32) / 255.0
    x -= x.mean()
    return np.ascontiguousarray(x.transpose(2, 0, 1))


def normalise_depth(depth: np.ndarray) -> np.ndarray:
    """``(H, W)`` metres -> ``(1, H, W)``, mean-centred per image and clipped to [-1, 1]."""
    d = depth.astype(np.float32)
    return np.clip(d - d.mean(), -1.0, 1.0)[None]
