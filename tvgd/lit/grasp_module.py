"""LightningModule for grasp (+ force) detection. The network is injected (built by Hydra)."""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..evaluation import evaluate_prediction, summarise
from ..grasp import GraspRectangles
from ..io import FSRModel
from ..models import HEADS


def maps_to_numpy(pred: dict[str, torch.Tensor], i: int) -> dict[str, np.ndarray]:
    out = {k: pred[k][i, 0].float().cpu().numpy() for k in HEADS}
    if "force" in pred:
        out["force"] = pred["force"][i].float().cpu().numpy()
    return out


class GraspDetectionModule(L.LightningModule):
    """Sum of Smooth-L1 losses over the heads; the force loss only counts force-labelled pixels.

    ``net_config`` is the network's spec (a ``tvgd.models.NETWORKS`` key and its arguments) and ``data_settings`` the dataset's
    build settings (input size, crop, width scale, FSR model), both plain data. They are stored
    in the checkpoint's hyper-parameters so that ``GraspPlanner.from_checkpoint`` can rebuild the
    network and its pre- / post-processing without unpickling any code.
    """

    def __init__(self, net: nn.Module, net_config: dict | None = None, lr: float = 1e-4,
                 weight_decay: float = 0.0, width_scale: float = 150.0, fsr: dict | None = None,
                 force_tolerance_n: float = 2.0, smooth_l1_beta: float = 1.0, log_images: int = 4,
                 channels_last: bool = False, data_settings: dict | None = None):
        super().__init__()
        self.save_hyperparameters(ignore=["net"])
        self.net = net.to(memory_format=torch.channels_last) if channels_last else net
        self.fsr = FSRModel(**(fsr or {}))
        self._val_records: list[dict] = []

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.hparams.channels_last:
            rgb, depth = rgb.contiguous(memory_format=torch.channels_last), depth.contiguous(memory_format=torch.channels_last)
        return self.net(rgb, depth)

    def losses(self, pred: dict, batch: dict) -> dict[str, torch.Tensor]:
        beta = self.hparams.smooth_l1_beta
        out = {k: F.smooth_l1_loss(pred[k].float(), batch[k], beta=beta) for k in HEADS}
        if "force" in pred:
            p = pred["force"].float()
            target = batch["force"] if p.shape[1] == batch["force"].shape[1] else batch["force"].mean(1, keepdim=True)
            mask = batch["force_mask"]
            per_pixel = F.smooth_l1_loss(p, target, beta=beta, reduction="none") * mask
            out["force"] = per_pixel.sum() / (mask.sum() * p.shape[1]).clamp_min(1.0)
        out["total"] = sum(out.values())
        return out

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        loss = self.losses(self(batch["rgb"], batch["depth"]), batch)
        self.log_dict({f"train/loss_{k}": v for k, v in loss.items() if k != "total"},
                      batch_size=len(batch["rgb"]))
        self.log("train/loss", loss["total"], prog_bar=True, batch_size=len(batch["rgb"]))
        return loss["total"]

    def _evaluate_batch(self, pred: dict, batch: dict) -> list[dict]:
        records = []
        for i in range(len(batch["rgb"])):
            gt = GraspRectangles(batch["rects"][i], batch["volts"][i])
            records.append(evaluate_prediction(maps_to_numpy(pred, i), gt, width_scale=self.hparams.width_scale,
                                               fsr=self.fsr, force_tolerance_n=self.hparams.force_tolerance_n))
        return records

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        pred = self(batch["rgb"], batch["depth"])
        loss = self.losses(pred, batch)
        self.log("val/loss", loss["total"], prog_bar=True, batch_size=len(batch["rgb"]), sync_dist=True)
        records = self._evaluate_batch(pred, batch)
        self._val_records.extend(records)
        if batch_idx == 0 and self.hparams.log_images:
            self._log_image_grid(batch, pred, records)

    def on_validation_epoch_end(self) -> None:
        # metric over this process's images; under DDP the logged value is the mean over processes
        s = summarise(self._val_records)
        self._val_records = []
        self.log("val/iou_accuracy", s["iou_accuracy"], prog_bar=True, sync_dist=True)
        if s["force_accuracy"] is not None:
            self.log("val/force_accuracy", s["force_accuracy"], sync_dist=True)
        if s["joint_accuracy"] is not None:
            self.log("val/joint_accuracy", s["joint_accuracy"], sync_dist=True)

    def _log_image_grid(self, batch, pred, records) -> None:
        logger = self.logger
        if logger is None or not hasattr(logger.experiment, "add_figure") or self.trainer.sanity_checking:
            return
        from ..evaluation.figures import figure_sample, prediction_figure
        import matplotlib.pyplot as plt

        samples = []
        for i in range(min(self.hparams.log_images, len(batch["rgb"]))):
            gt = {k: batch[k][i, 0].float().cpu().numpy() for k in HEADS}
            gt["force"] = batch["force"][i].float().cpu().numpy()
            samples.append(figure_sample(batch["rgb"][i].float().cpu().numpy().transpose(1, 2, 0),
                                         batch["depth"][i, 0].float().cpu().numpy(), maps_to_numpy(pred, i), gt,
                                         batch["rects"][i], records[i]["grasp"]))
        fig = prediction_figure(samples)
        logger.experiment.add_figure("val/predictions", fig, global_step=self.global_step)
        plt.close(fig)

    def configure_optimizers(self) -> Any:
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
