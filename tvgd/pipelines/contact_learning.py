"""``python train.py +experiment=contact_learner``: the contact-learning experiment.

Runs the instance-based learner (``variant=contact``, ``vision`` or ``both``), the random and TD3
baselines, ``runs`` times ``attempts`` attempts each (in parallel processes), and writes in the
run directory: ``metrics.json`` (per method ``stationary_lifted_rate`` over attempts 101 on and
``early_lifted_rate`` over 1-100, each with its bootstrap interval, ``reuse_success_rate`` and
``random_success_rate`` with their attempts, the paper's ``final_window_lifted_rate`` and
``first_above_0_8``, and ``minus_random``: the paired differences from the random baseline's run
on the same poses), ``results.md``,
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

from ..contact_learning.experiment import EARLY, ExperimentSettings, experiment_tasks, run_task, summarise
from ..contact_learning.task import ContactTaskSettings
from ..io.atomic import write_text_atomic
from ..parallel import ordered_map
from .cli import flag, setting
from ..errors import SettingsError

log = logging.getLogger(__name__)


def settings_from_config(cfg: DictConfig) -> tuple[ContactTaskSettings, ExperimentSettings]:
    variant = str(cfg.variant)
    if variant not in ("contact", "vision", "both"):
        raise SettingsError(f"variant must be contact, vision or both, got {variant!r}")
    variants = ("contact", "vision") if variant == "both" else (variant,)
    policy = str(cfg.get("policy", "recover"))
    # the paper's rule beside the chosen one, on the same poses, for the comparison the report makes
    beside = tuple(f"{v}_paper" for v in variants) if flag(cfg, "paper_rule_beside") and policy != "paper" else ()
    learners = variants + beside
    baselines = tuple(cfg.baselines or ())
    unknown = [b for b in baselines if b not in ("random", "uncorrected", "td3")]
    if unknown:
        raise SettingsError(f"baselines must be among [random, uncorrected, td3], got {list(baselines)}")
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
                                    td3_noise=setting(cfg, "td3.noise", float), seed=setting(cfg, "seed", int),
                                    policy=policy)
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
    rates = {m: (v["stationary_lifted_rate"], *(v["stationary_lifted_rate_interval"] or (None, None)))
             for m, v in metrics.items()}
    figures.learning_curves(curves, s.window, out_dir / "learning_curves.png", budget=s.attempts, early=EARLY,
                            rates=rates)
    first = results[0]
    figures.block_poses(first["poses"], task_settings.block_size, task_settings.workspace, out_dir / "block_poses.png",
                        f"{first['method']} run {first['run']}: {len(first['poses'])} block poses")
    summary = {"methods": metrics, "attempts": s.attempts, "runs": s.runs, "window": s.window}
    write_text_atomic(out_dir / "metrics.json", json.dumps(summary, indent=1))
    lines = [f"Lifted rate pooled over the runs, after the start (attempts {EARLY + 1}-{s.attempts}) and over the start "
             f"(1-{EARLY}), with 95% intervals from a bootstrap over runs, then attempts; p_k: the share of reused "
             "corrections that lifted, p_r: of the others (random, or tried near a working one), with their attempts; "
             "the paired difference from random's run on the same poses; the paper's windowed curve's first attempt "
             f"above 0.8 and its value after the last attempt (window {s.window}).", "",
             f"| method | runs | attempts | stationary lifted rate ({EARLY + 1}-{s.attempts}) | early lifted rate "
             f"(1-{EARLY}) | p_k (reuse) | p_r (other) | stationary − random's, same poses (per run) | "
             "first attempt above 0.8 | final windowed lifted rate |", "|---|---|---|---|---|---|---|---|---|---|"]

    def rate(m, key):
        v, ci = m.get(key), m.get(f"{key}_interval")
        return "–" if v is None else f"{v:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"

    def share(m, key, count):
        return "–" if m.get(key) is None else f"{m[key]:.3f} ({m[count]})"
    for method, m in metrics.items():
        first_above = "–" if m["first_above_0_8"] is None else m["first_above_0_8"]
        paired = (m.get("minus_random") or {}).get("stationary_lifted_rate") or {}
        diff = "–" if paired.get("mean") is None else (f"{paired['mean']:+.3f} (" +
                                                        ", ".join(f"{d:+.3f}" for d in paired["per_run"]) + ")")
        lines.append(f"| {method} | {m['runs']} | {m['attempts']} | {rate(m, 'stationary_lifted_rate')} | "
                     f"{rate(m, 'early_lifted_rate')} | {share(m, 'reuse_success_rate', 'reuse_attempts')} | "
                     f"{share(m, 'random_success_rate', 'random_attempts')} | {diff} | {first_above} | "
                     f"{m['final_window_lifted_rate']:.2f} |")
    table = "\n".join(lines) + "\n"
    write_text_atomic(out_dir / "results.md", table)
    return {"output_dir": str(out_dir), "metrics": summary, "table": table}
