"""A DIGIT-like optical tactile image synthesised from a pad's contact field.

As optical-tactile simulators do: upsample the pad's penetration-depth field to the sensor's
resolution, smooth it as the gel spreads a contact, shade the resulting height map under three
coloured lights from three sides, and add the shading to a no-contact background image.

The gel is held by the sensor's frame: its surface cannot move at the rim, so the height map
falls to zero outside the pad (the blur treats the border as zero). A flat object pressed over the
whole pad then shows as a ring along the frame, as on a real sensor, rather than as an even
indentation that no shading could see.
"""

from __future__ import annotations

import cv2
import numpy as np
from ..errors import SettingsError

# light directions (towards the lights) of the red, green and blue LEDs, 35 degrees above the gel
_ELEVATION = np.deg2rad(35)
_LIGHTS = np.array([[np.cos(_ELEVATION) * np.cos(a), np.cos(_ELEVATION) * np.sin(a), np.sin(_ELEVATION)]
                    for a in np.deg2rad([180, 60, -60])])


# A DIGIT-like gel: about 3 mm of elastomer with a Young's modulus near 0.2 MPa sinks in by
# p t / E = 1.5e-8 m per pascal, at most 1.5 mm (half its thickness).
GEL_COMPLIANCE = 1.5e-8
GEL_MAX_INDENTATION = 0.0015


def gel_indentation(pressure: np.ndarray, compliance: float = GEL_COMPLIANCE,
                    max_indentation: float = GEL_MAX_INDENTATION) -> np.ndarray:
    """How far the gel sinks in (m) under a pressure map (Pa).

    A press deeper than ``max_indentation`` is scaled down as a whole rather than clipped: the
    gel keeps the object's shape (a sphere's imprint stays a dome, not a flat-topped punch), and
    its contact stays where the pressure is. That shape is what puts the shading's ridge inside
    the contact's rim, as on a real sensor (see ``tvgd.tactile.contact``)."""
    depth = np.clip(np.asarray(pressure, dtype=np.float64), 0.0, None) * compliance
    deepest = float(depth.max()) if depth.size else 0.0
    return depth * (max_indentation / deepest) if deepest > max_indentation else depth


def background_image(size=(240, 320)) -> np.ndarray:
    """The sensor's no-contact image: a tinted gel, brighter towards each LED's side."""
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w]
    x, y = (xx - (w - 1) / 2) / (w / 2), ((h - 1) / 2 - yy) / (h / 2)
    img = np.empty((h, w, 3))
    for c, light in enumerate(_LIGHTS):
        img[..., c] = 0.42 + 0.12 * (x * light[0] + y * light[1]) - 0.08 * (x ** 2 + y ** 2)
    return np.clip(img, 0, 1)


def optical_tactile_image(depth: np.ndarray, size=(240, 320), full_depth: float = 0.001, gel_sigma: float = 0.02,
                          background: np.ndarray | None = None) -> np.ndarray:
    """RGB uint8 image (H, W, 3) of a gel pad pressed ``depth`` (rows, cols) metres in.

    ``full_depth`` is the indentation that tilts the gel surface fully; ``gel_sigma`` the gel's
    spreading as a fraction of the image width.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2 or not np.all(np.isfinite(depth)):
        raise SettingsError(f"depth must be a finite 2-D map, got shape {depth.shape}")
    h, w = size
    height = cv2.resize(np.clip(depth, 0, None) / full_depth, (w, h), interpolation=cv2.INTER_CUBIC)
    height = cv2.GaussianBlur(height, (0, 0), gel_sigma * w, borderType=cv2.BORDER_CONSTANT)
    gy, gx = np.gradient(height * w * 0.05)
    normals = np.stack([-gx, gy, np.ones_like(gx)], axis=-1)   # image rows grow downwards: flip y
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    shading = normals @ _LIGHTS.T - _LIGHTS[:, 2]              # change from the flat, untouched gel
    base = background_image(size) if background is None else np.asarray(background, dtype=np.float64) / 255
    return (np.clip(base + 0.8 * shading, 0, 1) * 255).astype(np.uint8)
