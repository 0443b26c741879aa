"""The TVGD paper's force-control experiment (its Table 3 and Figure 8) on the bench, end to end
from RGB-D (``python evaluate.py +experiment=force_control ckpt_path=...``).

Per trial, one test-set object lies at a random pose. The bench camera's RGB-D goes to the
``GraspPlanner`` (the trained grasp + force checkpoint), and its top grasp to the robot frame
(``to_robot``). The gripper then grasps the object twice at that place: without force control
(it closes to its force limit) and with the fingertip force regulated to the prediction
(``run_grasp(force_setpoint=...)``, a PI loop on the FSR read-outs). Each grasp is lifted,
shaken and held. The force both pads measure while the object is off the table gives
FQ = F_mean / F_predict per phase, and per object FRR = 1 - FQ_with / FQ_without (from the
objects' mean FQs over the grasps that kept the object). Drops are grasps that did not keep
the object (a trial the planner found no grasp for counts as a drop in both phases). Each trial also searches
the minimal holding force of that grasp, to show how close the prediction was to what was
needed.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..evaluation import force_quality, force_reduce_rate
from ..io.atomic import write_text_atomic
from ..parallel import ordered_map
from ..sim.bench import Bench, BenchConfig, Scene
from ..sim.episodes import WorldGrasp, kept, minimal_holding_force, run_grasp
from ..sim.objects import FORCE_TEST_SET, random_object
from ..sim.render import process_renderer
from ..sim.scenes import place_objects
from .figures import force_figure
from ..errors import SettingsError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ForceExperimentSettings:
    objects: tuple = tuple(FORCE_TEST_SET)
    trials_per_object: int = 10
    grasp_depth: float = 0.015         # m: the grasp point sits this far below the surface, at most half-way down
    opening_beyond_prediction: float = 0.01   # m added to the predicted opening
    force_tolerance: float = 0.05      # of the minimal holding force searched per trial
    precision: str = "32"
    seed: int = 0

    def __post_init__(self):
        unknown = [o for o in self.objects if o not in FORCE_TEST_SET]
        if unknown or not self.objects:
            raise SettingsError(f"objects must be among {list(FORCE_TEST_SET)}, got {list(self.objects)}")
        if self.trials_per_object < 1:
            raise SettingsError(f"trials_per_object must be at least 1, got {self.trials_per_object}")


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


def run_trial(task) -> dict:
    """One object at one random pose: plan, then grasp without and with force control."""
    import torch
    torch.set_num_threads(1)           # one process per core already
    ckpt_path, settings, name, trial = task
    s = ForceExperimentSettings(**settings)
    rng = np.random.default_rng([s.seed, list(FORCE_TEST_SET).index(name), trial])
    material, shape, _ = FORCE_TEST_SET[name]
    bench = Bench(Scene(place_objects(rng, [random_object(rng, material, shape)])), BenchConfig(mesh_sdf=False))
    cam = bench.config.camera
    rgb, depth = process_renderer(cam.image_size).render(bench)
    depth = depth + rng.normal(0, 0.0008, depth.shape).astype(np.float32)
    planner = _planner(ckpt_path, s.precision)
    out = {"object": name, "trial": trial}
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
    f_pred = float(np.clip(f_pred, 0.05, g.max_force))
    without = run_grasp(bench, grasp, object_index=0)                       # closes to its force limit
    with_ = run_grasp(bench, grasp, object_index=0, force_setpoint=f_pred, rng=np.random.default_rng([s.seed, trial]))
    f_min = minimal_holding_force(bench, grasp, s.force_tolerance, object_index=0)
    phases = {}
    for key, rec in (("without", without), ("with", with_)):
        forces = _lifted_forces(rec)
        phases[key] = {"outcome": rec.outcome, "dropped": not kept(rec.outcome),
                       "fq": force_quality(forces, f_pred) if len(forces) else None,
                       "mean_force": float(forces.mean()) if len(forces) else None,
                       "series": {"time": (rec.series["time"] - rec.series["time"][0]).tolist() if rec.series else [],
                                  "force": rec.series["pad_force"].mean(axis=1).tolist() if rec.series else []}}
    return {**out, "planned": True, "predicted_force": f_pred, "minimal_force": f_min,
            "grasp": asdict(grasp), **phases}


def summarise(trials: list[dict]) -> dict:
    """Per object: FQ without / with (means over the trials whose grasp kept the object), FRR from them, drops,
    predicted and minimal holding force; and the mean FRR over the objects."""
    objects = {}
    for name in dict.fromkeys(t["object"] for t in trials):
        ts = [t for t in trials if t["object"] == name]
        planned = [t for t in ts if t["planned"]]
        row = {"property": FORCE_TEST_SET[name][2], "trials": len(ts), "planned": len(planned)}
        for key in ("without", "with"):
            # FQ of the grasps that kept the object (a dropped object leaves the pads at 0 N)
            fqs = [t[key]["fq"] for t in planned if t[key]["fq"] is not None and not t[key]["dropped"]]
            row[f"fq_{key}"] = float(np.mean(fqs)) if fqs else None
            row[f"drops_{key}"] = sum(t[key]["dropped"] for t in planned) + len(ts) - len(planned)
        row["frr"] = force_reduce_rate(row["fq_with"], row["fq_without"]) \
            if row["fq_with"] is not None and row["fq_without"] else None
        predicted = [t["predicted_force"] for t in planned]
        ratios = [t["predicted_force"] / t["minimal_force"] for t in planned if t["minimal_force"]]
        row["predicted_force"] = float(np.mean(predicted)) if predicted else None
        minimal = [t["minimal_force"] for t in planned if t["minimal_force"]]
        row["minimal_force"] = float(np.mean(minimal)) if minimal else None
        row["force_over_minimal"] = float(np.median(ratios)) if ratios else None
        row["within_1_to_2x_minimal"] = float(np.mean([1 <= r <= 2 for r in ratios])) if ratios else None
        objects[name] = row
    frrs = [r["frr"] for r in objects.values() if r["frr"] is not None]
    return {"mean_frr": float(np.mean(frrs)) if frrs else None, "objects": objects}


def _f(v, fmt="{:.3f}") -> str:
    return "–" if v is None else fmt.format(v)


def table(summary: dict) -> str:
    lines = ["| object | property | FQ without | FQ with | FRR | drops without / with | predicted / minimal force (N) |",
             "|---|---|---|---|---|---|---|"]
    for name, r in summary["objects"].items():
        lines.append(f"| {name} | {r['property']} | {_f(r['fq_without'])} | {_f(r['fq_with'])} | {_f(r['frr'])} | "
                     f"{r['drops_without']} / {r['drops_with']} of {r['trials']} | "
                     f"{_f(r['predicted_force'], '{:.2f}')} / {_f(r['minimal_force'], '{:.2f}')} |")
    lines.append(f"| **mean** | | | | **{_f(summary['mean_frr'])}** | | |")
    return "\n".join(lines) + "\n"


def _check_checkpoint(ckpt_path: str) -> None:
    """A readable checkpoint of a network with a force head, or an error naming the file."""
    from ..models.checkpoints import load_checkpoint
    hp = load_checkpoint(ckpt_path)["hyper_parameters"]
    if not (hp.get("net_config") or {}).get("force_channels"):
        raise SettingsError(f"{ckpt_path}: this network has no force head; the experiment needs a grasp + force model")


def run_force_experiment(ckpt_path, out_dir, settings: ForceExperimentSettings = ForceExperimentSettings(),
                         workers: int | None = None, progress: bool = True, figure_object: str | None = None) -> dict:
    ckpt_path = str(ckpt_path)
    _check_checkpoint(ckpt_path)                               # before any simulation
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks = [(ckpt_path, asdict(settings), name, k) for name in settings.objects for k in range(settings.trials_per_object)]
    trials = list(ordered_map(run_trial, tasks, workers, desc="force control", unit="trial", progress=progress))
    summary = summarise(trials)
    text = table(summary)
    write_text_atomic(out_dir / "force_control.md", text)
    write_text_atomic(out_dir / "metrics.json", json.dumps(summary, indent=1))
    write_text_atomic(out_dir / "trials.json", json.dumps(trials))
    shown = figure_object or settings.objects[0]
    force_figure(trials, shown, out_dir / f"force_sequences_{shown}.png")
    return {**summary, "table": text, "output_dir": str(out_dir)}
