"""A structured-light depth camera simulated the way it measures: a projected dot pattern, an
infrared image of it, and stereo block matching.

``tvgd.sim.depth_noise`` adds a Kinect's errors to the renderer's exact depth by rule. This
model makes them instead, as the Jacquard dataset's "stereo" depth was made (a rendered
projected pattern, matched by stereo): a projector ``baseline`` metres beside the camera (along
its +x, the image rows) throws a fixed pseudo-random dot pattern on the scene; the infrared
camera sees it on each surface, dimmed by the surface's reflectance and by the square of the
distance, over ambient light and sensor noise; OpenCV's semi-global block matching
(``cv2.StereoSGBM``, Hirschmuller 2008) finds each pixel's pattern in the projector's image, and
depth = focal x baseline / disparity. So the holes, edges and steps come from the measurement:

- projector shadows: table beside a raised object that the pattern cannot reach reads nothing
  (on the image's left side of the object, as the projector sits to the camera's right);
- block matching blurs and loses depth at depth edges; small islands are removed (speckle filter);
- dark surfaces return too little of the pattern to match above the sensor noise: holes;
- depth comes in disparity steps (``disparity_step`` pixels), so its resolution falls with the
  square of the distance, and the matcher's sub-pixel estimate leans towards whole pixels (up to
  a quarter pixel: ``depth_accuracy``), a bias that changes with the distance;
- nothing is measured outside the working range (``depth_range``).

As Cornell's depth images were, the holes are then inpainted when ``inpaint`` is set. Clear
objects are seen through (the renderer's depth through them), as ``DepthNoise`` does. The dot
pattern is the camera's own (fixed by ``pattern_seed``); the sensor noise is drawn from the
caller's generator, so a seeded scene gives the same depth image.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..io.errors import check_settings
from ..io.pcd import inpaint_depth
from .depth_noise import projector_shadow

SGBM_SUBPIXEL = 16          # StereoSGBM returns disparities in 1/16 pixel
SUBPIXEL_BIAS = 0.25        # px: the most the matcher's sub-pixel disparity leans towards whole pixels (measured: 0.23)


@dataclass(frozen=True)
class StereoDepth:
    """The stereo depth camera's make. The defaults are a Kinect v1-like camera (Cornell's): its
    baseline, range and 1/8-pixel disparity steps; the window and the post-filter were chosen so
    that the depth images' steps, noise and edges measure as the real Cornell development images'
    do (``benchmarks/depth_camera.py``)."""

    baseline: float = 0.075            # projector-camera baseline along the image rows, m (Kinect v1: 7.5 cm)
    depth_range: tuple = (0.5, 4.0)    # m: nearest and farthest depth the matcher searches (Kinect: 0.5-4 m)
    disparity_step: float = 0.125      # disparities are reported in these steps, px (Kinect v1: 1/8 px)
    dot_density: float = 0.2           # share of the projector's pixels that carry a dot
    block_size: int = 9                # the matcher's window, px (odd)
    ambient: float = 0.15              # ambient infrared light, as a share of the pattern's brightness at 1 m
    ir_noise: float = 0.03             # the infrared image's noise (std, share of full scale)
    uniqueness: int = 10               # %: a match must beat the second best by this much, else a hole
    speckle_window: int = 150          # islands of fewer pixels than this (differing in depth) become holes
    # the device's own post-filter: an edge-preserving (bilateral) smoothing of the disparity over
    # this many pixels (0 = none), which turns the matcher's disparity terraces into slopes as a
    # real sensor's output does (Cornell's depth shows sub-millimetre steps, far finer than a step)
    smoothing: float = 6.0
    pattern_seed: int = 0              # the projector's dot pattern (one per camera, fixed)
    inpaint: bool = True               # fill the holes (as Cornell's preprocessing did); else they are 0

    def __post_init__(self):
        lo, hi = self.depth_range
        checks = [(self.baseline > 0, "baseline", "above 0 m"),
                  (0 < lo < hi, "depth_range", "[near, far] m with 0 < near < far"),
                  (1 / SGBM_SUBPIXEL <= self.disparity_step <= 1, "disparity_step", f"in [1/{SGBM_SUBPIXEL}, 1] px"),
                  (0 < self.dot_density < 1, "dot_density", "in (0, 1)"),
                  (self.block_size >= 3 and self.block_size % 2 == 1, "block_size", "an odd number of pixels, 3 or more"),
                  (self.ambient >= 0 and self.ir_noise >= 0, "ambient / ir_noise", "0 or more"),
                  (0 <= self.uniqueness <= 100 and self.speckle_window >= 0, "uniqueness / speckle_window",
                   "uniqueness in [0, 100] %, speckle_window 0 or more")]
        check_settings(self, checks)

    def disparity_search(self, focal: float) -> tuple[int, int]:
        """(min_disparity, num_disparities) the matcher searches for ``depth_range`` at ``focal`` px."""
        fb = focal * self.baseline
        lo = int(np.floor(fb / self.depth_range[1]))
        n = int(np.ceil((fb / self.depth_range[0] - lo) / 16)) * 16       # SGBM wants a multiple of 16
        return lo, max(n, 16)

    def depth_step(self, z: float, focal: float) -> float:
        """The depth quantisation at distance ``z`` m: one disparity step, z^2 / (f b) x step."""
        return z ** 2 / (focal * self.baseline) * self.disparity_step

    def depth_accuracy(self, z: float, focal: float) -> float:
        """How far from the truth this camera's depth of a plain surface at ``z`` m may be (the
        median over the surface): one disparity step and the matcher's sub-pixel bias, z^2 / (f b)
        x (step + ``SUBPIXEL_BIAS``). Semi-global matching's sub-pixel estimates lean towards
        whole pixels ("pixel locking"): by up to 0.23 px measured on planes at 0.7-1.6 m."""
        return z ** 2 / (focal * self.baseline) * (self.disparity_step + SUBPIXEL_BIAS)

    def infrared_image(self, z_depth: np.ndarray, focal: float, rng: np.random.Generator,
                       rgb: np.ndarray | None = None) -> np.ndarray:
        """What the infrared camera sees (float in [0, 1]): the pattern on each surface, dimmed by
        the distance squared and the surface's reflectance (its grey level in ``rgb``; infrared
        reflectance is not visible brightness, but dark surfaces are dark in both), over ambient
        light, with sensor noise; black where the projector cannot reach."""
        z = np.maximum(np.asarray(z_depth, dtype=np.float64), 1e-3)
        rows, cols = z.shape
        fb = focal * self.baseline
        margin = sum(self.disparity_search(focal))
        pattern = dot_pattern(rows, cols + margin, self.dot_density, self.pattern_seed)
        # a surface point at column u, depth z is lit by the projector's column u - f b / z (same
        # row); the projector's image reaches ``margin`` columns further left than the camera's
        u = margin + np.arange(cols, dtype=np.float32)[None, :] - (fb / z).astype(np.float32)
        v = np.broadcast_to(np.arange(rows, dtype=np.float32)[:, None], z.shape)
        lit = cv2.remap(pattern, u, np.ascontiguousarray(v), cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                        borderValue=0)
        lit[projector_shadow(z, fb)] = 0.0
        reflectance = 0.7 if rgb is None else np.clip(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
                                                      / 255.0, 0.02, 1.0)
        # exposure set so that a mid-grey surface at 1 m fills half the range
        image = reflectance * (lit / z ** 2 + self.ambient) / 0.7 * 0.5
        image = image + rng.normal(0, self.ir_noise, z.shape)
        return np.clip(image, 0, 1).astype(np.float32)

    def measure(self, z_depth: np.ndarray, focal: float, rng: np.random.Generator,
                rgb: np.ndarray | None = None) -> np.ndarray:
        """The camera's depth (z along the optical axis, m; holes 0) of a scene whose exact
        z-depth is ``z_depth``, before inpainting."""
        rows, cols = np.shape(z_depth)
        infrared = self.infrared_image(z_depth, focal, rng, rgb)
        lo, n = self.disparity_search(focal)
        # the projector's pattern is wider than the camera's view (as a Kinect's is), so the
        # infrared image is matched with a dark margin on its left and the margin cut off after
        margin = lo + n
        reference = dot_pattern(rows, cols + margin, self.dot_density, self.pattern_seed)
        infrared = np.concatenate([np.zeros((rows, margin), np.float32), infrared], axis=1)
        matcher = cv2.StereoSGBM_create(
            minDisparity=lo, numDisparities=n, blockSize=self.block_size, P1=8 * self.block_size ** 2,
            P2=32 * self.block_size ** 2, uniquenessRatio=self.uniqueness, speckleWindowSize=self.speckle_window,
            speckleRange=2, disp12MaxDiff=1, preFilterCap=31,
            mode=cv2.STEREO_SGBM_MODE_SGBM)
        # the matcher compares local contrast: both images normalised to it, as a sensor's correlator does
        disparity = matcher.compute(_contrast(infrared), _contrast(reference))[:, margin:].astype(np.float64) / SGBM_SUBPIXEL
        valid = disparity >= lo
        disparity = np.round(disparity / self.disparity_step) * self.disparity_step
        if self.smoothing > 0:
            # within surfaces only: a 1-pixel disparity range keeps depth edges sharp, and holes (0) apart
            disparity = cv2.bilateralFilter(np.where(valid, disparity, 0).astype(np.float32), 0, 1.0,
                                            self.smoothing).astype(np.float64)
        depth = np.where(valid, focal * self.baseline / np.maximum(disparity, self.disparity_step), 0.0)
        depth[(depth < self.depth_range[0]) | (depth > self.depth_range[1])] = 0.0
        return depth.astype(np.float32)

    def apply(self, z_depth: np.ndarray, focal: float, rng: np.random.Generator, rgb: np.ndarray | None = None,
              transparent: np.ndarray | None = None, surface: np.ndarray | None = None) -> np.ndarray:
        """The camera's depth image of an exact z-depth image, holes inpainted when ``inpaint`` is
        set (else 0); the same call as ``DepthNoise.apply`` (``transparent`` and ``surface`` are
        accepted for that: the rendered depth already sees through clear objects)."""
        depth = self.measure(z_depth, focal, rng, rgb)
        holes = depth <= 0
        if self.inpaint and holes.any() and not holes.all():
            return inpaint_depth(depth, holes).astype(np.float32)
        return depth

    def to_dict(self) -> dict:
        return asdict(self)


@functools.lru_cache(maxsize=8)
def dot_pattern(rows: int, cols: int, density: float, seed: int) -> np.ndarray:
    """The projector's image (float32 in [0, 1]): pseudo-random dots of about one pixel, blurred by
    the optics. A fixed function of its arguments: one camera, one pattern (read-only)."""
    dots = (np.random.default_rng([seed, 7]).random((rows, cols)) < density).astype(np.float32)
    pattern = cv2.GaussianBlur(dots, (0, 0), 0.7)
    pattern /= pattern.max()
    pattern.setflags(write=False)
    return pattern


def _contrast(image: np.ndarray, window: float = 4.0) -> np.ndarray:
    """Local contrast (zero mean, unit spread in a Gaussian window) as uint8 for the matcher."""
    mean = cv2.GaussianBlur(image, (0, 0), window)
    spread = np.sqrt(cv2.GaussianBlur((image - mean) ** 2, (0, 0), window)) + 0.02
    return np.clip(128 + 40 * (image - mean) / spread, 0, 255).astype(np.uint8)
