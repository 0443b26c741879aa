"""The height correction as one scikit-learn estimator: grasp patch -> the correction z_c - z_i (m).

``make_height_corrector(vae, regressor)`` is a Pipeline of
- ``PatchEncoder``: the patch VAE's latent means (the VAE's weights held as numpy arrays, so the
  whole pipeline saves with ``skops`` and loads without running code), and
- ``regression.in_metres(regressor)``: it trains ``regressor`` on the correction in centimetres,
  as the regressor study does, while the pipeline takes and predicts metres.

It cross-validates, grid-searches and saves like the stability models, e.g.
``cross_val_score(make_height_corrector(vae, make_regressor("svr")), patches, target_m,
groups=scene, cv=GroupKFold(4))``.
"""

from __future__ import annotations

import numpy as np
import torch
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.pipeline import Pipeline

from ..errors import DataFormatError, SettingsError
from ..io.sklearn_models import load_sklearn_model, save_sklearn_model
from ..models.patch_vae import PatchVAE
from .regression import TRUSTED_TYPES, in_metres


@torch.no_grad()
def encode(vae, patches: np.ndarray, batch: int = 256) -> np.ndarray:
    """Latent means (N, latent) of patches (N, C, S, S)."""
    out = []
    for a in range(0, len(patches), batch):
        mean, _ = vae.encode(torch.as_tensor(np.asarray(patches[a:a + batch], dtype=np.float32)))
        out.append(mean.numpy())
    return np.concatenate(out) if out else np.zeros((0, vae.config["latent"]), np.float32)


class PatchEncoder(TransformerMixin, BaseEstimator):
    """Grasp patches (N, C, S, S) -> the patch VAE's latent means (N, latent). The VAE is trained
    apart (``train.py +experiment=height_vae``); ``fit`` learns nothing."""

    def __init__(self, vae_config: dict | None = None, vae_state: dict | None = None):
        self.vae_config = vae_config
        self.vae_state = vae_state

    @classmethod
    def from_vae(cls, vae: PatchVAE) -> "PatchEncoder":
        return cls(dict(vae.config), {k: v.detach().cpu().numpy() for k, v in vae.state_dict().items()})

    def vae(self) -> PatchVAE:
        """The network, built from the arrays once per process (the evaluation encodes one
        candidate at a time)."""
        if self.vae_config is None or self.vae_state is None:
            raise SettingsError("PatchEncoder needs a VAE: build it with PatchEncoder.from_vae(vae)")
        if getattr(self, "_vae", None) is None:
            net = PatchVAE(**self.vae_config)
            net.load_state_dict({k: torch.as_tensor(v) for k, v in self.vae_state.items()})
            self._vae = net.eval()
        return self._vae

    def set_params(self, **params):
        self._vae = None                         # built again from the new arrays
        return super().set_params(**params)

    def __getstate__(self):
        state = super().__getstate__()
        state.pop("_vae", None)                  # a saved encoder holds arrays only, never a torch module
        return state

    def fit(self, X, y=None):
        return self

    def transform(self, X) -> np.ndarray:
        with torch.inference_mode():
            return encode(self.vae(), np.asarray(X, dtype=np.float32))


def make_height_corrector(vae: PatchVAE, regressor) -> Pipeline:
    """Patch -> correction (m): the VAE's latent means, then ``regressor`` trained in cm."""
    return Pipeline([("encode", PatchEncoder.from_vae(vae)), ("correct", in_metres(regressor))])


CORRECTOR_TRUSTED_TYPES = TRUSTED_TYPES + ["tvgd.height.corrector.PatchEncoder"]


def save_height_corrector(corrector: Pipeline, path):
    return save_sklearn_model(corrector, path)


def load_height_corrector(path) -> Pipeline:
    """A corrector saved by ``save_height_corrector``; refused if it names any type outside
    ``CORRECTOR_TRUSTED_TYPES``, or if its encoder's embedded VAE (config and arrays) is not one
    that can be built: checked on load, before ``predict`` would allocate the network."""
    corrector = load_sklearn_model(path, CORRECTOR_TRUSTED_TYPES)
    steps = corrector.steps if isinstance(corrector, Pipeline) else []
    for name, step in steps:
        if isinstance(step, PatchEncoder):
            _check_encoder(step, path, f"{name}.vae_config")
    return corrector


def _check_encoder(encoder: PatchEncoder, path, field: str) -> None:
    from ..models.checkpoints import shape_mismatch
    from ..models.patch_vae import checked_vae_shapes
    want = checked_vae_shapes(encoder.vae_config, path, field)
    state, state_field = encoder.vae_state, field.removesuffix("config") + "state"
    if not isinstance(state, dict):
        raise DataFormatError(path, f"{state_field} must map tensor names to arrays, got {type(state).__name__}")
    not_arrays = [k for k, v in state.items() if not isinstance(v, np.ndarray) or v.dtype.kind not in "fiu"]
    if not_arrays:
        raise DataFormatError(path, f"{state_field} entries {not_arrays[:3]} are not numeric arrays")
    mismatch = shape_mismatch(want, {k: v.shape for k, v in state.items()})
    if mismatch:
        raise DataFormatError(path, f"the encoder's arrays do not fit its {field} {encoder.vae_config} ({mismatch})")
    not_finite = [k for k, v in state.items() if not np.isfinite(v).all()]
    if not_finite:
        raise DataFormatError(path, f"{state_field} entries {not_finite[:3]} hold NaN or infinity")
