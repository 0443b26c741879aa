"""LightningModule of the grasp-patch VAE: reconstruction (mean squared error per patch) plus a
weighted KL divergence to the unit Gaussian; TensorBoard shows input and reconstruction."""

from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F

from ..models.patch_vae import PatchVAE


class PatchVAEModule(L.LightningModule):
    def __init__(self, vae: PatchVAE, lr: float = 1e-3, beta: float = 1e-3, log_images: int = 8):
        super().__init__()
        self.save_hyperparameters(ignore=["vae"])
        self.vae = vae

    def losses(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        recon, mean, log_var = self.vae(x)
        reconstruction = F.mse_loss(recon.float(), x, reduction="none").flatten(1).sum(1).mean()
        kl = (-0.5 * (1 + log_var - mean ** 2 - log_var.exp()).sum(1)).mean()
        return {"loss": reconstruction + self.hparams.beta * kl, "reconstruction": reconstruction, "kl": kl,
                "recon": recon}

    def training_step(self, batch, batch_idx):
        out = self.losses(batch[0])
        self.log_dict({f"train/{k}": out[k] for k in ("loss", "reconstruction", "kl")}, prog_bar=True)
        return out["loss"]

    def validation_step(self, batch, batch_idx):
        out = self.losses(batch[0])
        self.log_dict({f"val/{k}": out[k] for k in ("loss", "reconstruction", "kl")}, prog_bar=True, sync_dist=True)
        if batch_idx == 0 and self.hparams.log_images and hasattr(self.logger, "experiment") \
                and hasattr(self.logger.experiment, "add_images"):
            n = self.hparams.log_images
            x, r = batch[0][:n].float(), out["recon"][:n].float()
            # rows: input RGB, reconstructed RGB, input height, reconstructed height
            height = lambda t: t[:, 3:4].clamp(0, 2).repeat(1, 3, 1, 1) / 2   # noqa: E731
            grid = torch.cat([x[:, :3].clamp(0, 1), r[:, :3].clamp(0, 1), height(x), height(r)])
            self.logger.experiment.add_images("val/reconstructions", grid, self.global_step)

    def configure_optimizers(self):
        return torch.optim.Adam(self.vae.parameters(), lr=self.hparams.lr)
