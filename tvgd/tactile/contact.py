"""The contact area of an optical tactile sensor image (DIGIT-like), as an ellipse.

Pipeline: the per-pixel difference to the sensor's no-contact base image (mean over the three
channels), a Gaussian blur, a threshold, a morphological closing that fills the ring a rounded
press leaves (the gel's slope changes the colour at a press's rim more than at its flat
centre), an erosion, the largest contour above ``min_area``, and ``cv2.fitEllipse``.

The threshold adapts to the image: contact needs more than ``threshold`` grey levels and more
than ``noise_factor`` times the difference image's robust noise level (its median absolute
deviation), so sensor noise and a slightly stale base image do not make contact where there is
none; above that floor the cut is at ``relative`` times the strongest difference, so the ellipse
follows the press's edge rather than the blur's tail. Every threshold is a parameter. Images come in either orientation (240 x 320 or 320 x 240):
coordinates are (x, y) = (column, row) of the image as given.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Ellipse:
    center: tuple          # (x, y) pixels
    axes: tuple            # semi-axes (a, b), a >= b, pixels
    angle: float           # of the major axis, radians, from the image x axis towards y (down)
    area: float            # pixels (pi a b)


class NoContact(ValueError):
    """No contact area found (``ContactArea(strict=True)``)."""


def delta_p(image: np.ndarray, base: np.ndarray) -> float:
    """The mean per-pixel difference to the base image over the three channels (grey levels)."""
    image, base = _as_image(image, "image"), _as_image(base, "base")
    if image.shape != base.shape:
        raise ValueError(f"image {image.shape} and base {base.shape} differ in size")
    return float(np.abs(image - base).mean())


def _as_image(a, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"{name} must be an H x W x 3 image, got shape {a.shape}")
    return a.astype(np.float32)


class ContactArea:
    """``ContactArea(base)(image)`` -> ``Ellipse`` or None (``strict=True``: raises ``NoContact``)."""

    def __init__(self, base: np.ndarray, blur_sigma: float = 4.0, threshold: float = 6.0, noise_factor: float = 6.0,
                 relative: float = 0.4, close_size: int = 15, erode_size: int = 3, min_area: float = 150.0,
                 strict: bool = False):
        self.base = _as_image(base, "base")
        self._base_u8 = np.asarray(base) if np.asarray(base).dtype == np.uint8 else None
        if min(blur_sigma, threshold, noise_factor, relative, close_size, erode_size, min_area) < 0 or relative >= 1:
            raise ValueError("ContactArea's parameters must be 0 or more (relative below 1)")
        self.blur_sigma, self.threshold, self.noise_factor = float(blur_sigma), float(threshold), float(noise_factor)
        self.relative = float(relative)
        self.close_size, self.erode_size, self.min_area, self.strict = int(close_size), int(erode_size), \
            float(min_area), bool(strict)

    def mask(self, image: np.ndarray) -> np.ndarray:
        """The contact mask (uint8 0 / 255) before the contour is chosen."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"image must be an H x W x 3 image, got shape {image.shape}")
        if image.shape != self.base.shape:
            raise ValueError(f"image {image.shape[:2]} and base {self.base.shape[:2]} differ in size "
                             "(both orientations work, but image and base must agree)")
        if image.dtype == np.uint8 and self._base_u8 is not None:
            diff = cv2.absdiff(image, self._base_u8).sum(axis=2, dtype=np.uint16).astype(np.float32) / 3
        else:
            diff = np.abs(image.astype(np.float32) - self.base).mean(axis=2)
        if self.blur_sigma > 0:
            diff = cv2.GaussianBlur(diff, (0, 0), self.blur_sigma)
        # the robust noise level from every third pixel in each direction (the blur made
        # neighbours alike anyway): the median and the median absolute deviation
        sample = diff[::3, ::3].ravel()
        centre = float(np.median(sample))
        noise = 1.4826 * float(np.median(np.abs(sample - centre)))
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
        mask = self.mask(image)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        contours = [c for c in contours if len(c) >= 5 and cv2.contourArea(c) >= self.min_area]
        if not contours:
            if self.strict:
                raise NoContact("no contact area in the image")
            return None
        largest = max(contours, key=cv2.contourArea)
        (cx, cy), (d1, d2), angle_deg = cv2.fitEllipse(largest)
        a, b = max(d1, d2) / 2, min(d1, d2) / 2
        # OpenCV's angle belongs to the first axis (d1); turn it to the major axis
        angle = np.deg2rad(angle_deg if d1 >= d2 else angle_deg + 90.0)
        angle = float((angle + np.pi / 2) % np.pi - np.pi / 2)
        return Ellipse((float(cx), float(cy)), (float(a), float(b)), angle, float(np.pi * a * b))
