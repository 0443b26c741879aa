"""``python evaluate.py ckpt_path=...``: metrics of a checkpoint on its test split, and planning.

Writes to the output folder: ``metrics.json``, ``table.md`` (the layout of the TVGD paper's
Table 2) and ``predictions.png``.
"""

from __future__ import annotations

import inspect
import json
import logging
import time
from pathlib import Path

import cv2
import lightning as L
import numpy as np
import torch

from ..datasets import GraspDataModule
from ..io import atomic_path, write_text_atomic
from ..io.figures import save_figure
from ..lit import GraspDetectionModule
from ..inputs import check_trained_on, normalise_inputs, recorded_depth_input
from ..models.precision import device_type, resolve
from ..models.registry import network_display_name
from ..models.rotations import check_test_time_rotations
from ..planning import GraspPlanner, load_checkpoint, network_from_checkpoint
from ..errors import SettingsError
from .cli import route_lightning_logs

log = logging.getLogger(__name__)

INPUT_NAMES = {"depth": "D", "rgb": "RGB", "rgbd": "RGB-D"}


def _pct(v):
    return "–" if v is None else f"{100 * v:.1f}"


def markdown_table(rows: list[dict]) -> str:
    lines = ["| Method | Input | Params (M) | IoU accuracy (%) | Force accuracy (%) | Joint accuracy (%) | "
             "Predicted / label force (median) | Planning time (ms) | Images |", "|---|---|---|---|---|---|---|---|---|"]
    for m in rows:
        ratio = m.get("force_ratio_median")
        lines.append(f"| {m['model']} | {m['input']} | {m['params'] / 1e6:.2f} | {_pct(m['iou_accuracy'])} | "
                     f"{_pct(m['force_accuracy'])} | {_pct(m['joint_accuracy'])} | "
                     f"{'–' if ratio is None else f'{ratio:.2f}'} | {m['planning_time_ms']:.1f} | {m['n_images']} |")
    return "\n".join(lines) + "\n"


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return float(np.median(times))


def module_from_checkpoint(ckpt: dict, path) -> GraspDetectionModule:
    """The LightningModule of a checkpoint, rebuilt from its registry-named network and plain
    hyper-parameters (no code from the file runs)."""
    hp = ckpt["hyper_parameters"]
    accepted = inspect.signature(GraspDetectionModule).parameters
    kwargs = {k: v for k, v in hp.items() if k in accepted and k != "net"}
    # inference runs channels_last: never slower, exact, and 5-10x faster under bf16 (benchmarks/README.md)
    kwargs["channels_last"] = True
    module = GraspDetectionModule(net=network_from_checkpoint(ckpt, path), **kwargs)
    module.load_state_dict(ckpt["state_dict"])
    return module


def timings(module: GraspDetectionModule, test, n_images: int, precision: str, device) -> dict:
    """Forward and end-to-end planning time (ms, median) on the first test images: raw uint8 RGB
    and metres in, grasps with newtons out, one image at a time, as a robot would call it (with
    the module's test-time rotations; the forward time is one pass of the network)."""
    depth_input = recorded_depth_input(module.hparams.get("data_settings"))
    planner = GraspPlanner(module.net, output_size=test.output_size, crop_size=test.output_size,
                           width_scale=module.hparams.width_scale, fsr=module.fsr, precision=precision,
                           device=str(device), depth_input=depth_input, test_time_rotations=module.test_time_rotations)

    def camera_depth(item):
        d = item["depth"][0].numpy()
        # a height dataset holds heights, not the camera's depth: the planner (and its plane fit) is
        # timed on a table 1 m away with the same heights standing on it
        return 1.0 - d if depth_input == "height" else d

    fwd, plan = [], []
    first = test[0]
    planner.plan(first["rgb"].permute(1, 2, 0).numpy(), camera_depth(first))     # warm-up
    for i in range(min(n_images, len(test))):
        item = test[i]
        rgb, depth = item["rgb"].permute(1, 2, 0).numpy(), camera_depth(item)
        x = normalise_inputs(item["rgb"][None].to(planner.device), item["depth"][None].to(planner.device))
        x = [t.contiguous(memory_format=planner.memory_format) for t in x]
        with torch.inference_mode(), planner._autocast():
            fwd.append(_median_ms(lambda: planner.net(*x), 1))
        plan.append(_median_ms(lambda: planner.plan(rgb, depth), 1))
    return {"planning_time_ms": float(np.median(plan)), "forward_time_ms": float(np.median(fwd))}


def write_report(metrics: dict, figures: list[dict], out_dir) -> str:
    """``metrics.json``, ``table.md`` (the layout of the TVGD paper's Table 2) and ``predictions.png``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = markdown_table([metrics])
    write_text_atomic(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    write_text_atomic(out_dir / "table.md", table)
    if figures:
        from ..evaluation.figures import prediction_figure
        save_figure(prediction_figure(figures), out_dir / "predictions.png", dpi=90)
    log.info("metrics: %s", out_dir / "metrics.json")
    return table


def test_report(trainer: L.Trainer, module: GraspDetectionModule, datamodule: GraspDataModule, out_dir,
                precision: str = "32", timing_images: int = 10) -> dict:
    """After ``trainer.test``: the metrics of all processes' images, timings, and the files, written
    by the first process only. Returns the metrics (with ``table``) on every process."""
    test = datamodule.datasets["test"]
    metrics = dict(module.test_summary)
    net_cfg = module.hparams.net_config
    metrics.update({
        "model": network_display_name(net_cfg), "input": INPUT_NAMES.get(getattr(module.net, "inputs", "rgbd"), "RGB-D"),
        "params": int(sum(p.numel() for p in module.net.parameters())),
        "split": datamodule.split_info.note, "data": str(datamodule.hparams.path),
        "precision": precision, "device": str(module.device), "processes": trainer.world_size,
        "test_time_rotations": module.test_time_rotations,
    })
    if trainer.is_global_zero:
        metrics.update(timings(module, test, timing_images, precision, module.device))
        metrics["table"] = write_report(metrics, module.test_figures, out_dir)
    return {**metrics, "out_dir": str(out_dir)}


def evaluate_checkpoint(ckpt_path, out_dir, data_path: str | None = None, split: str | None = None,
                        n_figures: int = 8, precision: str = "auto", timing_images: int = 3,
                        accelerator: str = "auto", devices=1, batch_size: int | None = None,
                        test_time_rotations: int = 1, test_fraction: float | None = None) -> dict:
    """Test a checkpoint on its test split with the LightningModule's ``test_step`` (the code that
    validates during training), on ``accelerator`` / ``devices``; write the report to ``out_dir``.
    ``test_time_rotations=4`` averages the maps over each crop turned by quarter turns;
    ``test_fraction=1`` tests every image of the file (e.g. real images for a simulated model)."""
    precision = str(precision)               # a command line's 32 arrives as a number
    if precision not in ("auto", "32", "bf16"):
        raise SettingsError(f"precision must be 'auto', '32' or 'bf16', got {precision!r}")
    test_time_rotations = check_test_time_rotations(test_time_rotations)
    if test_fraction is not None and (isinstance(test_fraction, bool) or not isinstance(test_fraction, (int, float))
                                      or not 0 < test_fraction <= 1):
        raise SettingsError(f"test_fraction must be in (0, 1] (1: every image of the file) or null, got {test_fraction!r}")
    device = device_type(accelerator)
    ckpt = load_checkpoint(ckpt_path)
    precision = resolve(precision, device, "inference", ckpt["hyper_parameters"]["net_config"].get("name"))
    dm_hp = dict(ckpt.get("datamodule_hyper_parameters") or {})
    if data_path:
        dm_hp["path"] = str(data_path)
    if split:
        dm_hp["split"] = split
    if test_fraction is not None:         # a share of the file's images instead of the checkpoint's split
        dm_hp.update(test_fraction=float(test_fraction), folds=None)
    if "path" not in dm_hp:
        raise SettingsError(f"{ckpt_path}: checkpoint records no dataset; pass data_path=")
    dm_hp.update(online_augment=False, num_workers=0)
    if batch_size:
        dm_hp["batch_size"] = int(batch_size)
    elif device == "cpu":
        # one image at a time is faster on a CPU than the training batch (UG-Net at 336 px:
        # 60 s against 72 s for 101 images, benchmarks/README.md)
        dm_hp["batch_size"] = 1
    from .train import dataset_settings
    check_trained_on(recorded_depth_input(dataset_settings(dm_hp["path"])),
                     recorded_depth_input(ckpt["hyper_parameters"].get("data_settings")), dm_hp["path"], ckpt_path,
                     "evaluated")
    dm = GraspDataModule(**dm_hp)
    dm.setup("test")
    if len(dm.datasets["test"]) == 0:
        raise SettingsError(f"{dm_hp['path']}: the test split is empty")
    module = module_from_checkpoint(ckpt, ckpt_path)
    module.hparams.log_images = n_figures
    module.test_time_rotations = test_time_rotations
    route_lightning_logs()
    trainer = L.Trainer(accelerator=accelerator, devices=devices, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False,
                        precision="bf16-mixed" if precision == "bf16" else "32-true")
    trainer.test(module, datamodule=dm, verbose=False)
    out = test_report(trainer, module, dm, out_dir, precision, timing_images)
    out["checkpoint"] = str(ckpt_path)
    return out


def plan_image(ckpt_path, image, depth, out_png, n_grasps: int = 3, precision: str = "auto",
               test_time_rotations: int = 1) -> list:
    """Run the planner on one RGB-D pair and draw its grasps (force in N) to ``out_png``."""
    from ..io import read_depth, read_rgb
    rgb, d = read_rgb(image), read_depth(depth)
    planner = GraspPlanner.from_checkpoint(ckpt_path, precision=precision, test_time_rotations=test_time_rotations)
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
