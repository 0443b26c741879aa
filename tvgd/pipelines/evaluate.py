"""``python evaluate.py ckpt_path=...``: metrics of a checkpoint on its test split, and planning.

Writes to the output folder: ``metrics.json``, ``table.md`` (the layout of the TVGD paper's
Table 2) and ``predictions.png``.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from ..datasets import GraspDataModule, normalise_batch
from ..evaluation import evaluate_prediction, summarise
from ..grasp import GraspRectangles
from ..io import FSRModel, atomic_path, write_text_atomic
from ..lit.grasp_module import maps_to_numpy
from ..models.registry import network_display_name
from ..planning import GraspPlanner, load_checkpoint, network_from_checkpoint

log = logging.getLogger(__name__)

INPUT_NAMES = {"depth": "D", "rgb": "RGB", "rgbd": "RGB-D"}


def _pct(v):
    return "–" if v is None else f"{100 * v:.1f}"


def markdown_table(rows: list[dict]) -> str:
    lines = ["| Method | Input | Params (M) | IoU accuracy (%) | Force accuracy (%) | Joint accuracy (%) | "
             "Planning time (ms) | Images |", "|---|---|---|---|---|---|---|---|"]
    for m in rows:
        lines.append(f"| {m['model']} | {m['input']} | {m['params'] / 1e6:.2f} | {_pct(m['iou_accuracy'])} | "
                     f"{_pct(m['force_accuracy'])} | {_pct(m['joint_accuracy'])} | {m['planning_time_ms']:.1f} | "
                     f"{m['n_images']} |")
    return "\n".join(lines) + "\n"


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return float(np.median(times))


def evaluate_checkpoint(ckpt_path, out_dir, data_path: str | None = None, split: str | None = None,
                        n_figures: int = 8, precision: str = "32", timing_images: int = 10) -> dict:
    from ..evaluation.figures import figure_sample, prediction_figure   # matplotlib: only when evaluating

    ckpt = load_checkpoint(ckpt_path)
    hp = ckpt["hyper_parameters"]
    dm_hp = dict(ckpt.get("datamodule_hyper_parameters") or {})
    if data_path:
        dm_hp["path"] = str(data_path)
    if split:
        dm_hp["split"] = split
    if "path" not in dm_hp:
        raise ValueError(f"{ckpt_path}: checkpoint records no dataset; pass data_path=")
    dm_hp.update(online_augment=False, num_workers=0)
    dm = GraspDataModule(**dm_hp)
    dm.setup("test")
    test = dm.datasets["test"]
    if len(test) == 0:
        raise ValueError(f"{dm_hp['path']}: the test split is empty")
    net = network_from_checkpoint(ckpt, ckpt_path)
    fsr = FSRModel(**hp["fsr"])
    planner = GraspPlanner(net, output_size=test.output_size, crop_size=test.output_size,
                           width_scale=hp["width_scale"], fsr=fsr, precision=precision, device="cpu")
    records, figures, fwd_times, plan_times = [], [], [], []
    for i in range(len(test)):
        item = test[i]
        batch = normalise_batch({k: (v[None] if torch.is_tensor(v) else [v]) for k, v in item.items()})
        fmt = planner.memory_format   # the same layout the planner feeds the network
        rgb_in, depth_in = (batch[k].contiguous(memory_format=fmt) for k in ("rgb", "depth"))
        with torch.inference_mode(), planner._autocast():
            t0 = time.perf_counter()
            pred = net(rgb_in, depth_in)
            fwd_times.append((time.perf_counter() - t0) * 1000)
        maps = maps_to_numpy(pred, 0)
        gt = GraspRectangles(item["rects"], item["volts"])
        rec = evaluate_prediction(maps, gt, width_scale=hp["width_scale"], fsr=fsr,
                                  force_tolerance_n=hp.get("force_tolerance_n", 2.0))
        records.append(rec)
        if i < timing_images:   # raw uint8 RGB + metres in, grasps with newtons out
            rgb = item["rgb"].permute(1, 2, 0).numpy()
            depth = item["depth"][0].numpy()
            plan_times.append(_median_ms(lambda: planner.plan(rgb, depth), 3))
        if len(figures) < n_figures:
            gt_maps = {k: item[k][0].float().numpy() for k in ("q", "cos2", "sin2", "width")}
            gt_maps["force"] = item["force"].float().numpy()
            figures.append(figure_sample(item["rgb"].permute(1, 2, 0).numpy(), item["depth"][0].numpy(), maps,
                                         gt_maps, item["rects"], rec["grasp"]))
    metrics = summarise(records)
    net_cfg = hp["net_config"]
    metrics.update({
        "model": network_display_name(net_cfg),
        "input": INPUT_NAMES.get(getattr(net, "inputs", "rgbd"), "RGB-D"),
        "params": int(sum(p.numel() for p in net.parameters())),
        "planning_time_ms": float(np.median(plan_times)),
        "forward_time_ms": float(np.median(fwd_times[1:] or fwd_times)),   # first call warms up
        "split": dm.split_info.note, "data": dm_hp["path"], "checkpoint": str(ckpt_path),
        "precision": precision, "device": "cpu",
    })
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = markdown_table([metrics])
    write_text_atomic(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    write_text_atomic(out_dir / "table.md", table)
    if figures:
        import matplotlib.pyplot as plt
        fig = prediction_figure(figures)
        with atomic_path(out_dir / "predictions.png") as tmp:
            fig.savefig(tmp, dpi=90)
        plt.close(fig)
    log.info("metrics: %s", out_dir / "metrics.json")
    return {**metrics, "table": table, "out_dir": str(out_dir)}


def plan_image(ckpt_path, image, depth, out_png, n_grasps: int = 3, precision: str = "32") -> list:
    """Run the planner on one RGB-D pair and draw its grasps (force in N) to ``out_png``."""
    from ..io import read_depth, read_rgb
    rgb, d = read_rgb(image), read_depth(depth)
    planner = GraspPlanner.from_checkpoint(ckpt_path, precision=precision)
    grasps = planner.plan(rgb, d, n_grasps=n_grasps)
    canvas = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    for g in grasps:
        pts = np.round(g.corners).astype(np.int32)
        cv2.polylines(canvas, [pts], True, (0, 255, 255), 2)
        cv2.line(canvas, tuple(pts[0]), tuple(pts[1]), (0, 0, 255), 2)
        label = f"q={g.quality:.2f}" + (f" F={np.mean(g.force):.1f}N" if g.force is not None else "")
        cv2.putText(canvas, label, tuple(int(v) for v in g.center), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
    with atomic_path(out_png) as tmp:
        cv2.imwrite(str(tmp), canvas)
    return grasps
