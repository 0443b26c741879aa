"""Grasp stability from tactile arrays: the table reader, the models, the studies, the simulated
dataset and the closed loop."""

import dataclasses
import json
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tvgd.io import DataFormatError
from tvgd.stability.closed_loop import StabilityController
from tvgd.stability.fast import compile_predictor
from tvgd.stability.models import ENSEMBLES, PAPER_MODELS, load_model, make_model, save_model
from tvgd.stability.studies import StudySettings, object_wise_splits, soft_vote, split_accuracies
from tvgd.stability.table import TactileTable, read_tactile_table, write_tactile_csv

REPO = Path(__file__).resolve().parents[1]


def separable(n=240, features=16, seed=0, groups=4):
    """Two classes whose means differ along every taxel, plus an object id per grasp."""
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, n)
    X = rng.normal(0, 1, (n, features)) + 1.2 * y[:, None]
    return TactileTable(X, y, np.array([f"obj{k % groups}" for k in range(n)]),
                        [f"t{k}" for k in range(features)], "synthetic")


def write_csv(path, rows, header="object,slipped,note,t1,t2,t3"):
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


GOOD_ROWS = ["cup,0,first,1.0,2.0,3.0", "cup,1,,1.5,2.5,3.5", "box,0,x,0.5,0.1,0.2", "box,1,y,7,8,9"]


# ---- reader ---------------------------------------------------------------------------------
def test_reader_takes_numeric_columns_and_maps_the_positive_label(tmp_path):
    t = read_tactile_table(write_csv(tmp_path / "g.csv", GOOD_ROWS), label_column="slipped",
                           group_column="object", positive_label=0)
    assert t.feature_names == ["t1", "t2", "t3"]           # the text column is not a taxel
    np.testing.assert_array_equal(t.stable, [1, 0, 1, 0])  # slipped = 0 means stable
    np.testing.assert_array_equal(t.groups, ["cup", "cup", "box", "box"])
    assert t.features[3].tolist() == [7, 8, 9]
    pattern = read_tactile_table(tmp_path / "g.csv", label_column="slipped", feature_columns="t[12]")
    assert pattern.feature_names == ["t1", "t2"] and pattern.groups is None


@pytest.mark.parametrize("bad,message", [
    ("box,1,y,7,oops,9", "g.csv:5: column 't2': 'oops' is not a number"),
    ("box,1,y,7,nan,9", "g.csv:5: column 't2': 'nan' is not finite"),
    ("box,1,y,7,8", "g.csv:5: 5 cells where the header has 6"),
])
def test_a_bad_row_is_reported_with_its_line(tmp_path, bad, message):
    path = write_csv(tmp_path / "g.csv", GOOD_ROWS[:3] + [bad])
    with pytest.raises(DataFormatError, match=message):
        read_tactile_table(path, label_column="slipped", group_column="object")


def test_missing_columns_single_class_and_unknown_positive_label_are_clear_errors(tmp_path):
    path = write_csv(tmp_path / "g.csv", GOOD_ROWS)
    with pytest.raises(DataFormatError, match="no column 'stable'"):
        read_tactile_table(path)
    with pytest.raises(DataFormatError, match="positive_label 2 .* not in column 'slipped'"):
        read_tactile_table(path, label_column="slipped", positive_label=2)
    one = write_csv(tmp_path / "one.csv", [r.replace(",1,", ",0,") for r in GOOD_ROWS])
    with pytest.raises(DataFormatError, match="single class"):
        read_tactile_table(one, label_column="slipped")
    with pytest.raises(DataFormatError, match="no column matches the feature pattern"):
        read_tactile_table(path, label_column="slipped", feature_columns="biotac_*")


def test_csv_export_reads_back_the_same_table(tmp_path):
    t = separable(n=20)
    back = read_tactile_table(write_tactile_csv(t, tmp_path / "t.csv"), group_column="object")
    np.testing.assert_allclose(back.features, t.features, rtol=1e-5)
    np.testing.assert_array_equal(back.stable, t.stable)
    np.testing.assert_array_equal(back.groups, t.groups)


# ---- models ---------------------------------------------------------------------------------
def test_every_model_beats_chance_clearly_on_a_separable_set():
    t = separable()
    train, test = np.arange(160), np.arange(160, 240)
    acc = split_accuracies(t.features, t.stable, train, test, PAPER_MODELS + ("tuned_lr", "tuned_forest"))
    assert all(a > 0.8 for a in acc.values()), acc


def test_the_ensemble_probability_is_the_mean_of_its_members():
    t = separable()
    X, y = t.features, t.stable
    ensemble = make_model("ensemble").fit(X, y)
    members = [make_model(m).fit(X, y).predict_proba(X[:50])[:, 1] for m in ENSEMBLES["ensemble"]]
    np.testing.assert_allclose(ensemble.predict_proba(X[:50])[:, 1], np.mean(members, axis=0), atol=1e-12)
    np.testing.assert_allclose(soft_vote(members), np.mean(members, axis=0))


@pytest.mark.parametrize("name", PAPER_MODELS)
@pytest.mark.parametrize("scale", [True, False])
def test_the_control_loop_predictor_equals_predict_proba(name, scale):
    t = separable(seed=3)
    model = make_model(name, scale=scale).fit(t.features[:200], t.stable[:200])
    fast = compile_predictor(model)
    expected = model.predict_proba(t.features[200:])[:, 1]
    np.testing.assert_allclose([fast(x) for x in t.features[200:]], expected, atol=1e-9)


def test_saved_models_predict_identically_and_tampered_files_are_refused(tmp_path):
    t = separable()
    model = make_model("ensemble").fit(t.features, t.stable)
    path = save_model(model, tmp_path / "m.skops")
    np.testing.assert_array_equal(load_model(path).predict_proba(t.features), model.predict_proba(t.features))
    # a file that asks for a callable outside the trusted list is refused before anything is built
    with zipfile.ZipFile(path) as z:
        files = {n: z.read(n) for n in z.namelist()}
    schema = json.loads(files["schema.json"])
    schema["content"]["__class__"], schema["content"]["__module__"] = "system", "os"
    files["schema.json"] = json.dumps(schema).encode()
    bad = tmp_path / "bad.skops"
    with zipfile.ZipFile(bad, "w") as z:
        for n, data in files.items():
            z.writestr(n, data)
    with pytest.raises(DataFormatError, match="not trusted.*os.system"):
        load_model(bad)
    (tmp_path / "junk.skops").write_bytes(b"not a zip")
    with pytest.raises(DataFormatError, match="not a readable skops model file"):
        load_model(tmp_path / "junk.skops")


# ---- studies --------------------------------------------------------------------------------
def test_object_wise_splits_never_put_one_object_on_both_sides():
    t = separable(groups=5)
    splits = object_wise_splits(t, StudySettings(object_folds=10))
    assert len(splits) == 5                         # fewer objects than folds: one fold per object
    for train, test in splits:
        assert not set(t.groups[train]) & set(t.groups[test])
    assert sorted(np.concatenate([te for _, te in splits]).tolist()) == list(range(len(t)))


def test_study_settings_are_checked():
    with pytest.raises(ValueError, match="table ratios"):
        StudySettings(ratios=(0.2, 0.4), table1_ratio=0.6)
    with pytest.raises(ValueError, match="training ratios"):
        StudySettings(ratios=(0.5, 1.0))


# ---- closed loop ----------------------------------------------------------------------------
class Constant:
    def __init__(self, p):
        self.p = p

    def __call__(self, x):
        return self.p


@pytest.mark.parametrize("p,stops_at_first", [(1.0, True), (0.0, False)])
def test_the_closed_loop_stops_when_stable_and_otherwise_closes_to_the_force_limit(p, stops_at_first):
    from tvgd.sim.bench import Bench, BenchConfig, PlacedObject, Scene
    from tvgd.sim.episodes import WorldGrasp, run_grasp
    from tvgd.sim.objects import SimObject
    bench = Bench(Scene((PlacedObject(SimObject("box", (0.02, 0.03, 0.03), 0.1, 0.6), (0.0, 0.0)),)), BenchConfig())
    controller = StabilityController(Constant(p), growth=1.5)
    rec = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.04), force=0.2, record=False,
                    grip_controller=controller)
    g = bench.config.gripper
    if stops_at_first:
        assert len(controller.log) == 1 and rec.force_limit == 0.2
    else:
        assert rec.force_limit == g.max_force
        forces = [f for _, f, _, _, _ in controller.log]
        np.testing.assert_allclose(forces[1:], np.minimum(np.array(forces[:-1]) * 1.5, g.max_force))
        # the pads feel the final limit
        np.testing.assert_allclose(rec.grip_force, g.max_force, rtol=0.05)
    assert rec.grip_pressure.shape == (2, *g.pad_grid)


# ---- the simulated dataset and the whole experiment -------------------------------------------
@pytest.mark.slow
def test_simulated_dataset_is_deterministic_resumes_and_joins_shards(tmp_path):
    from tvgd.stability.dataset import StabilityDatasetSettings, build_stability_dataset
    s = StabilityDatasetSettings(objects=("egg", "pop_top_can"), grasps_per_object=30)
    whole = build_stability_dataset(tmp_path / "a.h5", s, workers=2, progress=False)
    assert build_stability_dataset(tmp_path / "b.h5", s, workers=1, shard="0/2", progress=False) is None
    joined = build_stability_dataset(tmp_path / "b.h5", s, workers=1, shard="1/2", progress=False)
    a = read_tactile_table(whole, "stable", "object")
    b = read_tactile_table(joined, "stable", "object")
    np.testing.assert_array_equal(a.features, b.features)
    np.testing.assert_array_equal(a.stable, b.stable)
    assert a.map_shape == (2, 8, 8) and a.group_names == ["egg", "pop_top_can"]
    assert not (tmp_path / "b.h5.parts").exists()
    # forces spread around each grasp's minimal holding force: both labels occur for each object
    for g in a.group_names:
        assert 0.2 < a.stable[a.groups == g].mean() < 0.85
    with pytest.raises(DataFormatError, match="other settings"):
        build_stability_dataset(whole, StabilityDatasetSettings(objects=("egg",), grasps_per_object=30))


def run(*args):
    return subprocess.run([sys.executable, *map(str, args)], cwd=REPO, capture_output=True, text=True, timeout=300)


QUICK = ["study.folds=3", "study.object_folds=3", "study.repeats=2", "study.ratios=[0.5,0.6]", "progress=false"]


@pytest.mark.slow
def test_stability_experiment_on_a_real_style_table(tmp_path):
    t = separable(n=120, groups=4)
    csv = write_tactile_csv(t, tmp_path / "grasps.csv", label_column="slipped")
    r = run("train.py", "+experiment=stability_ensemble", "data=tactile_table", f"data.path={csv}",
            "data.label_column=slipped", "data.group_column=object", "data.positive_label=1", "study.tuned=false",
            f"hydra.run.dir={tmp_path / 'run'}", *QUICK)
    assert r.returncode == 0, r.stderr
    run_dir = tmp_path / "run"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    for m in PAPER_MODELS:
        for kind in ("image_wise_accuracy", "object_wise_accuracy"):
            assert set(metrics[m][kind]) >= {"mean", "std"} and metrics[m][kind]["mean"] > 0.8
    for f in ("ratio_study.csv", "ratio_study.png", "table1.md", "table1.json", "table2.md", "table2.json",
              "cross_validation.md", "model.skops"):
        assert (run_dir / f).is_file(), f
    table1 = json.loads((run_dir / "table1.json").read_text())
    assert set(table1) == {"all", "obj0", "obj1", "obj2", "obj3"}
    assert "closed_loop" not in metrics               # a real table's taxels are not the bench's pads
    model = load_model(run_dir / "model.skops")
    assert model.predict(t.features[:5]).shape == (5,)


@pytest.mark.slow
def test_stability_experiment_on_the_bench_runs_the_closed_loop(tmp_path):
    # a model fitted on 60 grasps is rarely 90% sure: the loop stops at p > 0.5 here
    r = run("train.py", "+experiment=stability_ensemble", "data.objects=[egg,pop_top_can]",
            "data.grasps_per_object=30", f"paths.cache_dir={tmp_path / 'cache'}", "study.tuned=false",
            "closed_loop.trials_per_object=2", "closed_loop.threshold=0.5", "closed_loop.thresholds=[0.5,0.6]",
            "closed_loop.validation_trials_per_object=1", f"hydra.run.dir={tmp_path / 'run'}", *QUICK)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    loop = metrics["closed_loop"]
    assert set(loop) == {"egg", "pop_top_can", "all"}
    # the baselines grip with their fixed forces; the loop stops below the limit it starts far under
    assert loop["all"]["fixed_force"]["mean_force"] == 20.0 and loop["all"]["force_limit"]["mean_force"] == 40.0
    assert loop["all"]["closed_loop"]["mean_force"] < 40.0
    trials = json.loads((tmp_path / "run" / "closed_loop.json").read_text())["trials"]
    assert len(trials) == 4 and all(t["closed_loop"]["force"] == t["closed_loop"]["force_limits"][-1] or
                                    t["closed_loop"]["force"] == 40.0 for t in trials)
    held = np.mean([t["closed_loop"]["outcome"] == "held" for t in trials])
    assert loop["all"]["closed_loop"]["held_rate"] == pytest.approx(held)
    # known answer: the limit starts at 0.1 N and grows by 15% a cycle, and the loop lifts at the
    # first cycle whose p(stable) exceeds the threshold (or at the gripper's maximum)
    for t in trials:
        c = t["closed_loop"]
        np.testing.assert_allclose(c["force_limits"], np.minimum(0.1 * 1.15 ** np.arange(c["cycles"]), 40.0))
        above = [p > 0.5 for p in c["p_stable"]]
        assert not any(above[:-1]) and (above[-1] or c["force"] == 40.0)
    assert loop["all"]["decision_ms"]["p99"] > 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["closed_loop_runtime"]["onnxruntime_parts"] == metrics["closed_loop_runtime"]["parts"] >= 1
    for f in ("closed_loop.md", "closed_loop.png", "dataset_preview.png", "closed_loop_thresholds.png"):
        assert (tmp_path / "run" / f).is_file()
    # a fixed threshold: the sweep is shown (on the validation trials), nothing is chosen
    sweep = json.loads((tmp_path / "run" / "closed_loop_thresholds.json").read_text())
    assert sweep["chosen"] is None and [r["threshold"] for r in sweep["sweep"]] == [0.5, 0.6]
    assert all(r["trials"] == 2 for r in sweep["sweep"]) and all(t["threshold"] == 0.5 for t in trials)


def _fake_trial(best_on):
    """Trials whose outcome depends only on the threshold and on which trials they are: seeds
    ``best_on`` maps to the threshold that holds every grasp."""
    def trial(task):
        _, settings, _, name, k, seed, thresholds, baselines = task
        def loop(t):
            ok = t >= best_on[seed]
            return {"outcome": "held" if ok else "dropped", "force": 10 * t, "cycles": 1, "force_limits": [10 * t],
                    "grip_forces": [10 * t], "p_stable": [t], "decision_ms": [0.1]}
        out = {"object": name, "trial": k, "seed": seed, "minimal_force": 1.0, "closed_loop": loop(thresholds[0]),
               "threshold": thresholds[0], "sweep": {str(t): loop(t) for t in thresholds}}
        if baselines:
            out["fixed_force"] = out["force_limit"] = {"outcome": "held", "force": 20.0}
        return out
    return trial


@pytest.mark.parametrize("test_best", [0.5, 0.95])
def test_the_threshold_is_chosen_on_the_validation_trials_whatever_the_test_trials_say(monkeypatch, test_best):
    from tvgd.stability import closed_loop as cl
    s = cl.ClosedLoopSettings(objects=("egg", "pear"), trials_per_object=3, validation_trials_per_object=2,
                              thresholds=(0.5, 0.7, 0.8, 0.9, 0.95), seed=1000, validation_seed=2000)
    # validation trials all held from 0.8 on; the test trials would favour another threshold
    monkeypatch.setattr(cl, "_trial", _fake_trial({2000: 0.8, 1000: test_best}))
    trials, sweep = cl.threshold_sweep(None, s, cl.StabilityDatasetSettings(), workers=1, progress=False)
    assert {t["seed"] for t in trials} == {2000} and len(trials) == 4
    assert [r["held_rate"] for r in sweep] == [0, 0, 1, 1, 1]
    chosen = cl.choose_threshold(sweep)
    assert chosen == 0.8                       # held all, with the least force among those that did
    test = cl.closed_loop_study(None, dataclasses.replace(s, threshold=chosen), cl.StabilityDatasetSettings(),
                                workers=1, progress=False)
    assert {t["seed"] for t in test} == {1000} and all(t["threshold"] == 0.8 for t in test)


def test_choose_threshold_prefers_held_then_less_force():
    from tvgd.stability.closed_loop import choose_threshold
    rows = [{"threshold": 0.5, "held_rate": 0.5, "force_over_minimal": 0.9},
            {"threshold": 0.8, "held_rate": 0.9, "force_over_minimal": 2.0},
            {"threshold": 0.9, "held_rate": 0.9, "force_over_minimal": 1.8},
            {"threshold": 0.95, "held_rate": 0.85, "force_over_minimal": 3.0}]
    assert choose_threshold(rows) == 0.9


def test_a_bad_table_ends_the_experiment_with_one_line(tmp_path):
    csv = write_csv(tmp_path / "g.csv", GOOD_ROWS[:3] + ["box,1,y,7,oops,9"])
    r = run("train.py", "+experiment=stability_ensemble", "data=tactile_table", f"data.path={csv}",
            "data.label_column=slipped", f"hydra.run.dir={tmp_path / 'run'}", "progress=false")
    assert r.returncode == 2
    assert "g.csv:5: column 't2': 'oops' is not a number" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr


def test_the_real_biotac_table_reads_as_published(shared_data):
    path = shared_data / "tactile" / "bts3_palmside" / "biotac-palmside-grasps.csv"
    if not path.is_file():
        pytest.skip("the BioTac table is not present")
    t = read_tactile_table(path, label_column="slipped", group_column="object", positive_label=0)
    assert t.features.shape == (1273, 72) and len(t.group_names) == 41
    assert t.feature_names[0] == "ff_biotac_1" and t.feature_names[-1] == "th_biotac_24"


# ---- small tables: the SVC's Platt scaling ----------------------------------------------------
def separable_table(n=40, n_features=128, seed=0):
    """Two classes apart in every feature: any sound classifier separates them."""
    rng = np.random.default_rng(seed)
    y = np.repeat([0, 1], n // 2)
    return rng.normal(0, 1, (n, n_features)) + 0.8 * y[:, None], y


def test_a_separable_40_row_table_scores_90_percent_with_every_member():
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    X, y = separable_table()
    for name in PAPER_MODELS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            score = cross_val_score(make_model(name), X, y, cv=StratifiedKFold(10, shuffle=True, random_state=0))
        assert score.mean() >= 0.9, (name, score.mean())


def test_an_inverted_or_impossible_platt_fit_warns_and_keeps_the_svcs_sign(tmp_path):
    from tvgd.stability.models import CalibrationWarning
    X, y = separable_table(36)
    with pytest.warns(CalibrationWarning, match="inverted"):
        model = make_model("svc").fit(X, y)
    calibrated = model.named_steps["model"].calibrated_classifiers_[0]
    assert calibrated.calibrators[0].a_ < 0            # p(stable) grows with the SVC's decision
    assert (model.predict(X) == y).all()
    with pytest.warns(CalibrationWarning, match="fewer than the 5 calibration folds"):
        tiny = make_model("svc").fit(X[[0, 1, 2, 20, 21, 22]], y[[0, 1, 2, 20, 21, 22]])
    assert (tiny.predict(X) == y).mean() > 0.9
    # the fallback model compiles for the loop and loads back
    p = np.array([tiny.predict_proba(x[None])[0, 1] for x in X[:5]])
    np.testing.assert_allclose([compile_predictor(tiny)(x) for x in X[:5]], p, atol=1e-9)
    np.testing.assert_allclose(load_model(save_model(tiny, tmp_path / "m.skops")).predict_proba(X)[:, 1],
                               tiny.predict_proba(X)[:, 1])


def test_dead_taxels_and_repeated_grasps_are_reported_not_refused(tmp_path, caplog):
    import logging
    rows = ["cup,0,a,1.0,0,3.0", "cup,1,b,1.5,0,3.5", "box,0,c,1.0,0,3.0", "box,1,d,7,0,9"]
    with caplog.at_level(logging.WARNING, logger="tvgd.stability.table"):
        t = read_tactile_table(write_csv(tmp_path / "g.csv", rows), label_column="slipped", group_column="object")
    assert len(t) == 4
    said = caplog.text
    assert "g.csv: 1 taxel column(s) are zero in every grasp (t2)" in said
    assert "g.csv: 1 grasp(s) repeat another grasp's readings exactly" in said
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="tvgd.stability.table"):
        read_tactile_table(write_csv(tmp_path / "ok.csv", GOOD_ROWS), label_column="slipped", group_column="object")
    assert "taxel column" not in caplog.text and "repeat" not in caplog.text
