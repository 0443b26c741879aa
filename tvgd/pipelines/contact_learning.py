"""``python train.py +experiment=contact_learner``: the contact-learning experiment.

Runs the instance-based learner (``variant=contact``, ``vision`` or ``both``), the random and TD3
baselines, ``runs`` times ``attempts`` attempts each (in parallel processes), and writes in the
run directory: ``metrics.json`` (per method ``final_window_lifted_rate``, ``first_above_0_8``,
and ``minus_random``: the paired differences from the random baseline's run on the same poses),
``learning_curves.csv`` / ``.png``, ``block_poses.png`` and each learner run's memory
(``memory_<variant>_run<k>.h5``; ``resume_from=<an earlier run directory>`` continues them).
"""

from __future__ import annotations

import csv
import io
import json
import logging
from pathlib import Path

from omegaconf import DictConfig

from ..contact_learning.experiment import (LEARNERS, ExperimentSettings, experiment_tasks, run_task,
                                           summarise)
from ..contact_learning.task import ContactTaskSettings
from ..io.atomic import write_text_atomic
from ..parallel import ordered_map
from .cli import setting
from ..errors import SettingsError

log = logging.getLogger(__name__)


def settings_from_config(cfg: DictConfig) -> tuple[ContactTaskSettings, ExperimentSettings]:
    variant = str(cfg.variant)
    if variant not in ("contact", "vision", "both"):
        raise SettingsError(f"variant must be contact, vision or both, got {variant!r}")
    learners = LEARNERS if variant == "both" else (variant,)
    baselines = tuple(cfg.baselines or ())
    t = cfg.task
    task = ContactTaskSettings(block_size=setting(t, "block_size", (tuple, float)),
                               workspace=setting(t, "workspace", float), pad_grid=setting(t, "pad_grid", (tuple, int)),
                               touch_force=setting(t, "touch_force", float),
                               grasp_force=setting(t, "grasp_force", float),
                               correction_limits=setting(t, "correction_limits", (tuple, float)),
                               lifted_aperture=setting(t, "lifted_aperture", float),
                               skin_noise=setting(t, "skin_noise", float), depth_noise=setting(t, "depth_noise", float))
    experiment = ExperimentSettings(methods=learners + baselines, runs=setting(cfg, "runs", int),
                                    attempts=setting(cfg, "attempts", int), window=setting(cfg, "window", int),
                                    k=setting(cfg, "k", int), td3_long_attempts=setting(cfg, "td3.long_attempts", int),
                                    td3_learning_starts=setting(cfg, "td3.learning_starts", int),
                                    td3_noise=setting(cfg, "td3.noise", float), seed=setting(cfg, "seed", int))
    return task, experiment


def run_contact_learning(cfg: DictConfig) -> dict:
    from ..contact_learning import figures
    task_settings, s = settings_from_config(cfg)
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    resume = Path(cfg.resume_from) if cfg.get("resume_from") else None
    if resume is not None and not resume.is_dir():
        raise FileNotFoundError(f"{resume}: resume_from must be the run directory of an earlier experiment")
    tasks = experiment_tasks(task_settings, s, out_dir, resume)
    total = sum(t[2] for t in tasks)
    log.info("%d runs, %d attempts in all", len(tasks), total)
    results = list(ordered_map(run_task, tasks, cfg.get("workers"), desc="contact learning", unit="attempt",
                               progress=cfg.get("progress", True), size=lambda t: t[2]))
    order = {m: k for k, m in enumerate(s.methods + ("td3_long",))}
    results.sort(key=lambda r: (order[r["method"]], r["run"]))
    curves, metrics = summarise(results, s.window)

    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["method", "attempt", "mean_window_lifted_rate", *[f"run{k}" for k in range(s.runs)]])
    for method, c in curves.items():
        for t, value in enumerate(c["mean"]):
            writer.writerow([method, t + 1, f"{value:.4f}", *[f"{run[t]:.4f}" for run in c["runs"]]])
    write_text_atomic(out_dir / "learning_curves.csv", buffer.getvalue())
    figures.learning_curves(curves, s.window, out_dir / "learning_curves.png", budget=s.attempts)
    first = results[0]
    figures.block_poses(first["poses"], task_settings.block_size, task_settings.workspace, out_dir / "block_poses.png",
                        f"{first['method']} run {first['run']}: {len(first['poses'])} block poses")
    summary = {"methods": metrics, "attempts": s.attempts, "runs": s.runs, "window": s.window}
    write_text_atomic(out_dir / "metrics.json", json.dumps(summary, indent=1))
    lines = ["| method | runs | attempts | final windowed lifted rate | first attempt above 0.8 | lifted rate | "
             "lifted rate − random's, same poses (per run) |", "|---|---|---|---|---|---|---|"]
    for method, m in metrics.items():
        first_above = "–" if m["first_above_0_8"] is None else m["first_above_0_8"]
        paired = m.get("minus_random")
        diff = "–" if paired is None else (f"{paired['lifted_rate']['mean']:+.2f} (" +
                                           ", ".join(f"{d:+.2f}" for d in paired["lifted_rate"]["per_run"]) + ")")
        lines.append(f"| {method} | {m['runs']} | {m['attempts']} | {m['final_window_lifted_rate']:.2f} | {first_above} | "
                     f"{m['lifted_rate']:.2f} | {diff} |")
    table = "\n".join(lines) + "\n"
    write_text_atomic(out_dir / "results.md", table)
    return {"output_dir": str(out_dir), "metrics": summary, "table": table}
