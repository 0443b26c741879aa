"""The TVGD paper's force-control experiment (its Table 3 and Figure 8) on the bench, end to end
from RGB-D (``python evaluate.py +experiment=force_control ckpt_path=...``).

Per trial, one new instance of a test object lies at a random pose: its material family is one
the checkpoint was trained on, its size, shape and mass come from the force test's own seed
stream, which no training scene uses. The bench camera's RGB-D goes to the ``GraspPlanner`` (the
trained grasp + force checkpoint), and its top grasp to the robot frame (``to_robot``). The
gripper then grasps the object at that place, from a reset bench each time:

- ``fixed95`` and ``limit``: force-limited closes without control, at the force that holds 95% of
  the checkpoint's training grasps (what a vision-only gripper would use) and at the gripper's
  40 N. Whether ``fixed95`` keeps the object says whether the placement holds;
- ``predicted``: the fingertip force loop (``run_grasp(force_setpoint=...)``, a PI loop on the
  FSR read-outs) to the force read from the image;
- ``median``: the same loop to the training labels' median force, a constant: what a gripper that
  knows the dataset but not the object would use (the control a force read from the image must
  beat);
- ``oracle``: the same loop to the trial's own minimal holding set-point x the labels' safety
  factor, the best any predictor of those labels could do.

One force, one meaning: the minimal holding set-point is searched with the controller the trial
executes (``minimal_holding_force(loop_noise=...)``: the force loop, judged held through the lift
and the shake), as the simulated dataset's labels are, and every force-loop grasp of a trial draws
the same FSR noise (common random numbers), so the policies differ only in the force.

The regulated policies run scaled by each alpha of a grid. The experiment runs twice: a
calibration split (its own force-test seed: the same objects, new poses and instances), which
picks each of ``predicted`` and ``median`` the smallest alpha whose drop rate is at most 5%, then
the test split, reported at those alphas with the whole grid beside as the trade-off. Every grasp
is a row of ``trials.csv`` and every figure is computed from that file (``tvgd.force_control.trials``).
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import SettingsError
from ..io.atomic import write_text_atomic
from ..parallel import ordered_map
from ..sim.depth_noise import DepthNoise
from ..sim.appearance import AppearanceRandomisation, draw_exposure, expose, jitter_camera, random_appearance
from ..sim.bench import Bench, BenchConfig, Scene
from ..sim.episodes import WorldGrasp, minimal_holding_force, run_grasp
from ..sim.grasp_dataset import SimDatasetSettings
from ..sim.families import FORCE_TEST_OBJECTS, SEED_STREAMS, check_record_names, family_object
from ..sim.render import process_renderer
from ..sim.scenes import place_objects
from . import trials as trial_rows
from .figures import force_figure, tradeoff_figure
from .trials import CALIBRATED, TrialRow

log = logging.getLogger(__name__)

ALPHAS = (0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)
MIN_SETPOINT = 0.05                    # N: the force loop's smallest set-point


@dataclass(frozen=True)
class ForceExperimentSettings:
    objects: tuple = tuple(FORCE_TEST_OBJECTS)
    trials_per_object: int = 38        # test trials per object (8 objects: 304, where 5% is 15 drops)
    calibration_trials_per_object: int = 19   # calibration trials per object (8 objects: 152)
    grasp_depth: float = 0.015         # m: the grasp point sits this far below the surface, at most half-way down
    opening_beyond_prediction: float = 0.01   # m added to the predicted opening
    force_tolerance: float = 0.05      # of the minimal holding set-point searched per trial
    novel_materials: bool = False      # test materials the checkpoint never saw (a second table, no targets)
    alphas: tuple = ALPHAS             # the factors the regulated forces are scaled by
    precision: str = "32"
    seed: int = 0                      # the test split's force-test seed
    calibration_seed: int = 1          # the calibration split's: new poses and instances of the same objects

    def __post_init__(self):
        unknown = [o for o in self.objects if o not in FORCE_TEST_OBJECTS]
        if unknown or not self.objects:
            raise SettingsError(f"objects must be among {list(FORCE_TEST_OBJECTS)}, got {list(self.objects)}")
        for name in ("trials_per_object", "calibration_trials_per_object"):
            if getattr(self, name) < 1:
                raise SettingsError(f"{name} must be at least 1, got {getattr(self, name)}")
        if min(self.seed, self.calibration_seed) < 0 or self.seed == self.calibration_seed:
            raise SettingsError(f"seed and calibration_seed must be two different seeds, 0 or more, got {self.seed} "
                                f"and {self.calibration_seed}: the calibration never sees a test trial")
        alphas = list(self.alphas)
        if not alphas or any(not a > 0 for a in alphas) or alphas != sorted(set(alphas)) or 1.0 not in alphas:
            raise SettingsError(f"alphas must be positive and increasing, and include 1, got {alphas}")

    def split_seed(self, split: str) -> int:
        return self.seed if split == "test" else self.calibration_seed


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
    training_seed: int = 0             # the checkpoint's training seed (the trials file's seed column)


_PLANNERS: dict = {}


def _planner(ckpt_path: str, precision: str):
    from ..planning import GraspPlanner
    key = (ckpt_path, precision)
    if key not in _PLANNERS:             # once per process
        _PLANNERS[key] = GraspPlanner.from_checkpoint(ckpt_path, precision=precision, device="cpu")
    return _PLANNERS[key]


def force_test_object(name: str, seed: int, trial: int):
    """Trial ``trial``'s instance of test object ``name`` and the generator of its scene, from the
    force test's seed stream."""
    rng = np.random.default_rng([SEED_STREAMS["force_test"], seed, list(FORCE_TEST_OBJECTS).index(name), trial])
    family, shape, _ = FORCE_TEST_OBJECTS[name]
    return family_object(rng, family, shape), rng


def _measured(rec) -> float | None:
    """The mean force both pads measured while the lifted object hung still; None if never lifted."""
    return float(np.mean(rec.grip_force)) if rec.lifted else None


def run_trial(task) -> dict:
    """One object at one random pose: plan, then grasp with every policy at every alpha it runs.
    Returns the trial's rows (``TrialRow`` fields) and, when asked, the force series of its
    ``fixed95`` grasp and its predicted grasp at ``series_alpha`` (for the force-sequence figure)."""
    import torch
    torch.set_num_threads(1)           # one process per core already
    ckpt_path, settings, facts, split, name, trial, policies, series_alpha = task
    s = ForceExperimentSettings(**settings)
    facts = CheckpointFacts(**{**facts, "depth_noise": DepthNoise(**facts["depth_noise"])})
    split_seed = s.split_seed(split)
    obj, rng = force_test_object(name, split_seed, trial)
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
    family_median = (facts.family_medians or {}).get(FORCE_TEST_OBJECTS[name][0])
    g = bench.config.gripper
    common = dict(seed=facts.training_seed, split=split, object=name, trial=trial, family_median_n=family_median)
    rows, series = [], None

    def row(planned, policy, alpha=1.0, setpoint=None, rec=None, predicted=None, minimal=None):
        rows.append(TrialRow(**common, planned=planned, predicted_n=predicted, minimal_n=minimal, policy=policy,
                             alpha=float(alpha), setpoint_n=setpoint, measured_n=None if rec is None else _measured(rec),
                             outcome=None if rec is None else str(rec.outcome)))

    grasps = planner.plan(rgb, depth)
    if not grasps or grasps[0].force is None:
        row(False, "fixed95", setpoint=facts.fixed95)
        row(False, "limit", setpoint=g.max_force)
        return {"rows": [asdict(r) for r in rows], "series": None}
    x, y, z_surface, phi, w, f_pred = planner.to_robot(grasps[:1], depth, cam.intrinsics, cam.camera_to_world)[0]
    # the simulated dataset's rule, from what the camera sees: grasp_depth below the surface, but
    # not below the object's middle (half the surface's height above the table)
    z = max(min(z_surface - s.grasp_depth, z_surface / 2), g.lowest_grasp_height)
    opening = float(np.clip(w + s.opening_beyond_prediction, 0.01, g.widest_grasp_opening))
    grasp = WorldGrasp(float(x), float(y), float(z), float(phi), opening)
    f_pred = float(np.clip(f_pred, MIN_SETPOINT, g.max_force))
    record = series_alpha is not None
    # the same FSR noise in every force-loop grasp of the trial, the minimal-set-point search's included
    noise = [SEED_STREAMS["force_test"], split_seed, list(FORCE_TEST_OBJECTS).index(name), trial, 1]
    fixed = run_grasp(bench, grasp, object_index=0, force=facts.fixed95, record=record)
    limit = run_grasp(bench, grasp, object_index=0, record=False)
    f_min = minimal_holding_force(bench, grasp, s.force_tolerance, object_index=0, loop_noise=noise) \
        if fixed.kept else None
    trial_facts = dict(predicted=f_pred, minimal=f_min)
    row(True, "fixed95", setpoint=facts.fixed95, rec=fixed, **trial_facts)
    row(True, "limit", setpoint=g.max_force, rec=limit, **trial_facts)
    if f_min is None:                  # placement lost, or no set-point holds: counted by reason, no forces
        return {"rows": [asdict(r) for r in rows], "series": None}
    base = {"predicted": f_pred, "median": facts.median_label, "oracle": f_min * facts.safety_factor}
    for policy in policies:
        for a in s.alphas:
            setpoint = float(np.clip(a * base[policy], MIN_SETPOINT, g.max_force))
            keep = record and policy == "predicted" and a == series_alpha
            rec = run_grasp(bench, grasp, object_index=0, force_setpoint=setpoint, rng=np.random.default_rng(noise),
                            record=keep)
            row(True, policy, a, setpoint, rec, **trial_facts)
            if keep:
                series = {p: {"time": (r.series["time"] - r.series["time"][0]).tolist(),
                              "force": r.series["pad_force"].mean(axis=1).tolist(), "outcome": str(r.outcome)}
                          for p, r in (("fixed95", fixed), ("predicted", rec))}
                series["predicted_n"], series["trial"] = f_pred, trial
    return {"rows": [asdict(r) for r in rows], "series": series}


def checkpoint_facts(ckpt_path: str, settings: ForceExperimentSettings) -> CheckpointFacts:
    """What the experiment needs of the checkpoint, or a one-line error naming the file: a force
    head; training scenes that are not the force test's; the training labels' median force; the
    ``fixed95`` force (the placement is judged at it); for ``novel_materials``, no test object's family among its training families."""
    from ..models.checkpoints import load_checkpoint
    ckpt = load_checkpoint(ckpt_path)
    hp = ckpt["hyper_parameters"]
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
    if fixed95 is None:
        raise SettingsError(f"{ckpt_path}: no fixed95 force on record (a checkpoint trained before it was recorded, "
                            "or without force labels): the placement of every trial is judged at it; retrain")
    if sim and (sim.get("dataset_version") or 0) < 3:
        log.warning("%s was trained on labels searched with force-limited closes (simulated dataset version %s); "
                    "the trials run the force loop, so its labels and the oracle mean different forces: rebuild the "
                    "data and retrain", ckpt_path, sim.get("dataset_version"))
    training_seed = _training_seed(ckpt_path, ckpt)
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
    return CheckpointFacts(training_seed=training_seed, fixed95=fixed95, families=families, appearance=bool(sim and sim.get("appearance_enabled")),
                           depth_noise=noise, median_label=float(labels["median"]),
                           safety_factor=float((sim or {}).get("safety_factor") or SimDatasetSettings.safety_factor),
                           family_medians=labels.get("median_by_family"), learnability_r2=labels.get("learnability_r2"))


def _training_seed(ckpt_path: str, ckpt: dict) -> int:
    """The seed the checkpoint was trained with (its DataModule's, which seeds the split and the
    run), or 0 where it has none on record."""
    seed = (ckpt.get("datamodule_hyper_parameters") or {}).get("seed")
    if seed is None:
        log.warning("%s has no training seed on record: its trials are written as seed 0", ckpt_path)
        return 0
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SettingsError(f"{ckpt_path}: datamodule_hyper_parameters.seed is {seed!r}, expected a whole number, 0 or more")
    return seed


def run_force_experiment(ckpt_path, out_dir, settings: ForceExperimentSettings = ForceExperimentSettings(),
                         workers: int | None = None, progress: bool = True, figure_object: str | None = None) -> dict:
    """Calibrate, then test; write ``trials.csv`` (every grasp), ``force_control.md`` and
    ``metrics.json`` (computed from that file), ``force_tradeoff.png`` and the force sequences of
    ``figure_object``."""
    ckpt_path = str(ckpt_path)
    facts = checkpoint_facts(ckpt_path, settings)              # before any simulation
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    shown = figure_object or settings.objects[0]
    if shown not in settings.objects:
        raise SettingsError(f"figure_object must be one of the test objects {list(settings.objects)}, got {shown!r}")

    def run(split, n, policies, series_alpha=None):
        tasks = [(ckpt_path, asdict(settings), asdict(facts), split, name, k, policies,
                  series_alpha if name == shown else None) for name in settings.objects for k in range(n)]
        return list(ordered_map(run_trial, tasks, workers, desc=f"force control, {split}", unit="trial",
                                progress=progress))
    calibration = run("calibration", settings.calibration_trials_per_object, CALIBRATED)
    cal_rows = [TrialRow(**r) for t in calibration for r in t["rows"]]
    cal_trials = trial_rows.group_trials(cal_rows)
    chosen = {p: trial_rows.calibrate(cal_trials, p, settings.alphas)["alpha"] for p in CALIBRATED}
    test = run("test", settings.trials_per_object, ("predicted", "median", "oracle"), chosen["predicted"])
    csv_path = trial_rows.write_trials_csv(out_dir / "trials.csv",
                                           cal_rows + [TrialRow(**r) for t in test for r in t["rows"]])
    summary, text = trial_rows.report_from_csv(csv_path)      # every figure from the file as written
    facts_on_record = {"fixed95_force_n": facts.fixed95, "median_label_n": facts.median_label,
                       "oracle_safety_factor": facts.safety_factor, "label_learnability_r2": facts.learnability_r2,
                       "novel_materials": settings.novel_materials, "training_seed": facts.training_seed,
                       "alpha_grid": list(settings.alphas),
                       "training_families": list(facts.families) if facts.families is not None else None}
    if settings.novel_materials:
        text = "**Unseen materials (the checkpoint never saw these families; no targets)**\n\n" + text
    write_text_atomic(out_dir / "force_control.md", text)
    write_text_atomic(out_dir / "metrics.json", json.dumps({**trial_rows.metrics(summary), **facts_on_record}, indent=1))
    force_figure([t["series"] for t in test if t["series"]], shown, out_dir / f"force_sequences_{shown}.png")
    tradeoff_figure(summary, out_dir / "force_tradeoff.png")
    return {**summary, **facts_on_record, "table": text, "output_dir": str(out_dir), "trials_csv": str(csv_path)}
