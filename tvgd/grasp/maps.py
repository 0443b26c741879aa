"""Ground-truth maps (GG-CNN style) and post-processing of predicted maps back into grasps."""

from __future__ import annotations

import cv2
import numpy as np

from .rectangles import Grasp, GraspRectangles

# fixed-point bits for cv2.fillPoly: sub-pixel accurate polygon edges
_SHIFT = 4


def render_grasp_maps(rectangles: GraspRectangles, shape: tuple[int, int], width_scale: float,
                      force_target=None) -> dict[str, np.ndarray]:
    """Render the training targets of a set of positive rectangles.

    Each rectangle is drawn on the centre third of its opening axis (where a gripper centred
    there still grasps). Later rectangles overwrite earlier ones where they overlap.

    Returns float32 maps ``q``, ``cos2``, ``sin2``, ``width`` (opening / ``width_scale``, clipped
    to [0, 1]) of shape ``(H, W)`` and ``force`` of shape ``(2, H, W)``. ``force_target`` is an
    optional ``(N, 2)`` array already in network units; NaN rows (no label) draw 0 and are
    left out of ``force_mask``.
    """
    h, w = shape
    index = np.zeros((h, w), dtype=np.int32)
    compact = rectangles.scaled_opening(1.0 / 3.0)
    for i, corners in enumerate(compact.corners):
        pts = np.round(corners * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(index, [pts], i + 1, lineType=cv2.LINE_8, shift=_SHIFT)
    n = len(rectangles)
    angles = rectangles.angles
    # per-rectangle values with a leading 0 entry for "no rectangle"
    cos2 = np.concatenate([[0.0], np.cos(2 * angles)]).astype(np.float32)
    sin2 = np.concatenate([[0.0], np.sin(2 * angles)]).astype(np.float32)
    width = np.concatenate([[0.0], np.clip(rectangles.openings / width_scale, 0, 1)]).astype(np.float32)
    if force_target is None:
        force_target = np.full((n, 2), np.nan)
    force_target = np.asarray(force_target, dtype=np.float64).reshape(n, 2)
    labelled = np.isfinite(force_target).all(axis=1)
    force = np.concatenate([[[0.0, 0.0]], np.where(labelled[:, None], force_target, 0.0)]).astype(np.float32)
    return {
        "q": (index > 0).astype(np.float32),
        "cos2": cos2[index],
        "sin2": sin2[index],
        "width": width[index],
        "force": np.moveaxis(force[index], -1, 0),
        "force_mask": np.concatenate([[False], labelled])[index].astype(np.float32),
    }


def smooth_maps(q, cos2, sin2, width, force=None, sigma_q: float = 2.0, sigma_angle: float = 2.0,
                sigma_width: float = 1.0):
    """Gaussian smoothing of network outputs before peak picking.

    The angle is smoothed through its (cos 2phi, sin 2phi) components, which unlike smoothing
    phi itself does not average +89 and -89 degrees into 0.
    """
    def blur(img, sigma):
        return cv2.GaussianBlur(np.ascontiguousarray(img, dtype=np.float32), (0, 0), sigma) if sigma > 0 else img

    q = blur(q, sigma_q)
    angle = 0.5 * np.arctan2(blur(sin2, sigma_angle), blur(cos2, sigma_angle))
    width = blur(width, sigma_width)
    if force is not None:
        force = np.stack([blur(f, sigma_width) for f in np.asarray(force).reshape(-1, *q.shape)])
    return q, angle, width, force


def detect_grasps(q, cos2, sin2, width, force=None, *, width_scale: float, n_grasps: int = 1,
                  min_distance: int = 20, threshold: float = 0.2, jaw_ratio: float = 0.5,
                  smooth: bool = True) -> list[Grasp]:
    """Predicted maps (H, W) -> up to ``n_grasps`` grasps at the local peaks of quality.

    ``width`` is de-normalised with the same ``width_scale`` used to render the training maps.
    ``force`` (C, H, W) is read at the peak and returned as it is (network units); the caller
    converts it. The jaw width is not predicted: it is ``jaw_ratio * opening``.
    """
    if smooth:
        q, angle, width, force = smooth_maps(q, cos2, sin2, width, force)
    else:
        angle = 0.5 * np.arctan2(sin2, cos2)
        force = None if force is None else np.asarray(force).reshape(-1, *np.shape(q))
    from skimage.feature import peak_local_max  # imported here: skimage is slow to import

    peaks = peak_local_max(q, min_distance=min_distance, threshold_abs=threshold, num_peaks=n_grasps)
    grasps = []
    for r, c in peaks:
        opening = float(width[r, c]) * width_scale
        f = None
        if force is not None:
            vals = force[:, r, c]
            f = (float(vals[0]), float(vals[-1]))  # one channel: the same value for both fingers
        grasps.append(Grasp((float(c), float(r)), float(angle[r, c]), opening, opening * jaw_ratio,
                            quality=float(q[r, c]), force=f))
    return grasps
