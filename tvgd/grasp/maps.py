"""Ground-truth maps (GG-CNN style) and post-processing of predicted maps back into grasps."""

from __future__ import annotations

import functools

import cv2
import numpy as np
from skimage.draw import polygon

from ..tactile.fsr import FSRModel
from .rectangles import Grasp, GraspRectangles


def render_grasp_maps(rectangles: GraspRectangles, shape: tuple[int, int], width_scale: float,
                      force_target=None, dtype=np.float32) -> dict[str, np.ndarray]:
    """Render the training targets of a set of positive rectangles.

    Each rectangle is drawn on the centre third of its opening axis (where a gripper centred
    there still grasps). Later rectangles overwrite earlier ones where they overlap.

    Returns maps (of ``dtype``) ``q``, ``cos2``, ``sin2``, ``width`` (opening / ``width_scale``, clipped
    to [0, 1]) of shape ``(H, W)`` and ``force`` of shape ``(2, H, W)``. ``force_target`` is an
    optional ``(N, 2)`` array already in network units; NaN rows (no label) draw 0 and are
    left out of ``force_mask``.
    """
    h, w = shape
    n = len(rectangles)
    if force_target is None:
        force_target = np.full((n, 2), np.nan)
    force_target = np.asarray(force_target, dtype=np.float64).reshape(n, 2)
    labelled = np.isfinite(force_target).all(axis=1)
    maps = {k: np.zeros((h, w), dtype) for k in ("q", "cos2", "sin2", "width", "force_mask")}
    maps["force"] = np.zeros((2, h, w), dtype)

    index = np.zeros((h, w), dtype=np.int32)
    lo, hi = np.array([h, w]), np.array([0, 0])
    for i, corners in enumerate(rectangles.scaled_opening(1.0 / 3.0).corners):
        # pixels whose centre lies inside (cv2.fillPoly would also take every pixel an edge touches)
        rr, cc = polygon(corners[:, 1], corners[:, 0], shape)
        if len(rr):
            index[rr, cc] = i + 1
            lo = np.minimum(lo, [rr.min(), cc.min()])
            hi = np.maximum(hi, [rr.max() + 1, cc.max() + 1])
    if n == 0 or (hi <= lo).any():
        return maps
    # per-rectangle values, entry 0 = background; gathered only inside the drawn bounding box
    angles = rectangles.angles
    tables = {
        "q": np.r_[0.0, np.ones(n)],
        "cos2": np.r_[0.0, np.cos(2 * angles)],
        "sin2": np.r_[0.0, np.sin(2 * angles)],
        "width": np.r_[0.0, np.clip(rectangles.openings / width_scale, 0, 1)],
        "force_mask": np.r_[0.0, labelled],
    }
    box = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
    idx = index[box]
    for k, table in tables.items():
        maps[k][box] = table.astype(dtype).take(idx)
    for c in range(2):
        maps["force"][c][box] = np.r_[0.0, np.where(labelled, force_target[:, c], 0.0)].astype(dtype).take(idx)
    return maps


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


@functools.lru_cache(maxsize=8)
def _gaussian_kernel(sigma: float) -> np.ndarray:
    # the kernel cv2.GaussianBlur(img, (0, 0), sigma) uses for float images
    return cv2.getGaussianKernel(int(round(sigma * 8 + 1)) | 1, sigma, cv2.CV_32F)[:, 0]


def _window_fits(shape, r: int, c: int, sigma: float) -> bool:
    h = len(_gaussian_kernel(sigma)) // 2
    return h <= r < shape[0] - h and h <= c < shape[1] - h


def _blurred_at(img: np.ndarray, r: int, c: int, sigma: float) -> float:
    """``cv2.GaussianBlur(img, (0, 0), sigma)[r, c]`` from the window around (r, c) alone; valid
    where ``_window_fits`` (elsewhere the border rule would matter)."""
    if sigma <= 0:
        return float(img[r, c])
    k = _gaussian_kernel(sigma)
    h = len(k) // 2
    return float(k @ img[r - h:r + h + 1, c - h:c + h + 1].astype(np.float32) @ k)


def detect_grasps(q, cos2, sin2, width, force=None, *, width_scale: float, fsr: FSRModel = FSRModel(),
                  n_grasps: int = 1, min_distance: int = 20, threshold: float = 0.2, jaw_ratio: float = 0.5,
                  smooth: bool = True) -> list[Grasp]:
    """Predicted maps (H, W) -> up to ``n_grasps`` grasps at the local peaks of quality.

    ``width`` is de-normalised with the same ``width_scale`` used to render the training maps.
    ``force`` (C, H, W, network targets) is read at the peak and turned into newtons by ``fsr``,
    the sensor model the targets were made with. The jaw width is not predicted: it is
    ``jaw_ratio * opening``.

    Only Q is blurred whole (the peaks come from it); the angle, width and force are the same
    Gaussian blur evaluated at each peak, which is much cheaper than blurring four more maps.
    """
    from skimage.feature import peak_local_max  # imported here: skimage is slow to import

    force = None if force is None else np.asarray(force).reshape(-1, *np.shape(q))
    q_s = cv2.GaussianBlur(np.ascontiguousarray(q, dtype=np.float32), (0, 0), 2.0) if smooth else q
    peaks = peak_local_max(q_s, min_distance=min_distance, threshold_abs=threshold, num_peaks=n_grasps)
    if smooth and not all(_window_fits(q_s.shape, r, c, 2.0) for r, c in peaks):
        _, angle_map, width_map, force_map = smooth_maps(q, cos2, sin2, width, force)   # near a border
        values = [(angle_map[r, c], width_map[r, c], None if force is None else force_map[:, r, c]) for r, c in peaks]
    elif smooth:
        values = [(0.5 * np.arctan2(_blurred_at(sin2, r, c, 2.0), _blurred_at(cos2, r, c, 2.0)),
                   _blurred_at(width, r, c, 1.0),
                   None if force is None else np.array([_blurred_at(f, r, c, 1.0) for f in force]))
                  for r, c in peaks]
    else:
        values = [(0.5 * np.arctan2(sin2[r, c], cos2[r, c]), width[r, c], None if force is None else force[:, r, c])
                  for r, c in peaks]
    grasps = []
    for (r, c), (angle, w, f) in zip(peaks, values):
        opening = float(w) * width_scale
        if f is not None:
            newtons = fsr.target_to_newtons(np.asarray(f, dtype=np.float64))
            f = (float(newtons[0]), float(newtons[-1]))  # one channel: the same value for both fingers
        grasps.append(Grasp((float(c), float(r)), float(angle), opening, opening * jaw_ratio,
                            quality=float(q_s[r, c]), force=f))
    return grasps
