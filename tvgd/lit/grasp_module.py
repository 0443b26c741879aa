"""LightningModule for grasp (+ force) detection. The network is injected (built by Hydra)."""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
import torchmetrics
from torch import nn

from ..evaluation import EvaluationCounts, evaluate_prediction
from ..grasp import GraspRectangles
from ..models import HEADS
from ..models.rotations import rotation_averaged
from ..tactile import FSRModel


def maps_to_numpy(pred: dict[str, torch.Tensor], i: int) -> dict[str, np.ndarray]:
    out = {k: pred[k][i, 0].float().cpu().numpy() for k in HEADS}
    if "force" in pred:
        out["force"] = pred["force"][i].float().cpu().numpy()
    return out


FORCE_LOSSES = ("log", "volts")
GEOMETRY_LOSS_PIXELS = ("all", "grasp")


class GraspDetectionModule(L.LightningModule):
    """Sum of Smooth-L1 losses over the heads; the force loss only counts force-labelled pixels.

    ``force_loss="log"`` (default) compares log newtons, so a 1 N object and a 20 N one weigh
    the same relative error and a head trained long does not drift towards the many light labels
    (in volts the FSR squeezes every light object's label together near the 0 N end);
    ``"volts"`` compares the network's target, (U - 2.5) / 2.5. ``force_loss_weight`` scales the
    force term: a log error of a few tenths is about ten times the other heads' losses together,
    and the weight keeps the shared layers' gradient from being mostly the force's. The force
    head's own weights learn at the same pace whatever the weight, since Adam normalises each
    parameter's step.

    ``geometry_loss_pixels="all"`` (the published GG-CNN / GR-ConvNet loss) counts the angle and
    width maps on every pixel, where the background's target is 0; ``"grasp"`` counts them only
    on the pixels a positive rectangle covers, the only ones the detector reads them at (the
    quality map still counts every pixel). With a few per cent of the pixels in grasps, the
    all-pixel loss mostly teaches the background to be 0.

    ``net_config`` is the network's spec (a ``tvgd.models.NETWORKS`` key and its arguments) and ``data_settings`` the dataset's
    build settings (input size, crop, width scale, FSR model), both plain data. They are stored
    in the checkpoint's hyper-parameters so that ``GraspPlanner.from_checkpoint`` can rebuild the
    network and its pre- / post-processing without unpickling any code.
    """

    def __init__(self, net: nn.Module, net_config: dict | None = None, lr: float = 1e-4,
                 weight_decay: float = 0.0, width_scale: float = 150.0, fsr: dict | None = None,
                 force_tolerance_n: float = 2.0, smooth_l1_beta: float = 1.0, log_images: int = 4,
                 channels_last: bool = False, data_settings: dict | None = None, force_loss: str = "log",
                 force_loss_weight: float = 0.1, training_data: dict | None = None,
                 geometry_loss_pixels: str = "all"):
        super().__init__()
        from ..errors import SettingsError
        if force_loss not in FORCE_LOSSES:
            raise SettingsError(f"model.force_loss must be one of {FORCE_LOSSES}, got {force_loss!r}")
        if geometry_loss_pixels not in GEOMETRY_LOSS_PIXELS:
            raise SettingsError(f"model.geometry_loss_pixels must be one of {GEOMETRY_LOSS_PIXELS}, "
                                f"got {geometry_loss_pixels!r}")
        self.save_hyperparameters(ignore=["net"])
        self.net = net.to(memory_format=torch.channels_last) if channels_last else net
        self.fsr = FSRModel(**(fsr or {}))
        self.counts = {"val": EvaluationCounts(), "test": EvaluationCounts()}
        self.mean_loss = nn.ModuleDict({"val": torchmetrics.MeanMetric(), "test": torchmetrics.MeanMetric()})
        self.test_figures: list[dict] = []
        self.test_summary: dict | None = None
        # set by evaluate (not a hyper-parameter: it is not part of the trained model): the test
        # maps averaged over this many turns of each crop (tvgd.models.rotations); validation never is
        self.test_time_rotations = 1

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.hparams.channels_last:
            rgb, depth = rgb.contiguous(memory_format=torch.channels_last), depth.contiguous(memory_format=torch.channels_last)
        return self.net(rgb, depth)

    def losses(self, pred: dict, batch: dict) -> dict[str, torch.Tensor]:
        beta = self.hparams.smooth_l1_beta
        grasp = (batch["q"] > 0).float() if self.hparams.geometry_loss_pixels == "grasp" else None
        out = {}
        for k in HEADS:
            if grasp is None or k == "q":
                out[k] = F.smooth_l1_loss(pred[k].float(), batch[k], beta=beta)
            else:                          # angle and width: the mean over the grasp pixels
                per_pixel = F.smooth_l1_loss(pred[k].float(), batch[k], beta=beta, reduction="none")
                out[k] = (per_pixel * grasp).sum() / grasp.sum().clamp_min(1.0)
        if "force" in pred:
            p = pred["force"].float()
            target = batch["force"] if p.shape[1] == batch["force"].shape[1] else batch["force"].mean(1, keepdim=True)
            mask = batch["force_mask"]
            if self.hparams.force_loss == "log":
                p, target = self._log_newtons(p), self._log_newtons(target)
            per_pixel = F.smooth_l1_loss(p, target, beta=beta, reduction="none") * mask
            out["force"] = self.hparams.force_loss_weight * per_pixel.sum() / (mask.sum() * p.shape[1]).clamp_min(1.0)
        out["total"] = sum(out.values())
        return out

    def _log_newtons(self, target: torch.Tensor) -> torch.Tensor:
        """log of the force (N) a force-head output or target stands for; a softplus keeps it
        positive (and its gradient alive) where an output means less than nothing."""
        fsr = self.fsr            # FSRModel.target_to_newtons, on tensors (it converts to numpy)
        newtons = (fsr.target_offset + fsr.target_scale * target - fsr.b) / fsr.k
        return torch.log(F.softplus(newtons, beta=20.0) + 1e-3)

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

    def _evaluation_step(self, batch: dict, stage: str) -> tuple[dict, list[dict]]:
        """The one evaluation of a batch, for validation and test alike: loss, then per-image
        grasp and force decisions counted into metrics that sum over processes."""
        pred = rotation_averaged(self, batch["rgb"], batch["depth"], self.test_time_rotations if stage == "test" else 1)
        loss = self.losses(pred, batch)
        # a mean over images weighted by batch size, pooled over processes by torchmetrics
        self.mean_loss[stage].update(loss["total"].detach(), weight=len(batch["rgb"]))
        self.log(f"{stage}/loss", self.mean_loss[stage], prog_bar=stage == "val", batch_size=len(batch["rgb"]))
        records = self._evaluate_batch(pred, batch)
        self.counts[stage].update(records)
        return pred, records

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        pred, records = self._evaluation_step(batch, "val")
        if batch_idx == 0 and self.hparams.log_images:
            self._log_image_grid(batch, pred, records)

    def test_step(self, batch: dict, batch_idx: int) -> None:
        pred, records = self._evaluation_step(batch, "test")
        for i in range(len(batch["rgb"])):        # the first images of this process, for the report's figure
            if len(self.test_figures) < self.hparams.log_images:
                self.test_figures.append(self._figure_row(batch, pred, records, i))

    def on_validation_epoch_end(self) -> None:
        self._log_summary("val")

    def on_test_epoch_start(self) -> None:
        self.test_figures = []

    def on_test_epoch_end(self) -> None:
        self.test_summary = self._log_summary("test")

    def _log_summary(self, stage: str) -> dict:
        # the counts are summed over all processes before the ratios are taken
        gather = self.all_gather if self.trainer.world_size > 1 else None
        summary = self.counts[stage].compute(gather)
        self.counts[stage].reset()
        if not self.hparams.net_config or not self.hparams.net_config.get("force_channels"):
            summary["grasp_force_accuracy"] = None       # a network without a force head reads no force
        self.log(f"{stage}/n_images", float(summary["n_images"]), sync_dist=True)
        for key in ("iou_accuracy", "force_accuracy", "joint_accuracy", "grasp_force_accuracy"):
            if summary[key] is not None:     # already the same on every process
                self.log(f"{stage}/{key}", summary[key], prog_bar=key == "iou_accuracy", sync_dist=True)
        return summary

    def _figure_row(self, batch, pred, records, i) -> dict:
        from ..evaluation.figures import figure_sample
        gt = {k: batch[k][i, 0].float().cpu().numpy() for k in HEADS}
        gt["force"] = batch["force"][i].float().cpu().numpy()
        gt["force_mask"] = batch["force_mask"][i].float().cpu().numpy().reshape(gt["q"].shape)
        return figure_sample(batch["rgb"][i].float().cpu().numpy().transpose(1, 2, 0),
                             batch["depth"][i, 0].float().cpu().numpy(), maps_to_numpy(pred, i), gt,
                             batch["rects"][i], records[i]["grasp"], fsr=self.fsr)

    def _log_image_grid(self, batch, pred, records) -> None:
        logger = self.logger
        if logger is None or not hasattr(logger.experiment, "add_figure") or self.trainer.sanity_checking:
            return
        import matplotlib.pyplot as plt

        from ..evaluation.figures import prediction_figure
        fig = prediction_figure([self._figure_row(batch, pred, records, i)
                                 for i in range(min(self.hparams.log_images, len(batch["rgb"])))])
        logger.experiment.add_figure("val/predictions", fig, global_step=self.global_step)
        plt.close(fig)

    def configure_optimizers(self) -> Any:
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
