"""The Cornell rectangle metric.

A predicted grasp is correct when, for some ground-truth rectangle, the angles differ by less
than 30 degrees (with wrap-around at +-90 degrees) and the Jaccard index (IoU) exceeds 0.25.

The IoU is computed exactly on the polygons, vectorised over all pairs: the intersection of two
convex quadrilaterals is the convex hull of (corners of one inside the other) + (edge-edge
crossings); its vertices are ordered by angle around their centroid and the shoelace formula
gives the area. ``rectangle_iou_rasterised`` is the standard pixel-counting computation used by
the reference repositories, kept as the ground truth for tests and benchmarks.

Matching one image's predictions (a few pairs) runs in plain Python instead: numpy's per-call
overhead would dominate there. Pairs whose angles differ too much are rejected first, then pairs
whose bounding circles do not overlap (their IoU is 0), and only the rest are clipped
(Sutherland-Hodgman, exact for convex polygons). It takes the same decisions as the vectorised
path (tested).
"""

from __future__ import annotations

import math

import numpy as np

from .rectangles import GraspRectangles, angle_difference, _params_from_corners
from ..errors import SettingsError

_EPS = 1e-9


def _as_corners(x) -> np.ndarray:
    if isinstance(x, GraspRectangles):
        return x.corners
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape[-2:] != (4, 2):
        raise SettingsError(f"expected corner arrays of shape (..., 4, 2) in (x, y) pixels, got {arr.shape}")
    return arr


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _signed_area(p):
    x, y = p[..., 0], p[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1)


def _counter_clockwise(p):
    # in a y-up frame; image corners may come in either order
    flip = _signed_area(p) < 0
    return np.where(flip[..., None, None], p[..., ::-1, :], p)


def _inside(points, poly):
    """(P, K) mask: which of ``points`` (P, K, 2) lie inside (or on) convex CCW ``poly`` (P, 4, 2)."""
    edges = np.roll(poly, -1, axis=-2) - poly                          # (P, 4, 2)
    rel = points[:, :, None, :] - poly[:, None, :, :]                  # (P, K, 4, 2)
    scale = np.abs(edges).sum(axis=(-1, -2))[:, None, None] + 1.0
    return (_cross(edges[:, None], rel) >= -1e-9 * scale ** 2).all(axis=-1)


def _edge_crossings(a, b):
    """All 16 edge-edge intersection points of two quads and which of them exist."""
    a1, b1 = a[:, :, None, :], b[:, None, :, :]
    r = (np.roll(a, -1, axis=1) - a)[:, :, None, :]
    s = (np.roll(b, -1, axis=1) - b)[:, None, :, :]
    denom = _cross(r, s)
    ok = np.abs(denom) > _EPS
    safe = np.where(ok, denom, 1.0)
    t = _cross(b1 - a1, s) / safe
    u = _cross(b1 - a1, r) / safe
    ok &= (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    pts = a1 + t[..., None] * r
    n = a.shape[0]
    return pts.reshape(n, 16, 2), ok.reshape(n, 16)


def _intersection_area(a, b):
    """Intersection areas of convex quads, pairwise over the leading axis: (P, 4, 2) x2 -> (P,)."""
    a, b = _counter_clockwise(a), _counter_clockwise(b)
    crossings, crossing_ok = _edge_crossings(a, b)
    pts = np.concatenate([a, b, crossings], axis=1)                    # (P, 24, 2)
    ok = np.concatenate([_inside(a, b), _inside(b, a), crossing_ok], axis=1)
    count = ok.sum(axis=1)
    centroid = (pts * ok[..., None]).sum(axis=1) / np.maximum(count, 1)[:, None]
    rel = pts - centroid[:, None, :]
    theta = np.where(ok, np.arctan2(rel[..., 1], rel[..., 0]), np.inf)
    order = np.argsort(theta, axis=1)
    pts = np.take_along_axis(pts, order[..., None], axis=1)
    ok = np.take_along_axis(ok, order, axis=1)
    # unused slots (sorted last) repeat the first vertex: zero-length edges add no area
    pts = np.where(ok[..., None], pts, pts[:, :1, :])
    area = np.abs(_signed_area(pts))
    return np.where(count >= 3, area, 0.0)


def rectangle_iou(a, b) -> np.ndarray | float:
    """Exact IoU of grasp rectangles given as corner arrays (..., 4, 2) in (x, y) pixels.

    The two arguments broadcast against each other; two single 4x2 arrays give a float.
    """
    a, b = _as_corners(a), _as_corners(b)
    shape = np.broadcast_shapes(a.shape, b.shape)[:-2]
    a2 = np.broadcast_to(a, shape + (4, 2)).reshape(-1, 4, 2)
    b2 = np.broadcast_to(b, shape + (4, 2)).reshape(-1, 4, 2)
    inter = _intersection_area(a2, b2)
    union = np.abs(_signed_area(a2)) + np.abs(_signed_area(b2)) - inter
    iou = np.where(union > _EPS, inter / np.where(union > _EPS, union, 1.0), 0.0).reshape(shape)
    return float(iou) if iou.ndim == 0 else iou


def _edge_angle(corners) -> float:
    """Angle of the opening edge p0 -> p1 (y-down image), unwrapped: differences are taken mod pi."""
    (x0, y0), (x1, y1) = corners[0], corners[1]
    return math.atan2(-(y1 - y0), x1 - x0)


def _quad(corners) -> tuple:
    """(angle, centre x, centre y, bounding radius, signed-area-positive vertex list, area) of one rectangle."""
    angle = _edge_angle(corners)
    cx, cy = sum(p[0] for p in corners) / 4, sum(p[1] for p in corners) / 4
    radius = max(math.hypot(p[0] - cx, p[1] - cy) for p in corners)
    area2 = sum(corners[i][0] * corners[i - 3][1] - corners[i - 3][0] * corners[i][1] for i in range(4))
    return angle, cx, cy, radius, (list(corners) if area2 >= 0 else list(corners[::-1])), abs(area2) / 2


def _clipped_area(subject: list, clip: list) -> float:
    """Area of convex ``subject`` clipped by convex ``clip`` (both with positive signed area)."""
    out = subject
    for i in range(len(clip)):
        x1, y1 = clip[i]
        x2, y2 = clip[(i + 1) % len(clip)]
        ex, ey = x2 - x1, y2 - y1
        points, out = out, []
        if not points:
            return 0.0
        px, py = points[-1]
        p_side = ex * (py - y1) - ey * (px - x1)
        for qx, qy in points:
            q_side = ex * (qy - y1) - ey * (qx - x1)
            if (q_side >= 0) != (p_side >= 0):           # the edge p -> q crosses the clip line
                t = p_side / (p_side - q_side)
                out.append((px + t * (qx - px), py + t * (qy - py)))
            if q_side >= 0:
                out.append((qx, qy))
            px, py, p_side = qx, qy, q_side
    n = len(out)
    return abs(sum(out[i][0] * out[(i + 1) % n][1] - out[(i + 1) % n][0] * out[i][1] for i in range(n))) / 2


def _match_few(pred: np.ndarray, gt: np.ndarray, angle_threshold: float, iou_threshold: float) -> np.ndarray:
    gt_corners = gt.tolist()
    gt_angles = [_edge_angle(g) for g in gt_corners]
    gt_quads: dict[int, tuple] = {}                         # the rest of a rectangle, when an angle passes
    result = np.full(len(pred), -1, dtype=np.int64)
    for k, corners in enumerate(pred.tolist()):
        angle, cx, cy, radius, poly, area = _quad(corners)
        best, best_iou = -1, -1.0
        for j, g_angle in enumerate(gt_angles):
            d = abs(angle - g_angle) % math.pi
            if min(d, math.pi - d) >= angle_threshold:
                continue
            if j not in gt_quads:
                gt_quads[j] = _quad(gt_corners[j])
            _, gx, gy, g_radius, g_poly, g_area = gt_quads[j]
            if math.hypot(cx - gx, cy - gy) >= radius + g_radius:
                iou = 0.0                                   # the bounding circles do not overlap
            else:
                inter = _clipped_area(poly, g_poly)
                union = area + g_area - inter
                iou = inter / union if union > _EPS else 0.0
            if iou > best_iou:
                best, best_iou = j, iou
        if best_iou > iou_threshold:
            result[k] = best
    return result


def match_grasps(predicted, ground_truth, angle_threshold_deg: float = 30.0,
                 iou_threshold: float = 0.25) -> np.ndarray:
    """Index of the best-matching ground-truth rectangle for each prediction, or -1.

    "Best" is the highest IoU among the ground-truth rectangles within the angle threshold.
    """
    pred, gt = _as_corners(predicted), _as_corners(ground_truth)
    pred, gt = pred.reshape(-1, 4, 2), gt.reshape(-1, 4, 2)
    result = np.full(len(pred), -1, dtype=np.int64)
    if len(pred) == 0 or len(gt) == 0:
        return result
    if len(pred) * len(gt) <= 64:      # one image's worth: plain Python beats numpy's call overhead
        return _match_few(pred, gt, np.radians(angle_threshold_deg), iou_threshold)
    angle_ok = angle_difference(_params_from_corners(pred)[1][:, None],
                                _params_from_corners(gt)[1][None, :]) < np.radians(angle_threshold_deg)
    pi, gi = np.nonzero(angle_ok)                                     # IoU only where angles agree
    if len(pi) == 0:
        return result
    iou = np.full(angle_ok.shape, -1.0)
    iou[pi, gi] = rectangle_iou(pred[pi], gt[gi])
    best = iou.argmax(axis=1)
    hit = iou[np.arange(len(pred)), best] > iou_threshold
    result[hit] = best[hit]
    return result


def grasp_match(predicted, ground_truth, angle_threshold_deg: float = 30.0,
                iou_threshold: float = 0.25) -> np.ndarray:
    """One boolean per predicted rectangle: does it match some ground-truth rectangle?

    Both arguments are corner arrays of shape (N, 4, 2) in (x, y) pixels, or ``GraspRectangles``.
    """
    return match_grasps(predicted, ground_truth, angle_threshold_deg, iou_threshold) >= 0


def rectangle_iou_rasterised(a, b) -> float:
    """IoU by filling both polygons on a pixel canvas and counting: the reference computation."""
    from skimage.draw import polygon

    a, b = _as_corners(a), _as_corners(b)
    lo = np.floor(np.minimum(a.min(axis=0), b.min(axis=0))).astype(int) - 1
    hi = np.ceil(np.maximum(a.max(axis=0), b.max(axis=0))).astype(int) + 2
    shape = (hi[1] - lo[1], hi[0] - lo[0])
    masks = []
    for p in (a - lo, b - lo):
        m = np.zeros(shape, dtype=bool)
        rr, cc = polygon(p[:, 1], p[:, 0], shape)
        m[rr, cc] = True
        masks.append(m)
    union = np.logical_or(*masks).sum()
    return float(np.logical_and(*masks).sum() / union) if union else 0.0
