"""The TVGD paper's force-control experiment (its Table 3 and Figure 8) on the bench, end to end
from RGB-D (``python evaluate.py +experiment=force_control ckpt_path=...``).

Per trial, one new instance of a test object lies at a random pose: its material family is one
the checkpoint was trained on, its size, shape and mass come from the force test's own seed
stream, which no training scene uses. The bench camera's RGB-D goes to the ``GraspPlanner`` (the
trained grasp + force checkpoint), and its top grasp to the robot frame (``to_robot``). The
gripper then grasps the object at that place, from a reset bench each time:

- ``fixed95``: closing with one fixed force, the one that holds 95% of the checkpoint's training
  grasps (what a vision-only gripper without a force model would use; the default baseline);
- ``limit``: closing to the gripper's force limit (whether this grasp keeps the object says
  whether the placement holds: the grasp network's own score on the bench);
- ``with``: the fingertip force regulated to the prediction (``run_grasp(force_setpoint=...)``,
  a PI loop on the FSR read-outs);
- ``median``: regulated to the training labels' median force, a constant: what a gripper that
  knows the dataset but not the object would use (the control a force read from the image must
  beat);
- ``oracle``: regulated to the trial's own minimal holding force x the labels' safety factor,
  the best any predictor could do (the gripper's limit where no force up to it holds).

The three regulated forces are also scaled by each alpha of a grid (``alphas``). Over the trials
whose ``limit`` grasp kept the object, each alpha gives a drop rate and a mean force: the
drop-against-force trade-off (``force_tradeoff.png``). Its headline is the mean force at which a
curve reaches at most 5% drops (interpolated in log alpha), and the ratio of the predicted
force's to the median constant's. Every regulated grasp of a trial draws the same FSR noise
(common random numbers), so the phases differ only in the force.

Each grasp is lifted, shaken and held. The force both pads measure while the object is off the
table gives FQ = F_mean / F_predict per phase. Per object, FQ without and with control are means
over the same paired trials (both phases kept the object), and FRR = 1 - FQ_with / FQ_without.
Drops count over every trial (one the planner found no grasp for is a drop in every phase); an
object with no paired trial has no FRR and counts 0 in ``mean_frr`` (no reduction is credited
where a grasp failed). Each trial also searches the minimal holding force of that grasp, to show
how close the prediction was to what was needed: the R^2 and Spearman's rho of log predicted
against log minimal force, beside the same for the median label of the object's family.
"Held" is held without slipping; "kept" is held or slipped.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import SettingsError
from ..evaluation import force_quality, force_reduce_rate
from ..io.atomic import write_text_atomic
from ..parallel import ordered_map
from ..sim.depth_noise import DepthNoise
from ..sim.appearance import AppearanceRandomisation, draw_exposure, expose, jitter_camera, random_appearance
from ..sim.bench import Bench, BenchConfig, Scene
from ..sim.episodes import WorldGrasp, held, kept, minimal_holding_force, run_grasp
from ..sim.grasp_dataset import SimDatasetSettings
from ..sim.families import FAMILIES, FORCE_TEST_OBJECTS, SEED_STREAMS, check_record_names, family_object
from ..sim.render import process_renderer
from ..sim.scenes import place_objects
from .figures import force_figure, tradeoff_figure

log = logging.getLogger(__name__)

BASELINES = ("fixed95", "limit")      # the uncontrolled grasps
FRR_BASELINES = BASELINES + ("median",)
# the regulated phases and the trade-off curve each gives: the prediction, the constant, the oracle
CURVES = {"with": "predicted", "median": "median", "oracle": "oracle"}
ALPHAS = (0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)
DROP_TARGET = 0.05                     # the drop rate the headline force is read at
MIN_SETPOINT = 0.05                    # N: the force loop's smallest set-point


@dataclass(frozen=True)
class ForceExperimentSettings:
    objects: tuple = tuple(FORCE_TEST_OBJECTS)
    trials_per_object: int = 10
    grasp_depth: float = 0.015         # m: the grasp point sits this far below the surface, at most half-way down
    opening_beyond_prediction: float = 0.01   # m added to the predicted opening
    force_tolerance: float = 0.05      # of the minimal holding force searched per trial
    baseline: str = "fixed95"          # the uncontrolled grasp FRR is measured against: fixed95 or limit
    novel_materials: bool = False      # test materials the checkpoint never saw (a second table, no targets)
    alphas: tuple = ALPHAS             # the factors the regulated forces are scaled by for the trade-off
    precision: str = "32"
    seed: int = 0

    def __post_init__(self):
        unknown = [o for o in self.objects if o not in FORCE_TEST_OBJECTS]
        if unknown or not self.objects:
            raise SettingsError(f"objects must be among {list(FORCE_TEST_OBJECTS)}, got {list(self.objects)}")
        if self.trials_per_object < 1:
            raise SettingsError(f"trials_per_object must be at least 1, got {self.trials_per_object}")
        if self.baseline not in BASELINES:
            raise SettingsError(f"baseline must be one of {BASELINES}, got {self.baseline!r}")
        alphas = list(self.alphas)
        if not alphas or any(not a > 0 for a in alphas) or alphas != sorted(set(alphas)):
            raise SettingsError(f"alphas must be positive and increasing, got {alphas}")


@dataclass(frozen=True)
class CheckpointFacts:
    """What the experiment takes from a checkpoint's record of its training data."""

    fixed95: float | None              # N; None where the checkpoint has no force labels on record
    families: tuple | None             # material families of its training scenes; None: real images
    median_label: float = 0.0          # N: the training labels' median (the constant control)
    safety_factor: float = SimDatasetSettings.safety_factor   # labels over the minimal holding force (the oracle's)
    family_medians: dict | None = None     # family -> its training labels' median (N); None: not on record
    learnability_r2: float | None = None   # R^2 of log label on family + log volume, training labels
    appearance: bool = False           # trained on randomised looks: the test scenes get them too
    depth_noise: DepthNoise = DepthNoise()   # the depth camera it was trained with (older records: the ideal one)


_PLANNERS: dict = {}


def _planner(ckpt_path: str, precision: str):
    from ..planning import GraspPlanner
    key = (ckpt_path, precision)
    if key not in _PLANNERS:             # once per process
        _PLANNERS[key] = GraspPlanner.from_checkpoint(ckpt_path, precision=precision, device="cpu")
    return _PLANNERS[key]


def _lifted_forces(rec) -> np.ndarray:
    """Both pads' measured normal force (samples, 2) while the object was off the table."""
    phase = rec.series.get("phase")
    if phase is None or not len(phase):
        return np.zeros((0, 2))
    return rec.series["pad_force"][phase >= 2]


def force_test_object(name: str, seed: int, trial: int):
    """Trial ``trial``'s instance of test object ``name`` and the generator of its scene, from the
    force test's seed stream."""
    rng = np.random.default_rng([SEED_STREAMS["force_test"], seed, list(FORCE_TEST_OBJECTS).index(name), trial])
    family, shape, _ = FORCE_TEST_OBJECTS[name]
    return family_object(rng, family, shape), rng


def run_trial(task) -> dict:
    """One object at one random pose: plan, then grasp with each baseline and with force control."""
    import torch
    torch.set_num_threads(1)           # one process per core already
    ckpt_path, settings, facts, name, trial = task
    s = ForceExperimentSettings(**settings)
    facts = CheckpointFacts(**{**facts, "depth_noise": DepthNoise(**facts["depth_noise"])})
    obj, rng = force_test_object(name, s.seed, trial)
    scene = Scene(place_objects(rng, [obj]))
    cam = BenchConfig().camera
    exposure = None
    if facts.appearance:               # the looks the checkpoint was trained under
        look = AppearanceRandomisation(enabled=True)
        scene = replace(scene, appearance=random_appearance(rng, scene.objects, look))
        cam, exposure = jitter_camera(rng, cam, look), draw_exposure(rng, look)
    bench = Bench(scene, BenchConfig(camera=cam, mesh_sdf=False))
    rgb, depth = process_renderer(cam.image_size).render(bench)
    if exposure is not None:
        rgb = expose(rgb, exposure)
    depth = facts.depth_noise.apply(depth, cam.intrinsics[0, 0], rng, rgb)
    planner = _planner(ckpt_path, s.precision)
    out = {"object": name, "trial": trial, "mass": obj.mass, "friction": obj.friction,
           "family_median_force": (facts.family_medians or {}).get(FORCE_TEST_OBJECTS[name][0])}
    grasps = planner.plan(rgb, depth)
    if not grasps or grasps[0].force is None:
        return {**out, "planned": False}
    x, y, z_surface, phi, w, f_pred = planner.to_robot(grasps[:1], depth, cam.intrinsics, cam.camera_to_world)[0]
    g = bench.config.gripper
    # the simulated dataset's rule, from what the camera sees: grasp_depth below the surface, but
    # not below the object's middle (half the surface's height above the table)
    z = max(min(z_surface - s.grasp_depth, z_surface / 2), g.lowest_grasp_height)
    opening = float(np.clip(w + s.opening_beyond_prediction, 0.01, g.widest_grasp_opening))
    grasp = WorldGrasp(float(x), float(y), float(z), float(phi), opening)
    f_pred = float(np.clip(f_pred, MIN_SETPOINT, g.max_force))
    f_min = minimal_holding_force(bench, grasp, s.force_tolerance, object_index=0)
    regulated = {"with": f_pred, "median": facts.median_label,
                 "oracle": g.max_force if f_min is None else f_min * facts.safety_factor}

    def regulate(force: float):
        # the same FSR noise in every regulated grasp of the trial: the phases differ only in the force
        return run_grasp(bench, grasp, object_index=0, force_setpoint=float(np.clip(force, MIN_SETPOINT, g.max_force)),
                         rng=np.random.default_rng([s.seed, trial]))
    records = {"limit": run_grasp(bench, grasp, object_index=0),               # closes to its force limit
               **{key: regulate(force) for key, force in regulated.items()}}
    if facts.fixed95 is not None:
        records["fixed95"] = run_grasp(bench, grasp, object_index=0, force=facts.fixed95)
    scaled = {curve: {f"{a:g}": {"setpoint": float(np.clip(a * regulated[key], MIN_SETPOINT, g.max_force)),
                                 "outcome": (records[key] if a == 1 else regulate(a * regulated[key])).outcome}
                      for a in s.alphas}
              for key, curve in CURVES.items()}
    phases = {}
    for key, rec in records.items():
        forces = _lifted_forces(rec)
        phases[key] = {"outcome": rec.outcome, "dropped": not kept(rec.outcome),
                       "fq": force_quality(forces, f_pred) if len(forces) else None,
                       "mean_force": float(forces.mean()) if len(forces) else None,
                       "series": {"time": (rec.series["time"] - rec.series["time"][0]).tolist() if rec.series else [],
                                  "force": rec.series["pad_force"].mean(axis=1).tolist() if rec.series else []}}
    return {**out, "planned": True, "predicted_force": f_pred, "minimal_force": f_min,
            "regulated_force": regulated, "grasp": asdict(grasp), **phases, "scaled": scaled}


def _kept(t: dict, phase: str) -> bool:
    return bool(t["planned"]) and not t[phase]["dropped"]


def _held(t: dict, phase: str) -> bool:
    return bool(t["planned"]) and held(t[phase]["outcome"])


def _share(hits: int, n: int) -> float | None:
    return hits / n if n else None


def _baseline_row(ts: list[dict], baseline: str) -> dict:
    """FQ without / with from the same paired trials, FRR, drops, and held (kept) with force
    control given held (kept) at ``baseline``, over the trials ``ts`` of one object (or of all)."""
    paired = [t for t in ts if _kept(t, baseline) and _kept(t, "with")]
    held_without = [t for t in ts if _held(t, baseline)]
    kept_without = [t for t in ts if _kept(t, baseline)]
    fq_without = float(np.mean([t[baseline]["fq"] for t in paired])) if paired else None
    fq_with = float(np.mean([t["with"]["fq"] for t in paired])) if paired else None
    return {"paired_trials": len(paired), "fq_without": fq_without, "fq_with": fq_with,
            "frr": force_reduce_rate(fq_with, fq_without) if paired else None,
            "drops_without": sum(not _kept(t, baseline) for t in ts),
            "held_with_given_held_without": _share(sum(_held(t, "with") for t in held_without), len(held_without)),
            "kept_with_given_kept_without": _share(sum(_kept(t, "with") for t in kept_without), len(kept_without))}


def _force_row(ts: list[dict]) -> dict:
    """Predicted against minimal holding force. ``within_1_to_2x_minimal`` is over every trial:
    one with no grasp planned or no minimal holding force found is a miss."""
    found = [t for t in ts if t["planned"] and t["minimal_force"]]
    ratios = [t["predicted_force"] / t["minimal_force"] for t in found]
    predicted = [t["predicted_force"] for t in ts if t["planned"]]
    below = [t for t, r in zip(found, ratios) if r < 1]
    enough = [t for t, r in zip(found, ratios) if r >= 1]
    return {"predicted_force": float(np.median(predicted)) if predicted else None,
            "minimal_force": float(np.median([t["minimal_force"] for t in found])) if found else None,
            "force_over_minimal": float(np.median(ratios)) if ratios else None,
            "within_1_to_2x_minimal": _share(sum(1 <= r <= 2 for r in ratios), len(ts)),
            "within_1_to_2x_trials": len(ts),
            "trials_with_minimal_force": len(found),
            # what decides a drop with control: a prediction below what that grasp needed, or not
            "predicted_below_minimal": _share(len(below), len(found)),
            "drops_with_when_below_minimal": sum(not _kept(t, "with") for t in below),
            "drops_with_when_at_or_above_minimal": sum(not _kept(t, "with") for t in enough)}


def tradeoff(trials: list[dict], alphas=ALPHAS) -> dict:
    """Per curve (predicted, median, oracle) and alpha, over the trials whose ``limit`` grasp kept
    the object (the placement held, so a drop is the force's): the drop rate, the mean set-point
    (N), and the mean set-point over the trial's minimal holding force (over the trials that have
    one)."""
    placed = [t for t in trials if _kept(t, "limit")]
    curves = {}
    for curve in CURVES.values():
        rows = {}
        for a in alphas:
            grasps = [t["scaled"][curve][f"{a:g}"] for t in placed]
            over = [g["setpoint"] / t["minimal_force"] for g, t in zip(grasps, placed) if t["minimal_force"]]
            rows[f"{a:g}"] = {"alpha": float(a), "trials": len(grasps),
                              "drop_rate": _share(sum(not kept(g["outcome"]) for g in grasps), len(grasps)),
                              "mean_force_n": float(np.mean([g["setpoint"] for g in grasps])) if grasps else None,
                              "mean_force_over_minimal": float(np.mean(over)) if over else None,
                              "trials_with_minimal_force": len(over)}
        curves[curve] = rows
    return curves


def at_drop_rate(rows: list[dict], key: str = "mean_force_n", target: float = DROP_TARGET) -> dict | None:
    """Where a trade-off curve (rows in increasing alpha) reaches at most ``target`` drops and stays
    there: alpha and ``key`` at that point, linear in log alpha (and log ``key``) between the last
    grid point above the target and the next. None when even the largest alpha drops more often;
    ``bound`` is True when the smallest alpha already meets it (the figure is an upper bound)."""
    meets = [r["drop_rate"] is not None and r["drop_rate"] <= target for r in rows]
    if not rows or not meets[-1]:
        return None
    k = len(rows) - 1
    while k > 0 and meets[k - 1]:
        k -= 1
    if k == 0:
        return {"alpha": rows[0]["alpha"], key: rows[0][key], "bound": True}
    lo, hi = rows[k - 1], rows[k]
    w = (lo["drop_rate"] - target) / (lo["drop_rate"] - hi["drop_rate"])
    alpha = float(np.exp(np.log(lo["alpha"]) + w * (np.log(hi["alpha"]) - np.log(lo["alpha"]))))
    value = None if lo[key] is None or hi[key] is None else \
        float(np.exp(np.log(lo[key]) + w * (np.log(hi[key]) - np.log(lo[key]))))
    return {"alpha": alpha, key: value, "bound": False}


def log_force_fit(trials: list[dict], key: str) -> dict:
    """R^2 (the squared correlation: blind to a constant factor such as the labels' 1.5) and
    Spearman's rho of log ``key`` against log minimal holding force, over the trials that have both."""
    from scipy.stats import spearmanr
    found = [t for t in trials if t["planned"] and t["minimal_force"] and t.get(key)]
    x = np.log([t[key] for t in found])
    y = np.log([t["minimal_force"] for t in found])
    if len(found) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:      # a constant explains nothing
        return {"r2": None, "spearman": None, "trials": len(found)}
    return {"r2": float(np.corrcoef(x, y)[0, 1] ** 2), "spearman": float(spearmanr(x, y).statistic),
            "trials": len(found)}


def summarise(trials: list[dict], baseline: str = "fixed95", alphas=ALPHAS) -> dict:
    """Per object and overall, over every trial: drops with and without control, paired FQ and
    FRR against each baseline, held with given held without, predicted against minimal force, and
    the drop-against-force trade-off of the predicted force, the median constant and the oracle.
    The per-object headline (``mean_frr``, ``fq_without``, ``drops_without``, ...) is against
    ``baseline``."""
    names = list(dict.fromkeys(t["object"] for t in trials))
    baselines = [b for b in FRR_BASELINES if any(t["planned"] and b in t for t in trials)] or [baseline]
    if baseline not in baselines:
        baselines.append(baseline)
    objects, against = {}, {b: {} for b in baselines}
    for name in names:
        ts = [t for t in trials if t["object"] == name]
        family = FORCE_TEST_OBJECTS[name][0]
        rows = {b: _baseline_row(ts, b) for b in baselines}
        for b in baselines:
            against[b][name] = rows[b]
        objects[name] = {"property": FORCE_TEST_OBJECTS[name][2], "family": family,
                         "elasticity": FAMILIES[family].elasticity, "trials": len(ts),
                         "planned": sum(bool(t["planned"]) for t in ts),
                         "limit_kept": sum(_kept(t, "limit") for t in ts),
                         "drops_with": sum(not _kept(t, "with") for t in ts),
                         **rows[baseline], **_force_row(ts)}
    summary = {"baseline": baseline, "objects": objects}
    for b in baselines:
        frrs = [r["frr"] for r in against[b].values()]
        overall = _baseline_row(trials, b)
        summary.setdefault("baselines", {})[b] = {
            "mean_frr": float(np.mean([f if f is not None else 0.0 for f in frrs])),
            "mean_frr_defined": float(np.mean([f for f in frrs if f is not None])) if any(f is not None for f in frrs)
            else None,
            "objects_with_frr": sum(f is not None for f in frrs), "drops_without": overall["drops_without"],
            "held_with_given_held_without": overall["held_with_given_held_without"],
            "kept_with_given_kept_without": overall["kept_with_given_kept_without"]}
    head = summary["baselines"][baseline]
    drops_allowed = [r["drops_with"] <= r["trials"] / 10 for r in objects.values()]
    by_class = {}
    for r in objects.values():
        cls = "inelastic" if r["elasticity"] == "inelastic" else "elastic or weak elastic"
        by_class.setdefault(cls, []).append(r["frr"] if r["frr"] is not None else 0.0)
    curves = tradeoff(trials, alphas) if all("scaled" in t for t in trials if t["planned"]) else None
    headline = {c: at_drop_rate(list(rows.values())) for c, rows in (curves or {}).items()}
    over_minimal = {c: at_drop_rate(list(rows.values()), "mean_force_over_minimal")
                    for c, rows in (curves or {}).items()}
    force_at = {c: h["mean_force_n"] if h else None for c, h in headline.items()}
    over_at = {c: h["mean_force_over_minimal"] if h else None for c, h in over_minimal.items()}
    fit, family_fit = log_force_fit(trials, "predicted_force"), log_force_fit(trials, "family_median_force")
    summary.update(
        mean_frr=head["mean_frr"], mean_frr_defined=head["mean_frr_defined"], objects_with_frr=head["objects_with_frr"],
        trials=len(trials), drops_with=sum(not _kept(t, "with") for t in trials),
        drops_without=head["drops_without"], held_with_given_held_without=head["held_with_given_held_without"],
        kept_with_given_kept_without=head["kept_with_given_kept_without"],
        objects_with_at_most_1_drop_in_10=sum(drops_allowed),
        limit_kept_rate=_share(sum(_kept(t, "limit") for t in trials), len(trials)),
        **{k: v for k, v in _force_row(trials).items() if k not in ("predicted_force", "minimal_force")},
        mean_frr_by_elasticity={k: float(np.mean(v)) for k, v in sorted(by_class.items())},
        tradeoff=curves, drop_target=DROP_TARGET,
        force_at_5pct_drops=force_at,
        alpha_at_5pct_drops={c: h["alpha"] if h else None for c, h in headline.items()},
        force_at_5pct_drops_is_bound={c: bool(h and h["bound"]) for c, h in headline.items()},
        force_over_minimal_at_5pct_drops=over_at,
        force_ratio_at_5pct_drops=force_at["predicted"] / force_at["median"]
        if force_at.get("predicted") and force_at.get("median") else None,
        # the same in force over each trial's minimal force: newtons weigh the heavy grasps, this
        # weighs every trial alike (what adapting to the object buys)
        force_over_minimal_ratio_at_5pct_drops=over_at["predicted"] / over_at["median"]
        if over_at.get("predicted") and over_at.get("median") else None,
        log_force_r2=fit["r2"], log_force_spearman=fit["spearman"], log_force_trials=fit["trials"],
        log_force_family_median_r2=family_fit["r2"], log_force_family_median_spearman=family_fit["spearman"])
    return summary


def _f(v, fmt="{:.3f}") -> str:
    return "–" if v is None else fmt.format(v)


def _tradeoff_lines(summary: dict) -> list[str]:
    curves = summary.get("tradeoff")
    if not curves:
        return []
    names = list(curves)
    first = next(iter(curves.values()))
    n = next(iter(first.values()))["trials"]
    lines = ["", f"Drops against force over the {n} trials whose `limit` grasp kept the object (the placement "
             "held): drop rate, mean set-point (N) and mean set-point over the minimal holding force, per alpha.",
             "", "| alpha | " + " | ".join(f"{c}: drops / N / x minimal" for c in names) + " |",
             "|---|" + "---|" * len(names)]
    for key in first:
        cells = [f"{_f(curves[c][key]['drop_rate'], '{:.0%}')} / {_f(curves[c][key]['mean_force_n'], '{:.2f}')} / "
                 f"{_f(curves[c][key]['mean_force_over_minimal'], '{:.2f}')}" for c in names]
        lines.append(f"| {first[key]['alpha']:g} | " + " | ".join(cells) + " |")
    f, a, bound = summary["force_at_5pct_drops"], summary["alpha_at_5pct_drops"], summary["force_at_5pct_drops_is_bound"]
    over = summary["force_over_minimal_at_5pct_drops"]

    def point(c):
        if f.get(c) is None:
            return f"{c}: not reached up to alpha {first[list(first)[-1]]['alpha']:g}"
        return (f"{c}: {'at most ' if bound[c] else ''}{f[c]:.2f} N (alpha {a[c]:.2f}, "
                f"{_f(over.get(c), '{:.2f}')}x the minimal force)")
    ratio = summary["force_ratio_at_5pct_drops"]
    lines += ["", f"Mean force at {summary['drop_target']:.0%} drops: " + "; ".join(point(c) for c in names) +
              f". Predicted / median constant: **{_f(ratio, '{:.2f}')}**."]
    # the same point as a table (what the README quotes), with the ratio in both units: newtons
    # weigh the heavy grasps, the force over each trial's minimal force weighs every trial alike
    over_ratio = summary.get("force_over_minimal_ratio_at_5pct_drops")
    if over_ratio is None and over.get("predicted") and over.get("median"):       # a metrics file from before the key
        over_ratio = over["predicted"] / over["median"]
    target = f"{summary['drop_target']:.0%}"
    lines += ["", f"| at {target} drops | " + " | ".join(names) + " | predicted / median |",
              "|---|" + "---|" * (len(names) + 1),
              # "≤": reached at the grid's first alpha already, so the true point lies at or below it
              f"| mean force (N) | " + " | ".join(("≤ " if bound.get(c) else "") + _f(f.get(c), '{:.2f}') for c in names)
              + f" | {_f(ratio, '{:.2f}')} |",
              f"| mean force over the minimal force | " + " | ".join(_f(over.get(c), '{:.2f}') for c in names) +
              f" | {_f(over_ratio, '{:.2f}')} |",
              f"| alpha | " + " | ".join(_f(a.get(c), '{:.2f}') for c in names) + " | |"]
    return lines


def table(summary: dict, title: str = "") -> str:
    """The per-object table against the headline baseline, one row per baseline, the trade-off
    table and its headline, and how much of the minimal force the prediction explains."""
    b = summary["baseline"]
    lines = ([f"**{title}**", ""] if title else []) + [
        f"| object | property | FQ without ({b}) | FQ with | paired trials | FRR | drops without / with | "
        "held with / held without | predicted / minimal force (N) | within 1-2x minimal |",
        "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in summary["objects"].items():
        frr = _f(r["frr"]) if r["frr"] is not None else "failure (no paired trial)"
        lines.append(f"| {name} | {r['property']} | {_f(r['fq_without'])} | {_f(r['fq_with'])} | {r['paired_trials']} | "
                     f"{frr} | {r['drops_without']} / {r['drops_with']} of {r['trials']} | "
                     f"{_f(r['held_with_given_held_without'], '{:.2f}')} | "
                     f"{_f(r['predicted_force'], '{:.2f}')} / {_f(r['minimal_force'], '{:.2f}')} | "
                     f"{_f(r['within_1_to_2x_minimal'], '{:.0%}')} of {r['within_1_to_2x_trials']} |")
    lines.append(f"| **all {len(summary['objects'])}** | | | | | **{_f(summary['mean_frr'])}** | "
                 f"{summary['drops_without']} / {summary['drops_with']} of {summary['trials']} | "
                 f"{_f(summary['held_with_given_held_without'], '{:.2f}')} | | "
                 f"{_f(summary['within_1_to_2x_minimal'], '{:.0%}')} of {summary['within_1_to_2x_trials']} |")
    lines += ["", "Held is held without slipping; within 1-2x minimal counts a trial with no grasp or no minimal "
              f"holding force as a miss. The `limit` grasp kept the object in {_f(summary['limit_kept_rate'], '{:.0%}')} "
              "of the trials.",
              "", "| placement: the `limit` grasp (40 N) | trials | kept the object |", "|---|---|---|",
              f"| all trials | {summary['trials']} | {_f(summary['limit_kept_rate'], '{:.0%}')} |"]
    if summary.get("trials_with_minimal_force"):
        lines += ["", f"Of the {summary['trials_with_minimal_force']} trials whose grasp has a minimal holding force, "
                  f"{_f(summary['predicted_below_minimal'], '{:.0%}')} were predicted below it: "
                  f"{summary['drops_with_when_below_minimal']} of those dropped with control, and "
                  f"{summary['drops_with_when_at_or_above_minimal']} of the others. Log predicted against log minimal "
                  f"force: R² {_f(summary['log_force_r2'], '{:.2f}')}, Spearman {_f(summary['log_force_spearman'], '{:.2f}')} "
                  f"over {summary['log_force_trials']} trials (the family's median label: R² "
                  f"{_f(summary['log_force_family_median_r2'], '{:.2f}')}, Spearman "
                  f"{_f(summary['log_force_family_median_spearman'], '{:.2f}')}; training labels' learnability R² "
                  f"{_f(summary.get('label_learnability_r2'), '{:.2f}')})."]
        lines += ["", "| log force against log minimal force | R² | Spearman | trials |", "|---|---|---|---|",
                  f"| force read from the image | {_f(summary['log_force_r2'], '{:.2f}')} | "
                  f"{_f(summary['log_force_spearman'], '{:.2f}')} | {summary['log_force_trials']} |",
                  f"| the family's median training label | {_f(summary['log_force_family_median_r2'], '{:.2f}')} | "
                  f"{_f(summary['log_force_family_median_spearman'], '{:.2f}')} | {summary['log_force_trials']} |",
                  f"| training labels' learnability (family + log volume) | "
                  f"{_f(summary.get('label_learnability_r2'), '{:.2f}')} | | |"]
    lines += ["", "| baseline | mean FRR (all objects) | objects with an FRR | mean FRR of those | drops without control | "
              "held with / held without | kept with / kept without |", "|---|---|---|---|---|---|---|"]
    for name, r in summary["baselines"].items():
        force = f" ({summary['fixed95_force_n']:.2f} N)" if name == "fixed95" and summary.get("fixed95_force_n") else \
            f" ({summary['median_label_n']:.2f} N)" if name == "median" and summary.get("median_label_n") else ""
        lines.append(f"| {name}{force} | {_f(r['mean_frr'])} | {r['objects_with_frr']} | {_f(r['mean_frr_defined'])} | "
                     f"{r['drops_without']} | {_f(r['held_with_given_held_without'], '{:.2f}')} | "
                     f"{_f(r['kept_with_given_kept_without'], '{:.2f}')} |")
    return "\n".join(lines + _tradeoff_lines(summary)) + "\n"


def checkpoint_facts(ckpt_path: str, settings: ForceExperimentSettings) -> CheckpointFacts:
    """What the experiment needs of the checkpoint, or a one-line error naming the file: a force
    head; training scenes that are not the force test's; the training labels' median force; for
    the default test, the ``fixed95`` force; for ``novel_materials``, no test object's family among its training families."""
    from ..models.checkpoints import load_checkpoint
    hp = load_checkpoint(ckpt_path)["hyper_parameters"]
    if not (hp.get("net_config") or {}).get("force_channels"):
        raise SettingsError(f"{ckpt_path}: this network has no force head; the experiment needs a grasp + force model")
    record = hp.get("training_data") or {}
    sim = record.get("simulation")
    check_record_names(ckpt_path, record)
    if sim and sim.get("stream") == "force_test":
        raise SettingsError(f"{ckpt_path}: trained on scenes of the force test's seed stream (stream=force_test); "
                            "train on stream=train data")
    fixed95 = record.get("fixed95_force_n")
    labels = record.get("label_force_n") or {}
    if labels.get("median") is None:
        raise SettingsError(f"{ckpt_path}: no median training label force on record (the constant control the "
                            "prediction is compared with); retrain it with force labels and this version")
    if settings.baseline == "fixed95" and fixed95 is None:
        raise SettingsError(f"{ckpt_path}: no fixed95 force on record (a checkpoint trained before it was recorded, "
                            "or without force labels); retrain, or use force_control.baseline=limit")
    families = tuple(sim["families"]) if sim else None
    tested = sorted({FORCE_TEST_OBJECTS[o][0] for o in settings.objects})
    if settings.novel_materials and families is not None and set(tested) & set(families):
        raise SettingsError(f"{ckpt_path}: novel_materials=true needs a checkpoint trained without the test objects' "
                            f"families; it saw {sorted(set(tested) & set(families))} (train with exclude_families=...)")
    if not settings.novel_materials and families is not None and set(tested) - set(families):
        log.warning("%s never saw the families %s: those objects test unseen materials", ckpt_path,
                    sorted(set(tested) - set(families)))
    if families is None:
        log.warning("%s has no record of simulated training scenes (real images?): the test objects cannot be checked "
                    "against its training data", ckpt_path)
    noise = DepthNoise(**sim["depth_noise"]) if sim and sim.get("depth_noise") else DepthNoise()
    return CheckpointFacts(fixed95=fixed95, families=families, appearance=bool(sim and sim.get("appearance_enabled")),
                           depth_noise=noise, median_label=float(labels["median"]),
                           safety_factor=float((sim or {}).get("safety_factor") or SimDatasetSettings.safety_factor),
                           family_medians=labels.get("median_by_family"), learnability_r2=labels.get("learnability_r2"))


def run_force_experiment(ckpt_path, out_dir, settings: ForceExperimentSettings = ForceExperimentSettings(),
                         workers: int | None = None, progress: bool = True, figure_object: str | None = None) -> dict:
    ckpt_path = str(ckpt_path)
    facts = checkpoint_facts(ckpt_path, settings)              # before any simulation
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks = [(ckpt_path, asdict(settings), asdict(facts), name, k)
             for name in settings.objects for k in range(settings.trials_per_object)]
    trials = list(ordered_map(run_trial, tasks, workers, desc="force control", unit="trial", progress=progress))
    summary = {**summarise(trials, settings.baseline, settings.alphas), "fixed95_force_n": facts.fixed95,
               "median_label_n": facts.median_label, "oracle_safety_factor": facts.safety_factor,
               "label_learnability_r2": facts.learnability_r2, "novel_materials": settings.novel_materials,
               "training_families": list(facts.families) if facts.families is not None else None}
    title = "Unseen materials (the checkpoint never saw these families; no targets)" if settings.novel_materials else ""
    text = table(summary, title)
    write_text_atomic(out_dir / "force_control.md", text)
    write_text_atomic(out_dir / "metrics.json", json.dumps(summary, indent=1))
    write_text_atomic(out_dir / "trials.json", json.dumps(trials))
    shown = figure_object or settings.objects[0]
    force_figure(trials, shown, out_dir / f"force_sequences_{shown}.png", settings.baseline)
    if summary["tradeoff"]:
        tradeoff_figure(summary, out_dir / "force_tradeoff.png")
    return {**summary, "table": text, "output_dir": str(out_dir)}
