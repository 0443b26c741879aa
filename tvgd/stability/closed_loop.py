"""Closed-loop grasping on the bench: tighten until the stability model says "stable".

Once both pads touch, the gripper holds with a small force limit; every control cycle it reads
both pads' pressure maps (as the dataset's features: kPa plus sensor noise), asks the model for
p(stable), and either stops tightening (p > threshold) and lifts, or raises the limit by the
factor ``growth``, up to the gripper's maximum. The study compares, per object, this loop with
a fixed force and with closing to the force limit: success rate (held through lift and shake),
the final grip force, and that force over the grasp's minimal holding force.

The study's threshold is 0.9, not 0.5: the model is trained on forces spread around each
grasp's minimal holding force, so where it first says p = 0.5 about half of the grasps that
look like this one still fail. On the default bench dataset the ensemble's loop held 39% of the
trials at 0.5, 86% at 0.8 and 94% at 0.9 (still at ~2x the minimal force, a seventh of a fixed
20 N grip).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from ..io.errors import SettingsError, check_settings
from ..parallel import ordered_map
from ..sim.bench import Bench
from ..sim.episodes import held, minimal_holding_force, run_grasp
from .dataset import (LOCATIONS, STABILITY_OBJECTS, StabilityDatasetSettings, taxel_readings, trial_bench,
                      trial_grasp)
from .fast import compile_predictor


def tactile_features(bench: Bench, rng: np.random.Generator | None = None, noise: float = 0.0) -> np.ndarray:
    """Both pads' pressure maps in kPa, flattened (left then right, row-major), as the dataset stores them."""
    return taxel_readings(bench.pressure_maps(), rng, noise).ravel()


@dataclass
class StabilityController:
    """A ``GripController`` for ``run_grasp``: one model decision per control cycle."""

    predict: Callable[[np.ndarray], float]    # features -> p(stable)
    growth: float = 1.15
    cycle_time: float = 0.02
    threshold: float = 0.9
    noise: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    log: list = field(default_factory=list)    # (cycle, force limit, measured grip force, p(stable), decision s)

    def __post_init__(self):
        if self.growth <= 1 or self.cycle_time <= 0 or not 0 < self.threshold < 1:
            raise SettingsError(f"growth must be above 1, cycle_time positive and threshold in (0, 1), got "
                                f"{self.growth}, {self.cycle_time}, {self.threshold}")

    def next_force(self, bench: Bench, cycle: int, force: float) -> float | None:
        t0 = time.perf_counter()
        p = self.predict(tactile_features(bench, self.rng, self.noise))
        seconds = time.perf_counter() - t0
        self.log.append((cycle, force, float(bench.pad_normal_forces().mean()), p, seconds))
        return None if p > self.threshold else force * self.growth


@dataclass(frozen=True)
class ClosedLoopSettings:
    objects: tuple = tuple(STABILITY_OBJECTS)
    trials_per_object: int = 10
    start_force: float = 0.1           # N, the grip's first force limit
    growth: float = 1.15               # force limit x growth per cycle
    cycle_time: float = 0.02           # s per control cycle
    threshold: float = 0.9             # a confident "stable": see below
    fixed_force: float = 20.0          # N, the fixed-force baseline (the simulated grasp dataset's test force)
    force_tolerance: float = 0.05      # of the minimal holding force found for each trial
    seed: int = 1000                   # trials are drawn apart from the dataset's grasps (seeds 0 ...)

    def __post_init__(self):
        check_settings(self, [
            (self.trials_per_object >= 1, "trials_per_object", "at least 1"),
            (self.start_force > 0, "start_force", "a positive force in N"),
            (self.fixed_force > 0, "fixed_force", "a positive force in N"),
            (self.growth > 1, "growth", "above 1 (the force limit grows each cycle)"),
            (self.cycle_time > 0, "cycle_time", "positive (seconds)"),
            (0 < self.threshold < 1, "closed_loop.threshold", "a probability in (0, 1)", self.threshold),
            (0 < self.force_tolerance < 1, "force_tolerance", "a fraction in (0, 1)")])


def _trial(task) -> dict:
    model, settings, data_settings, name, k = task
    s, d = ClosedLoopSettings(**settings), StabilityDatasetSettings(**data_settings)
    rng = np.random.default_rng([s.seed, list(STABILITY_OBJECTS).index(name), k])
    config = d.bench_config()
    grasp = None
    while grasp is None:
        bench = trial_bench(rng, STABILITY_OBJECTS[name], config)
        grasp = trial_grasp(bench, k % len(LOCATIONS), rng)
    controller = StabilityController(compile_predictor(model), s.growth, s.cycle_time, s.threshold,
                                     d.pressure_noise, np.random.default_rng([s.seed, list(STABILITY_OBJECTS).index(name), k, 1]))
    loop = run_grasp(bench, grasp, force=s.start_force, object_index=0, record=False, grip_controller=controller)
    fixed = run_grasp(bench, grasp, force=s.fixed_force, object_index=0, record=False)
    limit = run_grasp(bench, grasp, object_index=0, record=False)
    f_min = minimal_holding_force(bench, grasp, s.force_tolerance, object_index=0)
    log = np.array(controller.log).reshape(-1, 5)
    return {"object": name, "trial": k, "minimal_force": f_min,
            "closed_loop": {"outcome": loop.outcome, "force": loop.force_limit, "cycles": len(log),
                            "force_limits": log[:, 1].tolist(), "grip_forces": log[:, 2].tolist(),
                            "p_stable": log[:, 3].tolist(), "decision_ms": (log[:, 4] * 1000).tolist()},
            "threshold": s.threshold,
            "fixed_force": {"outcome": fixed.outcome, "force": fixed.force_limit},
            "force_limit": {"outcome": limit.outcome, "force": limit.force_limit}}


METHODS = ("closed_loop", "fixed_force", "force_limit")


def closed_loop_study(model, settings: ClosedLoopSettings = ClosedLoopSettings(),
                      data_settings: StabilityDatasetSettings = StabilityDatasetSettings(),
                      workers: int | None = None, progress: bool = True) -> list[dict]:
    """Every trial of every object, with the three methods and the grasp's minimal holding force."""
    tasks = [(model, asdict(settings), asdict(data_settings), name, k)
             for name in settings.objects for k in range(settings.trials_per_object)]
    return list(ordered_map(_trial, tasks, workers, desc="closed loop", unit="trial", progress=progress))


def summarise_closed_loop(trials: list[dict]) -> dict:
    """Per object and overall, per method: ``held_rate`` (held without slipping), mean final force, median force over
    the minimal holding force; plus the decision latency of the loop."""
    out = {}
    names = list(dict.fromkeys(t["object"] for t in trials)) + ["all"]
    for name in names:
        ts = [t for t in trials if name in ("all", t["object"])]
        row = {}
        for m in METHODS:
            forces = np.array([t[m]["force"] for t in ts])
            minimal = np.array([np.nan if t["minimal_force"] is None else t["minimal_force"] for t in ts])
            ratio = forces / minimal
            row[m] = {"held_rate": float(np.mean([held(t[m]["outcome"]) for t in ts])),
                      "mean_force": float(forces.mean()),
                      "force_over_minimal": float(np.nanmedian(ratio)) if np.isfinite(ratio).any() else None}
        row["trials"] = len(ts)
        row["mean_cycles"] = float(np.mean([t["closed_loop"]["cycles"] for t in ts]))
        out[name] = row
    latencies = np.concatenate([t["closed_loop"]["decision_ms"] for t in trials] or [np.zeros(0)])
    if latencies.size:
        out["all"]["decision_ms"] = {"median": float(np.median(latencies)), "p99": float(np.percentile(latencies, 99))}
    return out


def closed_loop_table(summary: dict) -> str:
    lines = ["| object | trials | closed loop: held (%) / force (N) / × minimal | fixed force | force limit | "
             "cycles |", "|---|---|---|---|---|---|"]

    def cell(r):
        ratio = "–" if r["force_over_minimal"] is None else f"{r['force_over_minimal']:.2f}"
        return f"{100 * r['held_rate']:.0f} / {r['mean_force']:.2f} / {ratio}"
    for name, row in summary.items():
        lines.append(f"| {name} | {row['trials']} | " + " | ".join(cell(row[m]) for m in METHODS) +
                     f" | {row['mean_cycles']:.1f} |")
    return "\n".join(lines) + "\n"
