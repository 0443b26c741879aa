"""Image-space transforms shared by the dataset builder, online augmentation and the planner.

(The normalisation of network inputs is ``tvgd.inputs.normalise_inputs``.)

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
    """Move a crop centre so that the (unrotated) crop stays inside the image where it fits, and
    centre it on the image where it does not. Pixel centres sit at integer coordinates, so an
    image of width W spans [-0.5, W - 0.5] and its centre is (W - 1) / 2."""
    h, w = image_shape[:2]
    out = []
    for v, extent in ((center[0], w), (center[1], h)):
        half = crop_size / 2.0
        out.append((extent - 1) / 2.0 if crop_size >= extent else min(max(v, half - 0.5), extent - 0.5 - half))
    return np.array(out)


def warp_rgbd(rgb: np.ndarray, depth: np.ndarray, matrix: np.ndarray, output_size: int):
    """Apply ``matrix`` to RGB (uint8) and depth (float32); borders repeat the edge pixels."""
    size = (output_size, output_size)
    flags = cv2.INTER_LINEAR
    rgb_out = cv2.warpAffine(rgb, matrix, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
    depth_out = cv2.warpAffine(depth, matrix, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
    return rgb_out, depth_out
