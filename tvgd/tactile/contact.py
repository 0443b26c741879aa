"""The contact area of an optical tactile sensor image (DIGIT-like), as an ellipse.

Two stages. **Detection** (is there a press, and roughly where): the per-pixel difference to
the sensor's no-contact base image (mean over the three channels), a Gaussian blur, a threshold,
a morphological closing that fills the ring a rounded press leaves (the gel's slope changes the
colour at a press's rim more than at its flat centre), an erosion, the largest contour above
``min_area``, and ``cv2.fitEllipse``. The threshold adapts to the image: contact needs more than
``threshold`` grey levels and more than ``noise_factor`` times the difference image's robust
noise level (its median absolute deviation), so sensor noise and a slightly stale base image do
not make contact where there is none; above that floor the cut is at ``relative`` times the
strongest difference.

**Boundary** (``boundary="ring"``, the default): the detected region includes the shading
around the contact, the gel's bulge and the blur, and so overstates the area. Where an object
presses, the gel's slope, and with it the colour change, is largest at the contact's rim and
decays outside it. Along ``ring_rays`` rays from the detected centre, the boundary is where the
(lightly blurred, ``ring_sigma``) difference falls outwards from its ridge to ``ring_fall`` of
the ridge's height. An ellipse is fitted to those points, and rays whose points lie far from it
(``ring_reject`` robust deviations: a shadow, a fold, a neighbouring press) are left out of a
second fit. ``ring_fall`` was calibrated on labelled real DIGIT presses (see the benchmarks
README); ``boundary="region"`` keeps the detected region's ellipse.

The result carries a ``confidence`` in [0, 1]: the share of rays that agree with the ellipse
times ``1 - exp(-contrast / contrast_scale)``, where ``contrast`` is the ridge's height above
the level outside it in units of the image's noise, so a crisp press scores near 1 and a faint
one lower. Every threshold is a parameter. Images come in either orientation (240 x 320 or
320 x 240): coordinates are (x, y) = (column, row) of the image as given.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from ..errors import SettingsError


# Bumped whenever the synthesised optical images or the contact-area measurement change what an
# image's epsilon is, so that datasets holding older epsilons are rebuilt rather than reused.
# 2: the ring boundary (the area where the gel touches, not its shading) and shape-keeping gel.
CONTACT_AREA_VERSION = 2


@dataclass(frozen=True)
class Ellipse:
    center: tuple          # (x, y) pixels
    axes: tuple            # semi-axes (a, b), a >= b, pixels
    angle: float           # of the major axis, radians, from the image x axis towards y (down)
    area: float            # pixels: pi a b, or the part of it inside the image (the pad) when it crosses the border
    confidence: float = 1.0   # in [0, 1]: how crisp and consistent the boundary is (see the module notes)
    contrast: float = float("inf")   # the boundary ridge's height over the image's noise level


class NoContact(ValueError):
    """No contact area found (``ContactArea(strict=True)``)."""


def delta_p(image: np.ndarray, base: np.ndarray) -> float:
    """The mean per-pixel difference to the base image over the three channels (grey levels)."""
    image, base = _as_image(image, "image"), _as_image(base, "base")
    if image.shape != base.shape:
        raise SettingsError(f"image {image.shape} and base {base.shape} differ in size")
    return float(np.abs(image - base).mean())


def _as_image(a, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 3 or a.shape[2] != 3:
        raise SettingsError(f"{name} must be an H x W x 3 image, got shape {a.shape}")
    return a.astype(np.float32)


class ContactArea:
    """``ContactArea(base)(image)`` -> ``Ellipse`` or None (``strict=True``: raises ``NoContact``)."""

    def __init__(self, base: np.ndarray, blur_sigma: float = 4.0, threshold: float = 6.0, noise_factor: float = 6.0,
                 relative: float = 0.4, close_size: int = 15, erode_size: int = 3, min_area: float = 150.0,
                 boundary: str = "ring", ring_sigma: float = 0.5, ring_fall: float = 0.8, ring_rays: int = 72,
                 ring_reach: float = 1.6, ring_inner: float = 0.3, ring_reject: float = 2.5,
                 contrast_scale: float = 5.0, strict: bool = False):
        self.base = _as_image(base, "base")
        self._base_u8 = np.asarray(base) if np.asarray(base).dtype == np.uint8 else None
        if min(blur_sigma, threshold, noise_factor, relative, close_size, erode_size, min_area) < 0 or relative >= 1:
            raise SettingsError("ContactArea's parameters must be 0 or more (relative below 1)")
        if boundary not in ("ring", "region"):
            raise SettingsError(f"boundary must be 'ring' or 'region', got {boundary!r}")
        if not (0 < ring_fall <= 1 and ring_rays >= 8 and ring_reach > 1 and 0 <= ring_inner < 1
                and ring_reject > 0 and ring_sigma >= 0 and contrast_scale > 0):
            raise SettingsError("ring settings: ring_fall in (0, 1], ring_rays >= 8, ring_reach > 1, ring_inner in "
                                "[0, 1), ring_reject > 0, ring_sigma >= 0 and contrast_scale > 0 expected, got "
                                f"{ring_fall}, {ring_rays}, {ring_reach}, {ring_inner}, {ring_reject}, {ring_sigma}, "
                                f"{contrast_scale}")
        self.blur_sigma, self.threshold, self.noise_factor = float(blur_sigma), float(threshold), float(noise_factor)
        self.relative = float(relative)
        self.close_size, self.erode_size, self.min_area, self.strict = int(close_size), int(erode_size), \
            float(min_area), bool(strict)
        self.boundary, self.ring_sigma, self.ring_fall = boundary, float(ring_sigma), float(ring_fall)
        self.ring_rays, self.ring_reach, self.ring_inner = int(ring_rays), float(ring_reach), float(ring_inner)
        self.ring_reject, self.contrast_scale = float(ring_reject), float(contrast_scale)

    def difference(self, image: np.ndarray) -> np.ndarray:
        """The per-pixel difference to the base image, mean over the channels (grey levels, float32)."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise SettingsError(f"image must be an H x W x 3 image, got shape {image.shape}")
        if image.shape != self.base.shape:
            raise SettingsError(f"image {image.shape[:2]} and base {self.base.shape[:2]} differ in size "
                                "(both orientations work, but image and base must agree)")
        if image.dtype == np.uint8 and self._base_u8 is not None:
            return cv2.absdiff(image, self._base_u8).sum(axis=2, dtype=np.uint16).astype(np.float32) / 3
        return np.abs(image.astype(np.float32) - self.base).mean(axis=2)

    def mask(self, image: np.ndarray, diff: np.ndarray | None = None) -> np.ndarray:
        """The detection mask (uint8 0 / 255) before the contour is chosen."""
        diff = self.difference(image) if diff is None else diff
        if self.blur_sigma > 0:
            diff = cv2.GaussianBlur(diff, (0, 0), self.blur_sigma)
        centre, noise = _robust_level(diff)
        floor = max(self.threshold, centre + self.noise_factor * noise)
        # above the noise, cut at a fraction of the strongest difference: a blurred step edge
        # crosses half its height where the edge is, so the ellipse does not grow with the blur
        level = max(floor, self.relative * float(diff.max())) if diff.max() > floor else floor
        mask = (diff > level).astype(np.uint8) * 255
        if self.close_size > 1:
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (self.close_size, self.close_size))
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
        if self.erode_size > 1:
            mask = cv2.erode(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (self.erode_size, self.erode_size)))
        return mask

    def __call__(self, image: np.ndarray) -> Ellipse | None:
        diff = self.difference(image)
        mask = self.mask(image, diff)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        contours = [c for c in contours if len(c) >= 5 and cv2.contourArea(c) >= self.min_area]
        if not contours:
            if self.strict:
                raise NoContact("no contact area in the image")
            return None
        region = _ellipse(cv2.fitEllipse(max(contours, key=cv2.contourArea)))
        if self.boundary == "region":
            return region
        return self._ring(diff, region) or Ellipse(region.center, region.axes, region.angle, region.area, 0.0, 0.0)

    def _ring(self, diff: np.ndarray, region: Ellipse) -> Ellipse | None:
        """The ellipse through the points where the difference falls outwards from its ridge to
        ``ring_fall`` of the ridge, along rays from the detected centre (None: too few rays)."""
        if self.ring_sigma > 0:
            diff = cv2.GaussianBlur(diff, (0, 0), self.ring_sigma)
        (cx, cy), a = region.center, region.axes[0]
        step = 0.5
        radii = np.arange(0.0, self.ring_reach * a, step, dtype=np.float32)
        theta = np.linspace(0.0, 2 * np.pi, self.ring_rays, endpoint=False, dtype=np.float32)
        xs = cx + np.cos(theta)[:, None] * radii[None]
        ys = cy + np.sin(theta)[:, None] * radii[None]
        profiles = cv2.remap(diff, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        rays = np.arange(self.ring_rays)
        h, w = diff.shape
        inside = (xs >= 0) & (xs <= w - 1) & (ys >= 0) & (ys <= h - 1)
        # a ray that leaves the image ends at the gel's frame: samples beyond it are not the gel
        last = np.maximum(inside.sum(axis=1) - 1, 0)
        first = min(int(self.ring_inner * a / step), len(radii) - 2)
        ridge = first + np.argmax(np.where(inside, profiles, -np.inf)[:, first:], axis=1)
        peak = profiles[rays, ridge]
        # the first sample beyond the ridge below ring_fall * peak, interpolated between samples
        level = self.ring_fall * peak
        beyond = np.arange(len(radii))[None] > ridge[:, None]
        below = (profiles < level[:, None]) & beyond & inside
        fell = below.any(axis=1)
        at_frame = ~fell & (last < len(radii) - 1)          # the contact reaches the frame along this ray
        found = fell | at_frame
        j = np.where(fell, np.argmax(below, axis=1), last)
        before, after = profiles[rays, np.maximum(j - 1, 0)], profiles[rays, j]
        frac = np.clip((before - level) / np.maximum(before - after, 1e-6), 0, 1)
        r = np.where(fell, radii[np.maximum(j - 1, 0)] + frac * step, radii[last])
        points = np.stack([cx + np.cos(theta) * r, cy + np.sin(theta) * r], axis=1).astype(np.float32)
        keep = found.copy()
        for _ in range(2):                      # fit, leave out the rays far from the fit, fit again
            if keep.sum() < 6:
                return None
            fit = _ellipse(cv2.fitEllipse(points[keep]))
            residual = np.abs(_normalised_radius(points, fit) - 1)
            spread = 1.4826 * float(np.median(residual[keep])) + 1e-3
            keep = found & (residual < self.ring_reject * spread + 0.05)
        if keep.sum() < 6:
            return None
        fit = _ellipse(cv2.fitEllipse(points[keep]))
        # contrast: the ridge over the level outside the boundary, in units of the image's noise
        noise = max(_robust_level(diff)[1], 0.5)
        contrast = float(np.median(peak[keep] - profiles[keep, -1])) / noise
        confidence = float(keep.mean()) * (1.0 - np.exp(-max(contrast, 0.0) / self.contrast_scale))
        return Ellipse(fit.center, fit.axes, fit.angle, _area_inside(fit, diff.shape), confidence, contrast)


def _robust_level(diff: np.ndarray) -> tuple[float, float]:
    """The difference image's background level and noise (its median and the standard deviation
    its median absolute deviation implies), from every third pixel in each direction: a blurred
    image's neighbours are alike anyway."""
    sample = diff[::3, ::3].ravel()
    centre = float(np.median(sample))
    return centre, 1.4826 * float(np.median(np.abs(sample - centre)))


def _ellipse(fit) -> Ellipse:
    """An ``Ellipse`` from ``cv2.fitEllipse``'s ((cx, cy), (d1, d2), angle in degrees)."""
    (cx, cy), (d1, d2), angle_deg = fit
    a, b = max(d1, d2) / 2, min(d1, d2) / 2
    # OpenCV's angle belongs to the first axis (d1); turn it to the major axis
    angle = np.deg2rad(angle_deg if d1 >= d2 else angle_deg + 90.0)
    angle = float((angle + np.pi / 2) % np.pi - np.pi / 2)
    return Ellipse((float(cx), float(cy)), (float(a), float(b)), angle, float(np.pi * a * b))


def _area_inside(e: Ellipse, shape) -> float:
    """The ellipse's area within the image: a contact cannot be larger than the sensor's pad."""
    (cx, cy), a = e.center, e.axes[0]
    if cx - a >= 0 and cy - a >= 0 and cx + a <= shape[1] - 1 and cy + a <= shape[0] - 1:
        return e.area                                   # wholly inside (a bounds both axes)
    return float(min(e.area, ellipse_mask(e, shape).sum()))


def _normalised_radius(points: np.ndarray, e: Ellipse) -> np.ndarray:
    """Each point's distance from the ellipse's centre over the ellipse's radius in its direction (1 on it)."""
    vx, vy = points[:, 0] - e.center[0], points[:, 1] - e.center[1]
    c, s = np.cos(e.angle), np.sin(e.angle)
    u, w = vx * c + vy * s, -vx * s + vy * c
    return np.sqrt((u / max(e.axes[0], 1e-6)) ** 2 + (w / max(e.axes[1], 1e-6)) ** 2)


# ---- against labelled circles (``tvgd.io.digit_presses``) -----------------------------------------
def ellipse_mask(e: Ellipse, shape) -> np.ndarray:
    mask = np.zeros(shape[:2], np.uint8)
    cv2.ellipse(mask, (e.center, (2 * e.axes[0], 2 * e.axes[1]), float(np.degrees(e.angle))), 1, -1)
    return mask.astype(bool)


def circle_mask(circle, shape) -> np.ndarray:
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    x, y, r = circle
    return (xx - x) ** 2 + (yy - y) ** 2 <= r * r


def iou_with_circle(e: Ellipse | None, circle, shape) -> float:
    """Intersection over union of the ellipse and a labelled circle (0 when nothing was found)."""
    if e is None:
        return 0.0
    a, b = ellipse_mask(e, shape), circle_mask(circle, shape)
    return float((a & b).sum() / max((a | b).sum(), 1))


def area_ratio(e: Ellipse | None, circle) -> float:
    """The ellipse's area over the labelled circle's (0 when nothing was found)."""
    return 0.0 if e is None else float(e.area / (np.pi * circle[2] ** 2))
