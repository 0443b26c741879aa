"""Closed-loop grasping on the bench: tighten until the stability model says "stable".

Once both pads touch, the gripper holds with a small force limit; every control cycle it reads
both pads' pressure maps (as the dataset's features: Pa plus sensor noise), asks the model for
p(stable), and either stops tightening (p > threshold) and lifts, or raises the limit by the
factor ``growth``, up to the gripper's maximum. The study compares, per object, this loop with
a fixed force and with closing to the force limit: success rate (held through lift and shake),
the final grip force, and that force over the grasp's minimal holding force.

The threshold is chosen on validation trials, never on the trials the study reports: with
``threshold=None`` and candidate ``thresholds``, ``threshold_sweep`` runs the loop at every
candidate on trials drawn from ``validation_seed`` (the test trials come from ``seed``), and
``choose_threshold`` takes the candidate that held the most validation trials, the one with the
least force over the minimal holding force among equals. A threshold well above 0.5 wins: the
model is trained on forces spread around each grasp's minimal holding force, so where it first
says p = 0.5 about half of the grasps that look like this one still fail.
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
from .deploy import DeployedModel


def tactile_features(bench: Bench, rng: np.random.Generator | None = None, noise: float = 0.0) -> np.ndarray:
    """Both pads' pressure maps in Pa, flattened (left then right, row-major), as the dataset stores them."""
    return taxel_readings(bench.pressure_maps(), rng, noise).ravel()


@dataclass
class StabilityController:
    """A ``GripController`` for ``run_grasp``: one model decision per control cycle."""

    predict: Callable[[np.ndarray], float]    # features -> p(stable)
    growth: float = 1.15
    cycle_time: float = 0.02
    threshold: float = 0.9
    noise: float = 0.0
    rng: np.random.Generator | None = None    # the pads' read-out noise; required when noise > 0
    log: list = field(default_factory=list)    # (cycle, force limit, measured grip force, p(stable), decision s)

    def __post_init__(self):
        if self.growth <= 1 or self.cycle_time <= 0 or not 0 < self.threshold < 1:
            raise SettingsError(f"growth must be above 1, cycle_time positive and threshold in (0, 1), got "
                                f"{self.growth}, {self.cycle_time}, {self.threshold}")
        if self.noise > 0 and self.rng is None:
            raise SettingsError("StabilityController: noise > 0 needs rng, a seeded numpy Generator")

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
    threshold: float | None = None     # stop when p(stable) exceeds it; None: chosen on the validation trials
    thresholds: tuple = (0.5, 0.7, 0.8, 0.9, 0.95)   # the candidates swept on the validation trials
    validation_trials_per_object: int = 6
    validation_seed: int = 2000        # validation trials: their own seeds, apart from the test trials'
    fixed_force: float = 20.0          # N, the fixed-force baseline (the simulated grasp dataset's test force)
    force_tolerance: float = 0.05      # of the minimal holding force found for each trial
    seed: int = 1000                   # trials are drawn apart from the dataset's grasps (seeds 0 ...)

    def __post_init__(self):
        check_settings(self, [
            (self.trials_per_object >= 1, "trials_per_object", "at least 1"),
            (self.validation_trials_per_object >= 1 or not self.thresholds, "validation_trials_per_object",
             "at least 1 when thresholds are swept"),
            (self.validation_seed != self.seed, "closed_loop.validation_seed",
             f"a seed other than the test trials' ({self.seed})", self.validation_seed),
            (all(0 < t < 1 for t in self.thresholds), "closed_loop.thresholds", "probabilities in (0, 1)",
             list(self.thresholds)),
            (self.threshold is not None or bool(self.thresholds), "closed_loop.threshold",
             "a probability in (0, 1), or 'validation' with candidate closed_loop.thresholds to choose from"),
            (self.start_force > 0, "start_force", "a positive force in N"),
            (self.fixed_force > 0, "fixed_force", "a positive force in N"),
            (self.growth > 1, "growth", "above 1 (the force limit grows each cycle)"),
            (self.cycle_time > 0, "cycle_time", "positive (seconds)"),
            (self.threshold is None or 0 < self.threshold < 1, "closed_loop.threshold", "a probability in (0, 1)",
             self.threshold),
            (0 < self.force_tolerance < 1, "force_tolerance", "a fraction in (0, 1)")])


def _trial(task) -> dict:
    """One trial: the loop at each threshold (the first is the study's), and with ``baselines``
    the fixed force and the force limit on the same grasp; the grasp's minimal holding force."""
    predict, settings, data_settings, name, k, seed, thresholds, baselines = task
    s, d = ClosedLoopSettings(**settings), StabilityDatasetSettings(**data_settings)
    index = list(STABILITY_OBJECTS).index(name)
    rng = np.random.default_rng([seed, index, k])
    config = d.bench_config()
    grasp = None
    while grasp is None:
        bench = trial_bench(rng, STABILITY_OBJECTS[name], config)
        grasp = trial_grasp(bench, k % len(LOCATIONS), rng)
    loops = []
    for threshold in thresholds:
        # the same sensor noise at every threshold: the thresholds differ only where they decide
        controller = StabilityController(predict, s.growth, s.cycle_time, threshold, d.pressure_noise,
                                         np.random.default_rng([seed, index, k, 1]))
        rec = run_grasp(bench, grasp, force=s.start_force, object_index=0, record=False, grip_controller=controller)
        log = np.array(controller.log).reshape(-1, 5)
        loops.append({"outcome": rec.outcome, "force": rec.force_limit, "cycles": len(log),
                      "force_limits": log[:, 1].tolist(), "grip_forces": log[:, 2].tolist(),
                      "p_stable": log[:, 3].tolist(), "decision_ms": (log[:, 4] * 1000).tolist()})
    out = {"object": name, "trial": k, "seed": seed,
           "minimal_force": minimal_holding_force(bench, grasp, s.force_tolerance, object_index=0),
           "closed_loop": loops[0], "threshold": thresholds[0]}
    if len(thresholds) > 1:
        out["sweep"] = {str(t): {"outcome": r["outcome"], "force": r["force"]} for t, r in zip(thresholds, loops)}
    if baselines:
        fixed = run_grasp(bench, grasp, force=s.fixed_force, object_index=0, record=False)
        limit = run_grasp(bench, grasp, object_index=0, record=False)
        out["fixed_force"] = {"outcome": fixed.outcome, "force": fixed.force_limit}
        out["force_limit"] = {"outcome": limit.outcome, "force": limit.force_limit}
    return out


def deployed(model, check) -> DeployedModel:
    """The model as the loop runs it: on onnxruntime (``DeployedModel``, checked on ``check``)."""
    if model is None or isinstance(model, DeployedModel):
        return model
    if check is None:
        raise SettingsError("the loop runs the model on onnxruntime, checked against predict_proba on some of its "
                            "training rows: pass check=features, or a DeployedModel")
    return DeployedModel(model, check)


def threshold_sweep(model, settings: ClosedLoopSettings, data_settings: StabilityDatasetSettings,
                    workers: int | None = None, progress: bool = True, check=None) -> tuple[list[dict], list[dict]]:
    """The loop at every candidate threshold on the validation trials (``validation_seed``):
    the trials, and per threshold its ``held_rate`` and median force over the minimal holding force.
    ``model``: a ``DeployedModel``, or a fitted model and ``check`` rows to deploy it with."""
    thresholds = tuple(float(t) for t in settings.thresholds)
    predict = deployed(model, check)
    tasks = [(predict, asdict(settings), asdict(data_settings), name, k, settings.validation_seed, thresholds, False)
             for name in settings.objects for k in range(settings.validation_trials_per_object)]
    trials = list(ordered_map(_trial, tasks, workers, desc="threshold sweep (validation trials)", unit="trial",
                              progress=progress))
    rows = []
    for t in thresholds:
        runs = [tr["sweep"][str(t)] if "sweep" in tr else tr["closed_loop"] for tr in trials]
        rows.append({"threshold": t, "trials": len(runs), **_grip_summary(runs, trials)})
    return trials, rows


def _grip_summary(runs: list[dict], trials: list[dict]) -> dict:
    """``held_rate``, mean final force and median force over the minimal holding force of one
    method's ``runs`` (``{"outcome", "force"}``) on ``trials``."""
    forces = np.array([r["force"] for r in runs])
    minimal = np.array([np.nan if t["minimal_force"] is None else t["minimal_force"] for t in trials])
    ratio = forces / minimal
    return {"held_rate": float(np.mean([held(r["outcome"]) for r in runs])), "mean_force": float(forces.mean()),
            "force_over_minimal": float(np.nanmedian(ratio)) if np.isfinite(ratio).any() else None}


def choose_threshold(sweep: list[dict]) -> float:
    """The threshold that held the most validation trials; among equals, the least force over
    the minimal holding force (then the lowest threshold)."""
    if not sweep:
        raise SettingsError("closed_loop.thresholds: no candidate thresholds to choose from")

    def key(row):
        ratio = row["force_over_minimal"]
        return (-row["held_rate"], np.inf if ratio is None else ratio, row["threshold"])
    return float(min(sweep, key=key)["threshold"])


def sweep_table(sweep: list[dict], chosen: float | None) -> str:
    lines = ["| threshold | validation trials | held (%) | mean force (N) | median force / minimal |",
             "|---|---|---|---|---|"]
    for r in sweep:
        ratio = "–" if r["force_over_minimal"] is None else f"{r['force_over_minimal']:.2f}"
        mark = " (chosen)" if chosen is not None and r["threshold"] == chosen else ""
        lines.append(f"| {r['threshold']:g}{mark} | {r['trials']} | {100 * r['held_rate']:.0f} | "
                     f"{r['mean_force']:.2f} | {ratio} |")
    return "\n".join(lines) + "\n"


METHODS = ("closed_loop", "fixed_force", "force_limit")


def closed_loop_study(model, settings: ClosedLoopSettings = ClosedLoopSettings(),
                      data_settings: StabilityDatasetSettings = StabilityDatasetSettings(),
                      workers: int | None = None, progress: bool = True, check=None) -> list[dict]:
    """Every test trial (``seed``) of every object, with the loop at ``settings.threshold``, the
    two baselines and the grasp's minimal holding force (``model`` as for ``threshold_sweep``)."""
    if settings.threshold is None:
        raise SettingsError("closed_loop.threshold: choose it first (threshold_sweep, choose_threshold)")
    predict = deployed(model, check)
    tasks = [(predict, asdict(settings), asdict(data_settings), name, k, settings.seed, (settings.threshold,), True)
             for name in settings.objects for k in range(settings.trials_per_object)]
    return list(ordered_map(_trial, tasks, workers, desc="closed loop", unit="trial", progress=progress))


def summarise_closed_loop(trials: list[dict]) -> dict:
    """Per object and overall, per method: ``held_rate`` (held without slipping), mean final force, median force over
    the minimal holding force; plus the decision latency of the loop."""
    out = {}
    names = list(dict.fromkeys(t["object"] for t in trials)) + ["all"]
    for name in names:
        ts = [t for t in trials if name in ("all", t["object"])]
        row = {m: _grip_summary([t[m] for t in ts], ts) for m in METHODS}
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
