"""Features of the contact-learning method: image moments of the e-skin maps and of the
object's masked depth image, computed with OpenCV."""

from __future__ import annotations

import cv2
import numpy as np

RAW_MOMENTS = ("m00", "m10", "m01", "m20", "m11", "m02", "m30", "m21", "m12", "m03")
CENTRAL_MOMENTS = ("mu20", "mu11", "mu02", "mu30", "mu21", "mu12", "mu03")


def raw_moments(image: np.ndarray) -> np.ndarray:
    """m00, m10, m01, m20, m11, m02, m30, m21, m12, m03 of a 2-D map (x = column, y = row)."""
    m = cv2.moments(np.ascontiguousarray(image, dtype=np.float64))
    return np.array([m[k] for k in RAW_MOMENTS])


def central_moments(image: np.ndarray) -> np.ndarray:
    """mu20, mu11, mu02, mu30, mu21, mu12, mu03 of a 2-D map (zeros for an empty map)."""
    m = cv2.moments(np.ascontiguousarray(image, dtype=np.float64))
    return np.array([m[k] for k in CENTRAL_MOMENTS])


def contact_features(finger_positions, finger_efforts, pressure_maps) -> np.ndarray:
    """The touch's feature vector: 2 finger positions, 2 efforts, and the 10 raw moments of each
    pad's map (24 values)."""
    maps = np.asarray(pressure_maps, dtype=np.float64)
    return np.concatenate([np.asarray(finger_positions, float), np.asarray(finger_efforts, float),
                           *[raw_moments(m) for m in maps]])


def contact_feature_names(n_pads: int = 2) -> list[str]:
    pads = ("left", "right")[:n_pads]
    return ["left_position", "right_position", "left_effort", "right_effort"] + \
        [f"{p}_{m}" for p in pads for m in RAW_MOMENTS]


def vision_features(height: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The central moments of the object's masked depth image: its height above the table (m)
    inside the object's mask, zero elsewhere (7 values)."""
    return central_moments(np.where(mask, height, 0.0))
