"""Per-image grasp + force evaluation and its summary (the TVGD paper's criteria).

- IoU accuracy: the top grasp matches a ground-truth rectangle (angle < 30 deg, IoU > 0.25).
- Force accuracy: among images whose top grasp matched a force-labelled rectangle, the share
  whose predicted force is within 2 N of that rectangle's label (every finger).
- Joint accuracy: among force-labelled images, the share with both.
A one-channel force head is compared with the mean of the two fingers' labels.
"""

from __future__ import annotations

import numpy as np

from ..grasp import GraspRectangles, detect_grasps, match_grasps
from ..tactile import FSRModel


def evaluate_prediction(maps: dict[str, np.ndarray], gt: GraspRectangles, *, width_scale: float,
                        fsr: FSRModel = FSRModel(), force_tolerance_n: float = 2.0) -> dict:
    """``maps``: numpy (H, W) ``q``, ``cos2``, ``sin2``, ``width`` and optional (C, H, W) ``force``."""
    force = maps.get("force")
    grasps = detect_grasps(maps["q"], maps["cos2"], maps["sin2"], maps["width"], force,
                           width_scale=width_scale, fsr=fsr, n_grasps=1)
    labelled = bool(gt.has_force.any())
    rec = {"iou_ok": False, "force_ok": None, "force_error_n": None, "labelled": labelled, "grasp": None}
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
        rec["force_ok"] = bool((err < force_tolerance_n).all())
    return rec


def summarise(records: list[dict]) -> dict:
    n = len(records)
    iou = [r["iou_ok"] for r in records]
    forced = [r for r in records if r["force_ok"] is not None]
    labelled = [r for r in records if r["labelled"]]
    out = {"n_images": n, "iou_accuracy": float(np.mean(iou)) if n else float("nan")}
    out["force_accuracy"] = float(np.mean([r["force_ok"] for r in forced])) if forced else None
    out["joint_accuracy"] = (float(np.mean([bool(r["iou_ok"] and r["force_ok"]) for r in labelled]))
                             if labelled and any(r["force_ok"] is not None for r in records) else None)
    errs = [r["force_error_n"] for r in forced]
    out["force_error_n_median"] = float(np.median(errs)) if errs else None
    return out
