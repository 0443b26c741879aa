"""What a structured-light depth camera (a Kinect-like one, as Cornell's) makes of a scene.

A rendered depth image is exact. A structured-light camera triangulates a projected pattern:

- its depth noise grows with the square of the distance (about 1.4 mm per m^2 for a Kinect v1,
  Khoshelham and Oude Elberink, Sensors 2012);
- it measures disparity in steps (1/8 pixel for the Kinect), so depth comes in steps that also
  grow with the square of the distance (3-4 mm at 1 m);
- the projector sits a baseline beside the camera, so a raised object hides a strip of the table
  behind it from the pattern: no depth there ("projector shadows", always on the same side);
- pixels at depth edges and on dark surfaces often return nothing, and clear plastic or glass
  either returns nothing or the table behind it.

Cornell's depth images are inpainted after this, so the holes are filled but the fills show.
``DepthNoise`` does all of it, seeded by the caller's generator.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..io.errors import check_settings
from ..io.pcd import inpaint_depth


@dataclass(frozen=True)
class DepthNoise:
    """The depth camera's errors. The defaults (a constant 0.8 mm, nothing else) are an ideal
    camera's; ``STRUCTURED_LIGHT`` is a Kinect-like one."""

    sigma: float = 0.0008               # constant part of the noise's standard deviation, m
    sigma_quadratic: float = 0.0        # part that grows with z^2: sigma + sigma_quadratic * z^2 (1 / m)
    baseline: float = 0.0               # projector-camera baseline along the image rows, m; 0 = no shadows
    disparity_step: float = 0.0         # disparity quantisation, pixels (0 = none; needs a baseline)
    edge_dropout: float = 0.0           # chance that a pixel at a depth edge (a jump of edge_jump) is lost
    edge_jump: float = 0.01             # m
    dark_dropout: float = 0.0           # chance that a pixel of a dark surface (grey level < 0.12) is lost
    transparent_dropout: float = 0.0    # share of a clear object's pixels lost (the rest see the table)
    transparent_seen: float = 0.0       # share of a clear object's pixels that read its surface (needs ``surface``)
    inpaint: bool = False               # fill the holes (as Cornell's preprocessing did); else they are 0

    def __post_init__(self):
        probabilities = (self.edge_dropout, self.dark_dropout, self.transparent_dropout, self.transparent_seen)
        checks = [(self.sigma >= 0 and self.sigma_quadratic >= 0, "sigma / sigma_quadratic", "0 or more"),
                  (self.baseline >= 0 and self.edge_jump > 0, "baseline / edge_jump", "baseline >= 0, edge_jump > 0"),
                  (self.disparity_step >= 0 and (self.disparity_step == 0 or self.baseline > 0), "disparity_step",
                   "0 or more, and only with a baseline"),
                  (all(0 <= p <= 1 for p in probabilities), "edge / dark / transparent dropout, transparent_seen",
                   "in [0, 1]")]
        check_settings(self, checks)

    def apply(self, z_depth: np.ndarray, focal: float, rng: np.random.Generator, rgb: np.ndarray | None = None,
              transparent: np.ndarray | None = None, surface: np.ndarray | None = None) -> np.ndarray:
        """The camera's reading of an exact z-depth image (metres): noisy, quantised, with holes
        (0) or holes inpainted. ``focal`` in pixels; ``rgb`` (uint8) for the dark-surface dropout;
        ``transparent`` the mask of clear objects' pixels; ``surface`` the depth with the clear
        objects in it, which ``transparent_seen`` of their pixels read (``SceneRenderer.render_clear``)."""
        z = np.asarray(z_depth, dtype=np.float64)
        if self.transparent_seen > 0 and surface is not None and transparent is not None and transparent.any():
            # the pattern comes back from a clear surface in patches: where smoothed noise is highest
            field = cv2.GaussianBlur(rng.random(z.shape), (0, 0), 3)
            cut = np.quantile(field[transparent], 1 - self.transparent_seen)
            z = np.where(transparent & (field > cut), np.asarray(surface, dtype=np.float64), z)
        lost = np.zeros(z.shape, dtype=bool)
        if self.baseline > 0:
            lost |= projector_shadow(z, focal * self.baseline)
        if self.edge_dropout > 0:
            kernel = np.ones((3, 3), np.uint8)
            jump = cv2.dilate(z, kernel) - cv2.erode(z, kernel)
            lost |= (jump > self.edge_jump) & (rng.random(z.shape) < self.edge_dropout)
        if self.dark_dropout > 0 and rgb is not None:
            grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY) / 255.0
            lost |= (grey < 0.12) & (rng.random(z.shape) < self.dark_dropout)
        if self.transparent_dropout > 0 and transparent is not None and transparent.any():
            # clear objects lose depth in blobs, not in single pixels: threshold smoothed noise
            field = cv2.GaussianBlur(rng.random(z.shape), (0, 0), 3)
            cut = np.quantile(field[transparent], self.transparent_dropout)
            lost |= transparent & (field <= cut)
        noisy = z + rng.normal(0, 1, z.shape) * (self.sigma + self.sigma_quadratic * z ** 2)
        if self.disparity_step > 0:
            fb = focal * self.baseline
            disparity = np.round(fb / np.maximum(noisy, 1e-3) / self.disparity_step) * self.disparity_step
            noisy = fb / np.maximum(disparity, self.disparity_step)
        noisy = noisy.astype(np.float32)
        if not lost.any():
            return noisy
        if self.inpaint:
            return inpaint_depth(np.where(lost, 0, noisy).astype(np.float32), lost).astype(np.float32)
        noisy[lost] = 0.0
        return noisy

    def to_dict(self) -> dict:
        return asdict(self)


def projector_shadow(z_depth: np.ndarray, focal_baseline: float) -> np.ndarray:
    """Pixels the projector cannot light. A surface point at column u and depth z lies on the
    projector's column u - fb / z (fb = focal length x baseline, in pixel metres). Along a row the
    projector sees those columns in order; a point whose projector column is passed by a point
    further right (which is nearer, as only a nearer point can be) is hidden behind it."""
    projector_column = np.arange(z_depth.shape[1])[None, :] - focal_baseline / np.maximum(z_depth, 1e-3)
    # the smallest projector column among the pixels to the right of each pixel
    right = np.minimum.accumulate(projector_column[:, ::-1], axis=1)[:, ::-1]
    right = np.concatenate([right[:, 1:], np.full((z_depth.shape[0], 1), np.inf)], axis=1)
    return right < projector_column - 0.5


# A Kinect v1-like camera (Cornell's): 7.5 cm baseline, 1/8-pixel disparity, holes inpainted.
STRUCTURED_LIGHT = DepthNoise(sigma=0.0005, sigma_quadratic=0.0014, baseline=0.075, disparity_step=0.125,
                              edge_dropout=0.5, dark_dropout=0.5, transparent_dropout=0.6, inpaint=True)
