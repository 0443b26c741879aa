"""A convolutional VAE of grasp patches (the grasp-height method's encoder).

Input (B, C, S, S) patches, S a multiple of 8 (the default 7 x 32 x 32: RGB, height, normals);
three stride-2 convolutions down to S/8, a latent Gaussian of ``latent`` dimensions, and the
mirror image back up. The latent mean is the grasp's representation for the height regressors.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch
from torch import nn
from ..errors import SettingsError


class PatchVAE(nn.Module):
    def __init__(self, channels: int = 7, size: int = 32, latent: int = 16, width: int = 32):
        super().__init__()
        if size % 8 or size < 8:
            raise SettingsError(f"the patch size must be a multiple of 8, got {size}")
        self.config = {"channels": channels, "size": size, "latent": latent, "width": width}
        w, s = width, size // 8

        def down(a, b):
            return nn.Sequential(nn.Conv2d(a, b, 4, 2, 1), nn.BatchNorm2d(b), nn.LeakyReLU(0.2))

        def up(a, b):
            return nn.Sequential(nn.ConvTranspose2d(a, b, 4, 2, 1), nn.BatchNorm2d(b), nn.LeakyReLU(0.2))

        self.encoder = nn.Sequential(down(channels, w), down(w, 2 * w), down(2 * w, 4 * w), nn.Flatten())
        self.mean = nn.Linear(4 * w * s * s, latent)
        self.log_var = nn.Linear(4 * w * s * s, latent)
        self.expand = nn.Sequential(nn.Linear(latent, 4 * w * s * s), nn.Unflatten(1, (4 * w, s, s)))
        self.decoder = nn.Sequential(up(4 * w, 2 * w), up(2 * w, w), nn.ConvTranspose2d(w, channels, 4, 2, 1))

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(x)
        return self.mean(h), self.log_var(h).clamp(-10, 10)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.expand(z))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mean, log_var = self.encode(x)
        z = mean + torch.randn_like(mean) * torch.exp(0.5 * log_var) if self.training else mean
        return self.decode(z), mean, log_var


def save_patch_vae(vae: PatchVAE, path, training_data: dict | None = None) -> Path:
    """Weights as ``.safetensors`` with the architecture as plain JSON in its metadata, and what
    it was trained on (``training_data``: the dataset's seed and object names), so that a study
    can check that the VAE never saw its scenes (``patch_vae_training_data``)."""
    from safetensors.torch import save_file

    from ..io.atomic import atomic_path
    path = Path(path)
    state = {k: v.detach().cpu().contiguous() for k, v in vae.state_dict().items()}
    metadata = {"patch_vae": json.dumps(vae.config)}
    if training_data is not None:
        metadata["training_data"] = json.dumps(training_data)
    with atomic_path(path, suffix=".safetensors") as tmp:
        save_file(state, str(tmp), metadata=metadata)
    return path


def patch_vae_training_data(path) -> dict | None:
    """The ``training_data`` a VAE file records (None when it records none)."""
    from safetensors import safe_open
    with safe_open(str(path), "pt") as f:
        meta = f.metadata() or {}
    return json.loads(meta["training_data"]) if "training_data" in meta else None


# the largest VAE a file may describe: the paper's is about 0.2 M parameters
MAX_VAE_PARAMETERS = 50_000_000


def checked_vae_shapes(config, path, field: str) -> dict:
    """The tensor shapes of the VAE ``config`` (read from ``path`` under ``field``) describes,
    after its schema (``tvgd.io.records.PatchVAEConfig``) and its size are checked: built on the
    ``meta`` device, so nothing is allocated; a ``DataFormatError`` naming the field otherwise."""
    from ..io.errors import DataFormatError
    from ..io.records import PatchVAEConfig, checked_record
    config = checked_record(PatchVAEConfig, config, path, field).model_dump()
    with torch.device("meta"):
        shapes = {k: tuple(v.shape) for k, v in PatchVAE(**config).state_dict().items()}
    n = sum(math.prod(s) for s in shapes.values())
    if n > MAX_VAE_PARAMETERS:
        raise DataFormatError(path, f"{field} {config} describes a VAE of {n:,} parameters, more than "
                                    f"{MAX_VAE_PARAMETERS:,}: not built")
    return shapes


def load_patch_vae(path) -> PatchVAE:
    """A VAE saved by ``save_patch_vae`` (tensors and integers only: nothing in the file runs).

    The metadata is checked, and the network it describes is built on the ``meta`` device and
    compared with the tensors the file stores, before anything is allocated."""
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import load_file

    from ..io.errors import DataFormatError
    from .checkpoints import shape_mismatch
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such VAE file (train one with python train.py +experiment=height_vae)")
    try:
        with safe_open(str(path), "pt") as f:
            meta = f.metadata() or {}
            shapes = {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}
    except (SafetensorError, OSError) as e:
        raise DataFormatError(path, f"not a safetensors file ({e})") from None
    if "patch_vae" not in meta:
        raise DataFormatError(path, "not a patch VAE: its metadata has no 'patch_vae' entry")
    try:
        config = json.loads(meta["patch_vae"])
    except json.JSONDecodeError as e:
        raise DataFormatError(path, f"patch_vae metadata is not valid JSON ({e})") from None
    want = checked_vae_shapes(config, path, "patch_vae")
    mismatch = shape_mismatch(want, shapes)
    if mismatch:
        raise DataFormatError(path, f"the stored tensors do not fit the patch_vae metadata {config} ({mismatch})")
    from .checkpoints import check_weights_compute
    state = load_file(str(path))
    check_weights_compute(state, path)
    vae = PatchVAE(**config)
    vae.load_state_dict(state)
    return vae.eval()
