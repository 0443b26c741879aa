"""Per-image grasp + force evaluation and its summary (the TVGD paper's criteria).

- IoU accuracy: the top grasp matches a ground-truth rectangle (angle < 30 deg, IoU > 0.25).
- Force accuracy: among images whose top grasp matched a force-labelled rectangle, the share
  whose predicted force is within 2 N of that rectangle's label (every finger).
- Joint accuracy: among force-labelled images, the share with both.
- Grasp + force accuracy: among force-labelled images, the share whose top grasp matched a
  labelled rectangle with a predicted force within ``FORCE_RATIO_BAND`` times its label. This is
  the checkpoint criterion of the force models. The 2 N tolerance is met by nearly any force of
  the right size on light objects (a prediction anywhere from 0 to 3.6 N passes at a 1.6 N label),
  so joint accuracy barely differs from IoU accuracy there. A relative band is strict on light and
  heavy objects alike, and at the bench's labels (1.5x the minimal holding force) 2/3-4/3 of the
  label is 1-2x the minimal force: enough to hold, at most twice what was needed.
A one-channel force head is compared with the mean of the two fingers' labels.
"""

from __future__ import annotations

import numpy as np
import torch

from ..grasp import GraspRectangles, detect_grasps, match_grasps
from ..tactile import FSRModel

FORCE_RATIO_BAND = (2 / 3, 4 / 3)    # predicted / label force counted right by the grasp + force accuracy


def evaluate_prediction(maps: dict[str, np.ndarray], gt: GraspRectangles, *, width_scale: float,
                        fsr: FSRModel = FSRModel(), force_tolerance_n: float = 2.0) -> dict:
    """``maps``: numpy (H, W) ``q``, ``cos2``, ``sin2``, ``width`` and optional (C, H, W) ``force``."""
    force = maps.get("force")
    grasps = detect_grasps(maps["q"], maps["cos2"], maps["sin2"], maps["width"], force,
                           width_scale=width_scale, fsr=fsr, n_grasps=1)
    labelled = bool(gt.has_force.any())
    rec = {"iou_ok": False, "force_ok": None, "force_error_n": None, "force_ratio": None, "force_ratio_ok": None,
           "labelled": labelled, "grasp": None}
    if not grasps:
        return rec
    g = grasps[0]
    rec["grasp"] = g
    match = int(match_grasps(g.corners[None], gt)[0])
    rec["iou_ok"] = match >= 0
    if force is not None and match >= 0 and gt.has_force[match]:
        gt_n = fsr.volts_to_newtons(gt.volts[match])
        pred_n = np.asarray(g.force)
        if np.asarray(force).reshape(-1, *maps["q"].shape).shape[0] == 1:
            gt_n = np.full(2, gt_n.mean())
        err = np.abs(pred_n - gt_n)
        rec["force_error_n"] = float(err.max())
        rec["force_ratio"] = float(pred_n.mean() / max(gt_n.mean(), 1e-6))    # predicted / label
        rec["force_ok"] = bool((err < force_tolerance_n).all())
        rec["force_ratio_ok"] = bool(FORCE_RATIO_BAND[0] <= rec["force_ratio"] <= FORCE_RATIO_BAND[1])
    return rec


class EvaluationCounts:
    """The summary of per-image records (``evaluate_prediction``), kept as sums (and the force
    errors as a list) so that
    several processes' counts add up: under DDP the accuracies are those of all images together,
    not a mean of per-process means. ``gather`` is the process group's all-gather (Lightning's
    ``LightningModule.all_gather``); without one the counts are this process's."""

    KEYS = ("images", "iou_ok", "force_judged", "force_ok", "labelled", "joint_ok", "grasp_force_ok")

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.counts = dict.fromkeys(self.KEYS, 0)
        self.force_errors: list[float] = []
        self.force_ratios: list[float] = []

    def update(self, records: list[dict]) -> None:
        c = self.counts
        for r in records:
            c["images"] += 1
            c["iou_ok"] += int(r["iou_ok"])
            c["labelled"] += int(r["labelled"])
            if r["force_ok"] is not None:
                c["force_judged"] += 1
                c["force_ok"] += int(r["force_ok"])
                self.force_errors.append(float(r["force_error_n"]))
                self.force_ratios.append(float(r["force_ratio"]))
            c["joint_ok"] += int(bool(r["iou_ok"] and r["force_ok"]))
            c["grasp_force_ok"] += int(bool(r["iou_ok"] and r.get("force_ratio_ok")))

    def compute(self, gather=None) -> dict:
        counts = torch.tensor([self.counts[k] for k in self.KEYS], dtype=torch.float64)
        errors = _gathered(self.force_errors, gather)
        ratios = _gathered(self.force_ratios, gather)
        if gather is not None:
            counts = gather(counts).reshape(-1, len(self.KEYS)).sum(0)
        c = dict(zip(self.KEYS, (int(v) for v in counts.cpu())))
        return {"n_images": c["images"],
                "iou_accuracy": c["iou_ok"] / c["images"] if c["images"] else float("nan"),
                "force_accuracy": c["force_ok"] / c["force_judged"] if c["force_judged"] else None,
                "joint_accuracy": c["joint_ok"] / c["labelled"] if c["labelled"] and c["force_judged"] else None,
                # 0 (not undefined) while no top grasp has matched yet, so a checkpoint criterion has a value
                "grasp_force_accuracy": c["grasp_force_ok"] / c["labelled"] if c["labelled"] else None,
                "force_error_n_median": float(errors.median()) if errors.numel() else None,
                "force_ratio_median": float(ratios.median()) if ratios.numel() else None}


def _gathered(values: list[float], gather=None) -> torch.Tensor:
    """``values`` of every process: the ragged lists are padded to the longest with NaN,
    gathered, and the pads dropped."""
    t = torch.tensor(values, dtype=torch.float64)
    if gather is None:
        return t
    longest = int(gather(torch.tensor([len(t)])).max())
    padded = torch.full((longest,), float("nan"), dtype=torch.float64)
    padded[:len(t)] = t
    t = gather(padded).reshape(-1)
    return t[~torch.isnan(t)]
