"""What the camera says about a top-down grasp: its heuristic height and its image patch.

Both work on a *height map*: the table-to-camera distance minus the depth image, so a pixel reads
how high the surface it sees stands above the table (for the bench's top-down camera, z in metres).

- ``initial_height``: the height generators of planar grasps use, from the highest point in the
  oriented strip the fingers sweep (the grasp's opening by its jaw width), minus a grasp depth,
  and never so low that the fingertips come nearer the table than a clearance.
- ``grasp_patch``: an oriented crop centred on the grasp, its x axis along the opening, resized
  to ``size`` x ``size`` pixels, with 7 channels (``PATCH_CHANNELS``): RGB in [0, 1], the height
  map in units of ``HEIGHT_UNIT`` metres, and the surface normal (x, y, z) of the height map in
  the grasp's own frame. Turning the scene and the grasp together gives the same patch.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from ..errors import SettingsError

PATCH_CHANNELS = ("red", "green", "blue", "height", "normal_x", "normal_y", "normal_z")
HEIGHT_UNIT = 0.05          # the height channel is metres / HEIGHT_UNIT (1 = 5 cm above the table)


@dataclass(frozen=True)
class ImageGrasp:
    """A top-down grasp in image terms: centre (x, y) = (column, row) in pixels, the opening
    axis' angle in the image (radians, from +x towards +y, i.e. towards the rows below), and the
    opening and jaw width in pixels."""

    center: tuple
    angle: float
    opening: float
    jaw: float


def _axes(angle: float) -> tuple[np.ndarray, np.ndarray]:
    along = np.array([np.cos(angle), np.sin(angle)])
    return along, np.array([-along[1], along[0]])


def strip_heights(height_map: np.ndarray, grasp: ImageGrasp) -> np.ndarray:
    """The height-map values inside the grasp's oriented strip (opening x jaw), finite ones only."""
    h = np.asarray(height_map, dtype=np.float64)
    if h.ndim != 2:
        raise SettingsError(f"the height map must be 2-D, got shape {h.shape}")
    along, across = _axes(grasp.angle)
    half = max(grasp.opening, grasp.jaw) / 2 + 1
    cx, cy = grasp.center
    x0, x1 = int(max(np.floor(cx - half), 0)), int(min(np.ceil(cx + half) + 1, h.shape[1]))
    y0, y1 = int(max(np.floor(cy - half), 0)), int(min(np.ceil(cy + half) + 1, h.shape[0]))
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = np.stack([xx - cx, yy - cy], axis=-1)
    inside = (np.abs(d @ along) <= grasp.opening / 2) & (np.abs(d @ across) <= grasp.jaw / 2)
    values = h[y0:y1, x0:x1][inside]
    return values[np.isfinite(values)]


def initial_height(height_map: np.ndarray, grasp: ImageGrasp, grasp_depth: float, lowest: float) -> float:
    """The heuristic grasp height (m above the table, of the pads' centre): the highest point in the
    grasp's strip minus ``grasp_depth``, but not below ``lowest``."""
    values = strip_heights(height_map, grasp)
    top = float(values.max()) if values.size else 0.0
    return max(top - grasp_depth, lowest)


def grasp_patch(rgb: np.ndarray, height_map: np.ndarray, grasp: ImageGrasp, crop: float, metres_per_pixel: float,
                size: int = 32) -> np.ndarray:
    """The grasp's (7, size, size) float32 patch: an oriented square of ``crop`` image pixels
    centred on the grasp, its x axis along the opening (see the module docstring for the channels).
    ``metres_per_pixel`` is the image's scale at the table, for the normals."""
    rgb, h = np.asarray(rgb), np.asarray(height_map, dtype=np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != h.shape:
        raise SettingsError(f"rgb must be H x W x 3 and the height map H x W, got {rgb.shape} and {h.shape}")
    if crop <= 1 or size < 4 or metres_per_pixel <= 0:
        raise SettingsError(f"crop must exceed 1 pixel, size be at least 4, metres_per_pixel positive; got {crop}, "
                            f"{size}, {metres_per_pixel}")
    along, across = _axes(grasp.angle)
    step = crop / size                                   # image pixels per patch pixel
    centre = np.asarray(grasp.center, dtype=np.float64)
    # patch pixel (u, v) -> image point: centre + (u - c) step along + (v - c) step across
    c = (size - 1) / 2
    m = np.empty((2, 3))
    m[:, 0], m[:, 1] = along * step, across * step
    m[:, 2] = centre - c * step * (along + across)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    colour = cv2.warpAffine(rgb.astype(np.float32) / 255, m, (size, size), flags=flags, borderMode=cv2.BORDER_REPLICATE)
    height = cv2.warpAffine(np.nan_to_num(h), m, (size, size), flags=flags, borderMode=cv2.BORDER_REPLICATE)
    # normals of the height surface in the grasp frame (x along the opening, y across, z up)
    pitch = step * metres_per_pixel
    gy, gx = np.gradient(height.astype(np.float64), pitch)
    normal = np.stack([-gx, -gy, np.ones_like(gx)])
    normal /= np.linalg.norm(normal, axis=0, keepdims=True)
    return np.concatenate([colour.transpose(2, 0, 1), (height / HEIGHT_UNIT)[None], normal]).astype(np.float32)
