"""Force-controlled grasping: FQ / FRR, the fingertip force loop, and the experiment end to end."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tvgd.evaluation import force_quality, force_reduce_rate
from tvgd.sim.bench import Bench, BenchConfig, PlacedObject, Scene
from tvgd.sim.episodes import WorldGrasp, run_grasp, settling_time
from tvgd.sim.families import FAMILIES
from tvgd.sim.objects import SimObject
from tvgd.tactile import FSRModel

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("fq_without,fq_with,frr", [(5.048, 1.076, 0.787), (1.288, 0.891, 0.308)])
def test_frr_reproduces_the_papers_rows(fq_without, fq_with, frr):
    # the TVGD paper's Table 3: tennis ball and rubber brain toy
    assert force_reduce_rate(fq_with, fq_without) == pytest.approx(frr, abs=5e-4)


def test_force_quality_is_the_mean_measured_force_over_the_prediction():
    samples = np.array([[4.0, 6.0], [5.0, 5.0]])          # samples x fingers
    assert force_quality(samples, 2.5) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="predicted_force"):
        force_quality(samples, 0.0)
    with pytest.raises(ValueError, match="non-empty"):
        force_quality([], 1.0)


@pytest.mark.parametrize("target", [3.0, 12.0])
def test_the_force_loop_settles_within_ten_percent_on_a_rigid_object(target):
    bench = Bench(Scene((PlacedObject(SimObject("box", (0.02, 0.03, 0.03), 0.1, 0.6), (0.0, 0.0)),)), BenchConfig())
    rec = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.04), force_setpoint=target,
                    rng=np.random.default_rng(0))
    assert rec.outcome == "held"
    assert settling_time(rec, target) < 0.15
    # the pads hold the set-point while the object is lifted, shaken and held
    lifted = rec.series["pad_force"][rec.series["phase"] >= 2]
    assert lifted.mean() == pytest.approx(target, rel=0.05)
    # the motor's limit stayed at the gripper's maximum: the loop, not the limit, set the force
    assert rec.force_limit == bench.config.gripper.max_force


def test_the_force_loop_does_not_crush_a_soft_object():
    fruit = SimObject("sphere", (0.035,), 0.1, 0.8, stiffness=2.5e4)
    bench = Bench(Scene((PlacedObject(fruit, (0.0, 0.0)),)), BenchConfig())
    rec = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.035, 0.0, 0.07), force_setpoint=4.0, rng=np.random.default_rng(0))
    f = rec.series["pad_force"][rec.series["phase"] >= 1].mean(axis=1)
    assert rec.outcome == "held" and f.max() < 1.5 * 4.0
    limited = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.035, 0.0, 0.07))     # no force control: the limit
    assert limited.series["pad_force"][limited.series["phase"] >= 2].mean() > 8 * 4.0


class ObjectTopNet(torch.nn.Module):
    """A stand-in network that sees objects: grasp quality where the depth is above the table,
    a fixed 8 cm opening across the image x axis, and a force target for 5 N."""

    def __init__(self, force_target: float):
        super().__init__()
        self.force_target = force_target

    def forward(self, rgb, depth):
        # normalised depth is centred per image: the table is the most common value
        table = depth.flatten(1).median(dim=1).values[:, None, None, None]
        q = (depth < table - 0.02).float()
        full = torch.ones_like(q)
        return {"q": q, "cos2": full, "sin2": full * 0, "width": full * 0.5, "force": full * self.force_target}


def test_the_experiment_calibrates_then_tests_and_writes_every_grasp(tmp_path, monkeypatch):
    from tvgd.force_control import experiment as force_control
    from tvgd.force_control.trials import read_trials_csv, report_from_csv
    from tvgd.planning import GraspPlanner
    from tvgd.sim.bench import CameraConfig

    fsr = FSRModel()
    target = float(fsr.volts_to_target(fsr.newtons_to_volts(5.0)))
    # width 0.5 x width_scale px is 8 cm at the table
    width_scale = 2 * CameraConfig().metres_to_pixels(0.08, 0.0)
    planner = GraspPlanner(ObjectTopNet(target), output_size=336, width_scale=width_scale, device="cpu",
                           precision="32")
    monkeypatch.setattr(force_control, "_planner", lambda path, precision: planner)
    facts = force_control.CheckpointFacts(fixed95=12.0, families=tuple(sorted(FAMILIES)), median_label=2.0,
                                          training_seed=7)
    monkeypatch.setattr(force_control, "checkpoint_facts", lambda path, settings: facts)
    settings = force_control.ForceExperimentSettings(objects=("tennis_ball", "lego_brick"), trials_per_object=2,
                                                     calibration_trials_per_object=1, alphas=(0.5, 1.0))
    r = force_control.run_force_experiment("stand-in", tmp_path, settings, workers=1, progress=False)
    rows = read_trials_csv(tmp_path / "trials.csv")
    assert {(x.split, x.object, x.trial) for x in rows} == {
        ("calibration", o, 0) for o in ("tennis_ball", "lego_brick")} | {
        ("test", o, k) for o in ("tennis_ball", "lego_brick") for k in (0, 1)}
    assert {x.seed for x in rows} == {7}
    for x in rows:
        if x.policy == "median":
            assert x.setpoint_n == pytest.approx(2.0 * x.alpha)       # the constant, whatever the object
        if x.policy == "predicted":
            assert x.setpoint_n == pytest.approx(5.0 * x.alpha, rel=0.01)
        if x.policy == "oracle":
            assert x.split == "test" and x.setpoint_n == pytest.approx(1.5 * x.minimal_n * x.alpha)
        if x.policy == "fixed95":
            assert x.setpoint_n == 12.0 and x.alpha == 1.0
    in_curves = [x for x in rows if x.policy == "median"]
    # the calibration runs the two calibrated policies only; the test adds the oracle on the whole grid
    assert {x.policy for x in rows if x.split == "calibration"} <= {"fixed95", "limit", "predicted", "median"}
    assert in_curves, "no trial entered the curves: the stand-in planner should hold these objects"
    # every figure comes from the file as written: recomputed, the same tables
    assert report_from_csv(tmp_path / "trials.csv")[1] == (tmp_path / "force_control.md").read_text() == r["table"]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["fixed95_force_n"] == 12.0 and metrics["median_label_n"] == 2.0
    assert set(metrics["calibration"]["7"]) == {"predicted", "median"}
    assert (tmp_path / "force_tradeoff.png").is_file() and (tmp_path / "force_sequences_tennis_ball.png").is_file()


def synthetic_rows(minimal: dict, predicted: dict, median: float = 1.6, alphas=(0.5, 0.7, 1.0, 1.4, 2.0),
                   split="test", seed=0, safety=1.5, placement_lost=(), planned_not=(), family_median=1.6,
                   measured=lambda setpoint: setpoint):
    """Trial rows from a bench where a force-loop grasp drops exactly when its set-point is below the
    trial's minimal holding set-point (and slips within 10% above it); ``minimal[(object, trial)]``
    None: no set-point holds."""
    from tvgd.force_control.trials import TrialRow

    def outcome(f, f_min):
        return "dropped" if f_min is None or f < f_min else "slipped" if f < 1.1 * f_min else "held"
    rows = []
    for (obj, k), f_min in minimal.items():
        common = dict(seed=seed, split=split, object=obj, trial=k, family_median_n=family_median)
        if (obj, k) in planned_not:
            rows += [TrialRow(**common, planned=False, predicted_n=None, minimal_n=None, policy=p, alpha=1.0,
                              setpoint_n=None, measured_n=None, outcome=None) for p in ("fixed95", "limit")]
            continue
        f_min = None if (obj, k) in placement_lost else f_min
        facts = dict(planned=True, predicted_n=predicted[(obj, k)], minimal_n=f_min)
        fixed = "dropped" if (obj, k) in placement_lost else "held"
        rows += [TrialRow(**common, **facts, policy="fixed95", alpha=1.0, setpoint_n=20.0,
                          measured_n=None if fixed == "dropped" else 20.0, outcome=fixed),
                 TrialRow(**common, **facts, policy="limit", alpha=1.0, setpoint_n=40.0,
                          measured_n=None if fixed == "dropped" else 40.0, outcome=fixed)]
        if f_min is None:
            continue
        base = {"predicted": predicted[(obj, k)], "median": median, "oracle": safety * f_min}
        for p in ("predicted", "median") + (("oracle",) if split == "test" else ()):
            for a in alphas:
                f = a * base[p]
                o = outcome(f, f_min)
                rows.append(TrialRow(**common, **facts, policy=p, alpha=a, setpoint_n=f,
                                     measured_n=None if o == "dropped" else measured(f), outcome=o))
    return rows


def minimal_forces(objects=("tennis_ball", "lego_brick", "tetra_pak", "brain_toy"), n=40, seed=0):
    rng = np.random.default_rng(seed)
    return {(o, k): float(np.exp(rng.normal(0.0, 0.8))) for o in objects for k in range(n)}


def test_calibration_picks_the_smallest_alpha_at_5_percent_and_never_reads_the_test_split():
    from tvgd.force_control.trials import analyse, calibrate, group_trials
    cal_min, test_min = minimal_forces(seed=1), minimal_forces(seed=2)
    # a prediction 1.2x the minimal force everywhere: alpha 1 holds every trial, 0.7 drops most
    rows = synthetic_rows(cal_min, {k: 1.2 * f for k, f in cal_min.items()}, split="calibration")
    rows += synthetic_rows(test_min, {k: 1.2 * f for k, f in test_min.items()})
    c = calibrate(group_trials([r for r in rows if r.split == "calibration"]), "predicted", (0.5, 0.7, 1.0, 1.4, 2.0))
    assert c["alpha"] == 1.0 and c["reached"] and c["dropped_rates"][0.7] > 0.05 >= c["dropped_rates"][1.0]
    with pytest.raises(ValueError, match="calibration trials only"):
        calibrate(group_trials(rows), "predicted", (1.0,))
    # changing every test outcome leaves the calibrated alphas as they were
    flipped = [r if r.split == "calibration" else
               type(r)(**{**r.__dict__, "outcome": "dropped", "measured_n": None}) for r in rows]
    assert analyse(rows, 50)["alpha"] == analyse(flipped, 50)["alpha"]
    assert analyse(rows, 50)["alpha"][0]["predicted"] == 1.0
    # the constant needs a larger alpha to hold the heavy objects
    assert analyse(rows, 50)["alpha"][0]["median"] > 1.0


def test_a_constant_against_itself_has_frr_0_and_an_interval_containing_it():
    from tvgd.force_control.trials import analyse
    m = minimal_forces()
    rows = synthetic_rows(m, {k: 1.6 for k in m}, split="calibration") + synthetic_rows(m, {k: 1.6 for k in m})
    s = analyse(rows, 200)["test"]["mean"]
    point, lo, hi = s["frr"]
    assert point == pytest.approx(0.0) and lo <= 0.0 <= hi
    assert s["geometric_mean_force_ratio"][0] == pytest.approx(1.0)
    assert s["dropped_rate_difference"][0] == pytest.approx(0.0)


def test_an_oracle_predictor_beats_the_constant_with_an_interval_and_the_paired_test():
    from tvgd.force_control.trials import analyse, tables
    cal, test = minimal_forces(seed=3), minimal_forces(seed=4)
    rows = (synthetic_rows(cal, {k: 1.5 * f for k, f in cal.items()}, split="calibration") +
            synthetic_rows(test, {k: 1.5 * f for k, f in test.items()}))
    s = analyse(rows, 300)
    t = s["test"]["mean"]
    assert t["frr"][0] > 0.3 and t["geometric_mean_force_ratio"][2] < 1        # less force, and the interval says so
    assert t["log_error_difference"][2] < 0                                      # the image told more than the family
    assert t["dropped_rate_oracle"][0] == 0.0
    # hand-checked FRR of one object: 1 - mean measured with the prediction / with the constant
    a = s["alpha"][0]
    o = "tennis_ball"
    pairs = [(a["predicted"] * 1.5 * f, a["median"] * 1.6) for (obj, k), f in test.items() if obj == o
             and a["predicted"] * 1.5 * f >= f and a["median"] * 1.6 >= f]
    assert s["objects"][o]["frr"] == pytest.approx(1 - np.mean([p for p, _ in pairs]) / np.mean([c for _, c in pairs]))
    text = tables(s)
    assert "| **mean of 1 seed** |" in text and "FRR against the median" in text


def test_a_file_where_no_trial_entered_the_curves_still_reports_its_counts():
    from tvgd.force_control.trials import analyse, tables
    m = minimal_forces(objects=("tennis_ball",), n=3)
    lost = set(m)
    rows = synthetic_rows(m, {k: 1.0 for k in m}, split="calibration", placement_lost=lost) + \
        synthetic_rows(m, {k: 1.0 for k in m}, placement_lost=lost)
    s = analyse(rows, 20)
    assert s["counts"][(0, "test")]["placement"] == 3 and s["calibration"][0]["predicted"]["alpha"] == 1.0
    assert "| test | 0 | 3 |" in tables(s)


def test_a_trial_without_a_minimal_force_or_placement_leaves_every_curve_and_is_counted_by_reason():
    from tvgd.force_control.trials import analyse
    m = minimal_forces(n=10)
    m[("tennis_ball", 0)] = None                          # no set-point holds it
    lost, unplanned = {("tennis_ball", 1)}, {("lego_brick", 2)}
    pred = {k: 1.5 * (f or 1.0) for k, f in m.items()}
    rows = synthetic_rows(m, pred, split="calibration") + synthetic_rows(m, pred, placement_lost=lost,
                                                                        planned_not=unplanned)
    s = analyse(rows, 50)
    c = s["counts"][(0, "test")]
    assert (c["no_minimal"], c["placement"], c["not_planned"], c["curves"]) == (1, 1, 1, len(m) - 3)
    assert c["placement_kept_rate"] == pytest.approx((len(m) - 2) / len(m))
    assert sum(r["trials"] for r in s["objects"].values()) == len(m) - 3
    assert all(r["trials"] == len(m) - 3 for p in s["tradeoff"].values() for r in p.values())


def test_the_trials_csv_round_trips_and_refuses_a_bad_field(tmp_path):
    from tvgd.errors import DataFormatError
    from tvgd.force_control.trials import read_trials_csv, write_trials_csv
    m = minimal_forces(n=3)
    rows = synthetic_rows(m, {k: 1.5 * f for k, f in m.items()}, planned_not={("lego_brick", 1)})
    path = write_trials_csv(tmp_path / "t.csv", rows)
    assert read_trials_csv(path) == rows
    text = path.read_text().splitlines()
    for bad, match in (("1_0", "column setpoint_n"), ("-1", "column setpoint_n"), ("nan", "column setpoint_n")):
        fields = text[1].split(",")
        fields[10] = bad
        (tmp_path / "bad.csv").write_text("\n".join([text[0], ",".join(fields)] + text[2:]) + "\n")
        with pytest.raises(DataFormatError, match=f"bad.csv:2: {match}"):
            read_trials_csv(tmp_path / "bad.csv")
    (tmp_path / "head.csv").write_text("seed,split\n")
    with pytest.raises(DataFormatError, match="the header must be"):
        read_trials_csv(tmp_path / "head.csv")


def test_the_experiment_refuses_a_checkpoint_without_a_median_label_in_one_line(monkeypatch):
    from tvgd.errors import SettingsError
    from tvgd.force_control import experiment as force_control
    from tvgd.models import checkpoints
    hp = {"net_config": {"name": "ggcnn", "force_channels": 1},
          "training_data": {"fixed95_force_n": 19.8, "label_force_n": {"grasps": 0, "median": None}, "simulation": None}}
    monkeypatch.setattr(checkpoints, "load_checkpoint", lambda path: {"hyper_parameters": hp})
    with pytest.raises(SettingsError, match="old.ckpt: no median training label force on record") as e:
        force_control.checkpoint_facts("old.ckpt", force_control.ForceExperimentSettings())
    assert "\n" not in str(e.value)


@pytest.mark.slow
def test_the_cli_runs_a_tiny_checkpoint_and_refuses_one_without_a_force_head(tmp_path):
    sys.path.insert(0, str(REPO / "tests"))
    from test_training import config                      # the training tests' Hydra helper
    from tvgd.datasets import BuildSettings, build_grasp_dataset, write_synthetic_cornell
    from tvgd.pipelines.train import train
    root = write_synthetic_cornell(tmp_path / "cornell", n_images=6, seed=3)
    h5 = build_grasp_dataset(root, tmp_path / "tiny.h5", BuildSettings(output_size=64, crop_size=320), progress=False,
                             workers=1)
    ckpts = {}
    for name in ("ggcnn_force", "ggcnn"):
        cfg = config(tmp_path / name, f"+experiment={name}", f"data.path={h5}", "trainer.max_epochs=1", "test=false")
        ckpts[name] = train(cfg)["last_checkpoint"]

    def run(ckpt, out):
        return subprocess.run([sys.executable, "evaluate.py", "+experiment=force_control", f"ckpt_path={ckpt}",
                               "force_control.objects=[tennis_ball,lego_brick]", "force_control.trials_per_object=1",
                               "force_control.calibration_trials_per_object=1",
                               "force_control.alphas=[0.7,1.0,1.4]", "workers=1",
                               f"hydra.run.dir={out}", "progress=false"], cwd=REPO, capture_output=True, text=True,
                              timeout=300)
    r = run(ckpts["ggcnn_force"], tmp_path / "run")
    assert r.returncode == 0, r.stderr
    run_dir = tmp_path / "run"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    # the fixed95 force and the median constant are the ones the checkpoint computed from its training labels
    from tvgd.models.checkpoints import load_checkpoint
    record = load_checkpoint(ckpts["ggcnn_force"])["hyper_parameters"]["training_data"]
    assert metrics["fixed95_force_n"] == record["fixed95_force_n"] is not None
    assert metrics["median_label_n"] == record["label_force_n"]["median"] is not None
    # the calibration, the test, the trials file and the figure, whatever the tiny model managed to hold
    from tvgd.force_control.trials import read_trials_csv
    rows = read_trials_csv(run_dir / "trials.csv")
    assert {x.split for x in rows} == {"calibration", "test"} and {x.object for x in rows} == {"tennis_ball", "lego_brick"}
    assert {"calibration", "counts", "alphas"} <= set(metrics) and metrics["alpha_grid"] == [0.7, 1.0, 1.4]
    assert set(metrics["alphas"]) <= {0.7, 1.0, 1.4}          # the grid of the trials that entered the curves
    assert "Calibration:" in (run_dir / "force_control.md").read_text()
    assert (run_dir / "force_tradeoff.png").is_file()
    bad = run(ckpts["ggcnn"], tmp_path / "bad")
    assert bad.returncode == 2 and "has no force head" in bad.stderr + bad.stdout


def test_a_force_controlled_grasp_needs_a_seeded_generator():
    from tvgd.errors import SettingsError
    bench = Bench(Scene((PlacedObject(SimObject("box", (0.02, 0.03, 0.03), 0.1, 0.6), (0.0, 0.0)),)), BenchConfig())
    with pytest.raises(SettingsError, match="force_setpoint needs rng"):
        run_grasp(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.04), force_setpoint=3.0)


def test_the_tradeoff_figure_says_so_when_no_trial_is_in_the_curves(tmp_path):
    from tvgd.force_control.figures import tradeoff_figure
    assert tradeoff_figure({"tradeoff": {}, "alpha": {}}, tmp_path / "t.png").stat().st_size > 5_000


def test_settling_time_is_when_the_force_stays_inside_the_band():
    class Rec:
        series = {"fsr_force": np.array([[1.0, 0, 0], [1.1, 4.0, 4.0], [1.2, 5.6, 5.6], [1.3, 5.2, 5.2],
                                         [1.4, 4.9, 5.1], [1.5, 5.0, 5.0]])}
    assert settling_time(Rec, 5.0) == pytest.approx(0.3)        # 5.6 at 0.2 s is the last read outside 10%
    assert settling_time(Rec, 5.0, band=0.15) == pytest.approx(0.2)       # 4.0 at 0.1 s is outside 15%, 5.6 inside
    Rec.series = {"fsr_force": np.array([[0.0, 1.0, 1.0], [0.1, 1.0, 1.0]])}
    assert settling_time(Rec, 5.0) == float("inf")


@pytest.mark.parametrize("noise_seed", [0, 1, 2])
def test_the_minimal_set_point_is_searched_with_the_controller_the_trial_runs(noise_seed):
    """The label search and the trial share the controller: on one bench grasp, the force loop at
    1.5x the minimal set-point found keeps the object, and at 0.8x it does not hold it."""
    from tvgd.sim.episodes import minimal_holding_force
    bench = Bench(Scene((PlacedObject(SimObject("box", (0.02, 0.03, 0.03), 0.2, 0.4), (0.0, 0.0)),)), BenchConfig())
    grasp = WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.04)
    noise = [noise_seed, 5]
    f_min = minimal_holding_force(bench, grasp, 0.05, object_index=0, loop_noise=noise)
    assert f_min is not None and 0.2 * 9.81 / (2 * 0.4) < f_min < 40

    def loop(f):
        return run_grasp(bench, grasp, object_index=0, force_setpoint=f, rng=np.random.default_rng(noise), record=False)
    assert loop(1.5 * f_min).kept and loop(f_min).outcome == "held"
    assert loop(0.8 * f_min).outcome != "held"
