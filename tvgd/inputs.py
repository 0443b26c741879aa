"""The one normalisation of network inputs, shared by training, evaluation and the planner.

Two depth inputs (``depth_input``), chosen when a dataset is built and kept in its settings and in
every checkpoint trained on it, so the planner applies the same one without being told:

- ``range``: the camera's depth (m), as the published recipes feed it;
- ``height``: each pixel's height above the table. The table is fitted robustly in each input
  crop (RANSAC on 1 / depth), and the input is the table's depth minus the pixel's (m, along the
  viewing ray: the height itself for a camera looking straight down). Objects stand out by
  millimetres to centimetres instead of riding on the slope of a tilted table.

  Why 1 / depth, and a quadratic in the pixel coordinates: a plane's 1 / z is linear in the
  pixel coordinates for any pinhole camera, so no intrinsics are needed; Cornell's depth images
  hold ranges (distances along the ray), whose 1 / range over a crop is that linear function
  times a slowly varying factor, which the quadratic terms absorb (on the real Cornell crops of
  the development half, 73-80% of the pixels lie within 3 mm of the fit; a plane alone holds
  23-25%). Fitting each crop, not the whole image, leaves out the walls and floor that Cornell's
  images also show.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import torch

from .errors import SettingsError

DEPTH_INPUTS = ("range", "height")


class PlaneFitWarning(UserWarning):
    """The table plane of a depth image could not be fitted (too few table pixels)."""


@dataclass(frozen=True)
class TablePlane:
    """The table in an image: 1 / depth = a quadratic in the pixel coordinates (u: column,
    v: row, scaled to [-0.5, 0.5] by the image's size)."""

    coefficients: tuple                # of 1, u, v, u^2, u v, v^2
    table_share: float                 # share of the sampled pixels within the tolerance of the fit
    fitted: bool                       # False: the fallback (the table's depth, parallel to the image)

    def depth(self, shape) -> np.ndarray:
        return 1.0 / (_quadratic_features(*np.mgrid[:shape[0], :shape[1]], shape) @ np.asarray(self.coefficients))


def _quadratic_features(v, u, shape) -> np.ndarray:
    x, y = u / shape[1] - 0.5, v / shape[0] - 0.5
    return np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1)


def fit_table_plane(depth: np.ndarray, tolerance: float = 0.004, min_table_share: float = 0.3,
                    samples: int = 2000, seed: int = 0) -> TablePlane:
    """The table in a depth image or crop (m): RANSAC (scikit-learn) on ``samples`` pixels drawn
    with ``seed``, the table being the largest set of pixels within ``tolerance`` (m) of one fit;
    then a least-squares refit on those. Objects stand above it and are left out.

    When fewer than ``min_table_share`` of the pixels lie on it (a cluttered or close-up view), a
    ``PlaneFitWarning`` says so and the fallback is the table's depth (the 90th percentile)
    parallel to the image, so the input is then the depth relative to the table."""
    from sklearn.linear_model import LinearRegression, RANSACRegressor
    depth = np.asarray(depth, dtype=np.float64)
    h, w = depth.shape
    valid = np.flatnonzero(np.isfinite(depth.ravel()) & (depth.ravel() > 0))
    if len(valid) < 6:
        raise SettingsError(f"depth image {w}x{h} has {len(valid)} valid pixels: no table can be fitted")
    rng = np.random.default_rng(seed)
    pick = rng.choice(valid, size=min(samples, len(valid)), replace=False)
    X = _quadratic_features(*np.divmod(pick, w), depth.shape)
    z = depth.ravel()[pick]
    # a depth tolerance becomes one in 1/depth: d(1/z) = dz / z^2
    threshold = tolerance / float(np.median(z)) ** 2
    ransac = RANSACRegressor(LinearRegression(fit_intercept=False), residual_threshold=threshold, max_trials=200,
                             random_state=int(rng.integers(2 ** 31)))
    try:
        ransac.fit(X, 1.0 / z)
        coefficients = tuple(float(c) for c in ransac.estimator_.coef_)
        share = float(ransac.inlier_mask_.mean())
    except ValueError:                 # RANSAC found no consensus at all
        coefficients, share = (0.0,) * 6, 0.0
    if share >= min_table_share:
        return TablePlane(coefficients, share, True)
    warnings.warn(PlaneFitWarning(
        f"table not found in a {w}x{h} depth image: {100 * share:.0f}% of its pixels lie within "
        f"{1000 * tolerance:g} mm of one fit, below the {100 * min_table_share:.0f}% needed; using the table's "
        f"depth parallel to the image instead"), stacklevel=2)
    return TablePlane((1.0 / float(np.percentile(z, 90)),) + (0.0,) * 5, share, False)


def depth_input_image(depth: np.ndarray, depth_input: str = "range") -> tuple[np.ndarray, TablePlane | None]:
    """A depth crop (m) as the network's depth channel: the depth itself (``range``), or the height
    above the table fitted in the crop (``height``), with the fit. The one function the dataset
    builder and the planner both call, on the crop each feeds the network."""
    if depth_input not in DEPTH_INPUTS:
        raise SettingsError(f"depth_input must be one of {DEPTH_INPUTS}, got {depth_input!r}")
    if depth_input == "range":
        return depth, None
    plane = fit_table_plane(depth)
    return (plane.depth(depth.shape) - depth).astype(np.float32), plane


def recorded_depth_input(settings: dict | None) -> str:
    """The depth input a dataset's settings, or a checkpoint's ``data_settings``, record: ``range``
    where they record none (files and checkpoints made before there was a choice)."""
    return (settings or {}).get("depth_input", "range")


def check_trained_on(held: str, trained: str, data_path, ckpt_path, use: str) -> None:
    """Refuse, in one line, to ``use`` (fine-tune, evaluate) a checkpoint on a dataset file that
    holds another depth input than the one it was trained on."""
    if held != trained:
        from .io import DataFormatError
        raise DataFormatError(ckpt_path, f"it was trained on depth_input={trained} and cannot be {use} on "
                                         f"{data_path}, which holds depth_input={held}")


def normalise_inputs(rgb: torch.Tensor, depth: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """uint8 RGB ``(B, 3, H, W)`` and depth in metres ``(B, 1, H, W)`` -> float32 network inputs:
    RGB scaled to [0, 1] minus its per-image mean; depth minus its per-image mean, clipped to
    [-1, 1]. Runs on whatever device the tensors are on."""
    x = rgb.float().div_(255.0)
    x = x.sub_(x.mean(dim=(1, 2, 3), keepdim=True))
    d = depth.float()
    d = d.sub(d.mean(dim=(1, 2, 3), keepdim=True)).clamp_(-1.0, 1.0)
    return x, d
