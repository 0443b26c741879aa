"""One word, one meaning, across the methods: a grasp's ``Outcome`` is held, slipped, dropped or
collided; "kept" is held or slipped; every rate is named for what it counts."""

import numpy as np
import pytest

from tvgd.sim.episodes import OUTCOMES, Outcome, held, kept

# what each method's summary may call a rate
# (dropped_rate: the force-control trials' share not kept, all of them dropped: a trial whose
# approach collided never enters the comparison, since every policy shares that approach)
RATES = {"held_rate", "kept_rate", "lifted_rate", "found_rate", "dropped_rate"}


def _keys(tree):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield str(k)
            yield from _keys(v)
    elif isinstance(tree, (list, tuple)):
        for v in tree:
            yield from _keys(v)


def _check_words(summary):
    keys = set(_keys(summary))
    assert not {k for k in keys if "success" in k or "stable" in k}, keys
    rates = {k for k in keys if "rate" in k}
    assert all(any(r in k for r in RATES) for k in rates), rates


def test_the_outcomes_and_kept():
    assert OUTCOMES == ("held", "slipped", "dropped", "collided")
    assert [kept(o) for o in OUTCOMES] == [True, True, False, False]
    assert [held(o) for o in OUTCOMES] == [True, False, False, False]
    assert kept(Outcome.SLIPPED) and Outcome.HELD == "held"


def test_the_closed_loop_counts_held_grasps():
    from tvgd.stability.closed_loop import METHODS, summarise_closed_loop
    outcomes = ["held", "slipped", "dropped"]
    trials = [{"object": "box", "minimal_force": 2.0, **{m: {"force": 4.0, "outcome": o} for m in METHODS}}
              for o in outcomes]
    for t in trials:
        t["closed_loop"].update(cycles=3, decision_ms=[0.1])
    summary = summarise_closed_loop(trials)
    _check_words(summary)
    assert summary["all"]["closed_loop"]["held_rate"] == pytest.approx(1 / 3)


def test_the_height_evaluation_counts_kept_and_held_grasps():
    from tvgd.height.evaluation import summarise
    rows = [{"object": "egg", "without": o, "with": "held", "constant": "dropped", "oracle": "slipped",
             "correction": -0.01, "label": -0.005} for o in ("held", "slipped", "dropped", "collided")]
    summary = summarise(rows, difficult=())
    _check_words(summary)
    egg = summary["objects"]["egg"]
    assert egg["kept_rate_without"] == 0.5 and egg["held_rate_without"] == 0.25
    assert egg["kept_rate_with"] == 1.0 and egg["kept_rate_constant"] == 0.0
    assert egg["kept_rate_oracle"] == 1.0 and egg["held_rate_oracle"] == 0.0 and egg["mean_label_m"] == -0.005


def test_the_height_validation_counts_kept_grasps():
    import numpy as np

    from tvgd.height.validation import confusion, per_object
    t = {"object": np.array(["egg"] * 4), "found": np.array([True, True, False, False]),
         "kept": np.array([True, False, True, False]), "held": np.array([True, False, False, False]),
         "epsilon": np.array([10.0, 5.0, 0.0, 0.0]), "collided": 0}
    conf, objects = confusion(t), per_object(t)
    _check_words(conf)
    _check_words(objects)
    assert conf["found_kept"] == conf["none_not_kept"] == 1 and objects["egg"]["kept_rate"] == 0.5


def test_contact_learning_counts_lifted_blocks():
    from tvgd.contact_learning.experiment import summarise
    results = [{"method": "random", "run": 0, "lifted": [True, False, True, True], "outcomes": ["held"] * 4}]
    _, metrics = summarise(results, window=2)
    _check_words(metrics)
    assert metrics["random"]["lifted_rate"] == 0.75 and metrics["random"]["final_window_lifted_rate"] == 1.0


def test_force_control_names_its_rates_for_what_they_count():
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from test_force_control import minimal_forces, synthetic_rows
    from tvgd.force_control.trials import analyse, metrics
    m = minimal_forces(n=5)
    rows = synthetic_rows(m, {k: 1.5 * f for k, f in m.items()}, split="calibration") + \
        synthetic_rows(m, {k: 1.5 * f for k, f in m.items()})
    _check_words(metrics(analyse(rows, 20)))


# ---- one place for each thing -------------------------------------------------------------------
def test_depth_noise_is_drawn_by_the_depth_camera_model_only():
    """Every simulated depth image gets its noise from ``DepthNoise``; nothing adds it by hand."""
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "tvgd"
    by_hand = re.compile(r"depth\s*\+\s*[\w.]*normal\(")
    found = [f"{p.relative_to(root)}:{k + 1}" for p in root.rglob("*.py") if p.name != "depth_noise.py"
             for k, line in enumerate(p.read_text().splitlines()) if by_hand.search(line)]
    # the synthetic test-data generator is not a camera: it makes images with known answers
    assert [f for f in found if not f.startswith("datasets/synthetic.py")] == []


def test_pressure_is_pascal_from_the_bench_to_the_features():
    from tvgd.stability.dataset import StabilityDatasetSettings, taxel_readings
    from tvgd.contact_learning.task import ContactTaskSettings
    maps = np.full((2, 2, 2), 5000.0)                     # Pa, as Bench.pressure_maps gives them
    np.testing.assert_array_equal(taxel_readings(maps, None, 0.0), maps)
    assert StabilityDatasetSettings().pressure_noise == 300.0 and ContactTaskSettings().skin_noise == 300.0
