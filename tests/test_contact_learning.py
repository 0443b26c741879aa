"""Contact-rich online learning: features, the learner's memory and decisions, the task on the
bench, the Gymnasium environment and the experiment."""

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from tvgd.contact_learning.experiment import windowed_rate, summarise
from tvgd.contact_learning.features import central_moments, contact_features, raw_moments
from tvgd.contact_learning.learner import InstanceLearner
from tvgd.io import DataFormatError

REPO = Path(__file__).resolve().parents[1]
LIMITS = (0.05, 0.05, 0.0125, np.pi / 2)


def test_raw_moments_match_a_hand_computed_map():
    m = np.zeros((3, 4))
    m[1, 2], m[2, 0] = 2.0, 1.0               # rows are y, columns are x
    # m_pq = sum x^p y^q I(x, y): points (x=2, y=1, I=2) and (x=0, y=2, I=1)
    expected = [3, 2 * 2, 2 * 1 + 1 * 2, 2 * 4, 2 * 2 * 1, 2 * 1 + 1 * 4, 2 * 8, 2 * 4 * 1, 2 * 2 * 1,
                2 * 1 + 1 * 8]
    np.testing.assert_allclose(raw_moments(m), expected)
    # central moments do not move with the map
    shifted = np.zeros((5, 6))
    shifted[2:5, 1:5] = m
    np.testing.assert_allclose(central_moments(shifted), central_moments(m), atol=1e-9)
    f = contact_features([0.03, 0.031], [1.0, 1.1], np.stack([m, m]))
    assert f.shape == (24,) and f[0] == 0.03 and f[3] == 1.1


def test_expected_reward_is_the_mean_of_own_and_children_rewards():
    L = InstanceLearner(2, LIMITS, rng=np.random.default_rng(0))
    root = L.record([0, 0], np.zeros(4), 1.0)          # 0
    L.record([1, 0], np.ones(4) * 0.01, 0.0)           # 1, random
    a = L.record([0, 1], np.zeros(4), 1.0, parent=root)   # 2, child of 0
    L.record([0, 2], np.zeros(4), 0.0, parent=root)        # 3, child of 0
    L.record([0, 3], np.zeros(4), 0.0, parent=a)           # 4, child of 2 (a grandchild of 0: not counted for 0)
    np.testing.assert_allclose(L.expected_rewards(), [(1 + 1 + 0) / 3, 0.0, (1 + 0) / 2, 0.0, 0.0])
    assert L.children(root).tolist() == [2, 3]


def test_a_decision_reuses_the_best_of_the_k_nearest_and_explores_after_a_failure():
    L = InstanceLearner(2, LIMITS, k=2, rng=np.random.default_rng(0))
    good, bad, far = np.array([0.01, 0, 0, 0.3]), np.array([0.02, 0, 0, -0.3]), np.array([0.03, 0, 0, 1.0])
    L.record([0.0, 0.0], bad, 0.0)
    L.record([0.1, 0.0], good, 1.0)
    L.record([5.0, 5.0], far, 1.0)                      # best reward, but not among the 2 nearest
    d = L.decide([0.05, 0.0])
    np.testing.assert_array_equal(d.action, good)
    assert d.parent == 1 and sorted(d.neighbours.tolist()) == [0, 1]
    L.record([0.05, 0.0], d.action, 0.0, d.parent)       # it failed: the next decision is random
    random = L.decide([0.05, 0.0])
    assert random.parent == -1 and np.all(np.abs(random.action) <= LIMITS)
    # standardisation: a feature with a large spread counts no more than one with a small spread
    S = InstanceLearner(2, LIMITS, k=1, rng=np.random.default_rng(0))
    S.record([0.0, 1000.0], good, 1.0)
    S.record([1.0, 0.0], far, 1.0)
    np.testing.assert_array_equal(S.decide([0.0, 0.0]).action, good)   # 1 std away vs ~2 std away


def test_a_restored_memory_makes_the_same_next_decision(tmp_path):
    rng = np.random.default_rng(3)
    L = InstanceLearner(3, LIMITS, rng=np.random.default_rng(7))
    for _ in range(20):
        d = L.decide(rng.normal(size=3))
        L.record(rng.normal(size=3), d.action, float(rng.random() < 0.6), d.parent)
    query = rng.normal(size=3)
    for last in (1.0, 0.0):                              # a kNN reuse, then a random draw
        L.record(rng.normal(size=3), L.random_action(), last)
        path = L.save(tmp_path / "memory.h5", variant="contact")
        restored = InstanceLearner.load(path)
        a, b = L.decide(query), restored.decide(query)
        np.testing.assert_array_equal(a.action, b.action)
        assert a.parent == b.parent
        np.testing.assert_allclose(restored.expected_rewards(), L.expected_rewards())
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    with pytest.raises(DataFormatError, match="not a readable HDF5 file"):
        InstanceLearner.load(tmp_path / "junk.h5")
    for bad in ("no", 2, 0.0):                            # never read through bool()
        with h5py.File(path, "a") as f:
            f.attrs["last_failed"] = bad
        with pytest.raises(DataFormatError, match=rf"attribute 'last_failed' must be a boolean .*got {bad!r}"):
            InstanceLearner.load(path)


def test_windowed_rate_and_the_summary():
    w = windowed_rate([1, 0, 1, 1, 1, 1], window=4)
    np.testing.assert_allclose(w, [1, 0.5, 2 / 3, 0.75, 0.75, 1.0])
    results = [{"method": "contact", "run": r, "lifted": s, "outcomes": ["held"] * 6}
               for r, s in enumerate([[0, 0, 1, 1, 1, 1], [0, 1, 1, 1, 1, 1]])]
    _, metrics = summarise(results, window=2)
    assert metrics["contact"]["final_window_lifted_rate"] == 1.0
    # mean curve with full windows: attempt 2 -> (0 + 0.5) / 2, attempt 3 -> (0.5 + 1) / 2, attempt 4 -> 1.0
    assert metrics["contact"]["first_above_0_8"] == 4


def test_the_task_sees_the_block_and_an_across_grasp_succeeds_where_yaw_0_fails():
    from tvgd.contact_learning.task import ContactTask
    task = ContactTask(rng=np.random.default_rng(0))
    task.place(0.01, -0.02, 0.0)                           # the long axis along the opening axis
    x, y, yaw = task.block_pose()
    centre = task.view()["centre"]
    assert np.hypot(centre[0] - x, centre[1] - y) < 0.004 and abs(centre[2] - 0.04) < 0.004
    touch = task.touch()                                  # the long axis lies along the opening axis
    assert touch.collided and touch.maps.shape == (2, 9, 16)
    assert not task.attempt([0, 0, 0, 0]).lifted
    assert task.attempt([0, 0, 0, np.pi / 2]).lifted


def test_the_environment_passes_the_gymnasium_checker():
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    import tvgd.contact_learning  # noqa: F401
    for observation in ("features", "maps"):
        env = gymnasium.make("tvgd/ContactCorrection-v0", observation=observation)
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        _, reward, terminated, _, step_info = env.step(env.action_space.sample())
        assert terminated and reward in (0.0, 1.0) and isinstance(step_info["lifted"], bool)
        env.close()


def test_the_environment_rewards_the_across_grasp_and_not_the_uncorrected_one():
    import gymnasium
    import tvgd.contact_learning  # noqa: F401
    env = gymnasium.make("tvgd/ContactCorrection-v0").unwrapped
    env.reset(seed=2)
    env.task.place(0.01, -0.02, 0.0)           # the long axis along the opening axis: yaw 0 cannot hold it
    assert env.step(np.zeros(4))[1] == 0.0
    env.reset()                                # not lifted: the same pose again
    assert env.step(np.array([0, 0, 0, 1.0]))[1] == 1.0      # +90 degrees: across the block
    env.close()


@pytest.mark.slow
def test_a_short_experiment_writes_metrics_for_every_method(tmp_path):
    r = subprocess.run([sys.executable, "train.py", "+experiment=contact_learner", "attempts=12", "runs=2",
                        "td3.long_attempts=0", "td3.learning_starts=4", f"hydra.run.dir={tmp_path / 'run'}",
                        "progress=false"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())["methods"]
    assert set(metrics) == {"contact", "vision", "contact_paper", "vision_paper", "random", "uncorrected", "td3"}
    for m in metrics.values():
        assert "final_window_lifted_rate" in m and "first_above_0_8" in m and m["attempts"] == 12
        assert {"stationary_lifted_rate", "stationary_lifted_rate_interval", "early_lifted_rate",
                "early_lifted_rate_interval"} <= set(m)
        assert m["stationary_lifted_rate"] is None          # 12 attempts: no attempt after the first 100
        lo, hi = m["early_lifted_rate_interval"]
        assert lo <= m["early_lifted_rate"] <= hi
    for learner in ("contact", "vision", "contact_paper", "vision_paper"):
        m = metrics[learner]
        assert {"reuse_success_rate", "random_success_rate", "reuse_attempts", "random_attempts"} <= set(m)
        assert m["reuse_attempts"] + m["random_attempts"] == 24
    assert set(metrics["contact"]["minus_random"]["lifted_rate"]) == {"per_run", "mean"}
    assert "stationary lifted rate" in (tmp_path / "run" / "results.md").read_text()
    assert InstanceLearner.load(tmp_path / "run" / "memory_contact_paper_run1.h5").policy == "paper"
    assert InstanceLearner.load(tmp_path / "run" / "memory_contact_run1.h5").policy == "recover"
    # the saved memory holds every attempt, and its rewards are the lifted the metrics count
    memories = [InstanceLearner.load(tmp_path / "run" / f"memory_contact_run{k}.h5") for k in (0, 1)]
    assert [m.n for m in memories] == [12, 12]
    assert np.mean([m.rewards for m in memories]) == pytest.approx(metrics["contact"]["lifted_rate"])
    assert metrics["contact"]["final_window_lifted_rate"] == pytest.approx(np.mean([m.rewards[-10:] for m in memories]))
    for f in ("learning_curves.csv", "learning_curves.png", "block_poses.png", "memory_contact_run0.h5",
              "memory_vision_run0.h5"):
        assert (tmp_path / "run" / f).is_file(), f
    again = subprocess.run([sys.executable, "train.py", "+experiment=contact_learner", "attempts=12", "runs=1",
                            "baselines=[]", "variant=vision", f"resume_from={tmp_path / 'run'}",
                            f"hydra.run.dir={tmp_path / 'run2'}", "progress=false"],
                           cwd=REPO, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert InstanceLearner.load(tmp_path / "run2" / "memory_vision_run0.h5").n == 24   # 12 restored + 12 new
    bad = subprocess.run([sys.executable, "train.py", "+experiment=contact_learner", "variant=touch",
                          f"hydra.run.dir={tmp_path / 'run3'}"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "variant must be contact, vision or both" in bad.stderr + bad.stdout


# ---- the same random world for every method ------------------------------------------------
def test_every_method_sees_the_same_block_poses_in_the_same_run():
    from tvgd.contact_learning.experiment import ExperimentSettings, run_learner, run_random, run_td3
    from tvgd.contact_learning.task import ContactTaskSettings
    ts, s = ContactTaskSettings(), ExperimentSettings(attempts=1, seed=3)
    contact, _ = run_learner("contact", ts, s, run=0)
    vision, _ = run_learner("vision", ts, s, run=0)
    random = run_random(ts, s, run=0)
    td3 = run_td3(ts, s, run=0, attempts=1)
    assert contact["poses"][0] == vision["poses"][0] == random["poses"][0] == td3["poses"][0]
    other, _ = run_learner("contact", ts, s, run=1)        # another run: other poses
    assert other["poses"][0] != contact["poses"][0]


def test_paired_differences_compare_each_run_with_randoms_run_on_the_same_poses():
    from tvgd.contact_learning.experiment import paired_differences
    results = [{"method": "contact", "run": 0, "lifted": [1, 1, 1, 1]},
               {"method": "contact", "run": 1, "lifted": [0, 1, 1, 1]},
               {"method": "random", "run": 0, "lifted": [0, 1, 0, 0]},
               {"method": "random", "run": 1, "lifted": [1, 1, 1, 0]}]
    d = paired_differences(results, window=2)["contact"]
    assert d["lifted_rate"]["per_run"] == [0.75, 0.0] and d["lifted_rate"]["mean"] == 0.375
    # final window of 2: run 0 1.0 - 0.0, run 1 1.0 - 0.5
    assert d["final_window_lifted_rate"]["per_run"] == [1.0, 0.5]


def test_td3_gives_the_same_actions_for_the_same_seed():
    from tvgd.contact_learning.experiment import ExperimentSettings, run_td3
    from tvgd.contact_learning.task import ContactTaskSettings
    s = ExperimentSettings(attempts=6, td3_learning_starts=2, seed=5)
    a, b = (run_td3(ContactTaskSettings(), s, run=0, attempts=6) for _ in range(2))
    assert len(a["actions"]) == 6 and a["actions"] == b["actions"] and a["lifted"] == b["lifted"]
    # the learnt steps (after learning_starts) are not the exploration of the first ones replayed
    c = run_td3(ContactTaskSettings(), ExperimentSettings(attempts=6, td3_learning_starts=2, seed=6), 0, 6)
    assert c["actions"] != a["actions"]


def test_no_public_function_hides_a_fixed_seed():
    from tvgd.contact_learning.task import ContactTask
    from tvgd.errors import SettingsError
    from tvgd.stability.closed_loop import StabilityController
    with pytest.raises(SettingsError, match="rng"):
        InstanceLearner(2, LIMITS)
    with pytest.raises(SettingsError, match="rng"):
        ContactTask()
    with pytest.raises(SettingsError, match="rng"):
        StabilityController(lambda x: 0.5, noise=0.1)


def _toy_run(policy: str, seed: int, attempts: int = 300) -> np.ndarray:
    """A toy task with a known best correction per observation cluster: four clusters of touches,
    each lifted by corrections whose x and y lie within 0.4 of the limits of its own best one. After a lift a new
    cluster is drawn; after a failure the same one is touched again (the block stays)."""
    rng, limits = np.random.default_rng([seed, 1]), np.asarray(LIMITS)
    centres = rng.normal(size=(4, 3)) * 4
    best = rng.uniform(-0.6, 0.6, (4, 4)) * limits
    learner = InstanceLearner(3, LIMITS, rng=np.random.default_rng([seed, 2]), policy=policy)
    lifted, c = [], int(rng.integers(4))
    for _ in range(attempts):
        feature = centres[c] + rng.normal(size=3) * 0.3
        d = learner.decide(feature)
        ok = bool((np.abs(d.action - best[c])[:2] <= 0.4 * limits[:2]).all())     # x, y decide; 16% by chance
        learner.record(feature, d.action, float(ok), d.parent)
        lifted.append(ok)
        if ok:
            c = int(rng.integers(4))
    return np.array(lifted, float)


def test_the_recovery_rule_beats_the_papers_in_the_long_run_on_a_toy_task_and_both_repeat():
    recover = [_toy_run("recover", seed)[100:].mean() for seed in range(3)]
    paper = [_toy_run("paper", seed)[100:].mean() for seed in range(3)]
    assert np.mean(recover) > np.mean(paper) + 0.1, (recover, paper)
    for policy in ("recover", "paper"):
        np.testing.assert_array_equal(_toy_run(policy, 5, 60), _toy_run(policy, 5, 60))


def test_the_paper_rule_is_random_after_a_failure_or_before_two_attempts_else_the_best_of_the_4_nearest():
    for policy in ("paper", "recover"):
        L = InstanceLearner(2, LIMITS, rng=np.random.default_rng(0), policy=policy)
        assert L.decide([0.0, 0.0]).parent == -1                    # nothing stored yet
        works, fails = np.array([0.01, 0, 0, 0.3]), np.array([-0.01, 0, 0, -0.3])
        L.record([0.0, 0.0], works, 1.0)
        assert L.decide([0.0, 0.0]).parent == -1                    # one attempt: still random
        for f in ([0.1, 0.0], [0.2, 0.0], [0.3, 0.0]):
            L.record(f, fails, 0.0 if f != [0.3, 0.0] else 1.0)
        L.record([5.0, 5.0], fails, 0.0)                             # a failure: the next decision
        d = L.decide([0.0, 0.0])
        if policy == "paper":
            assert d.parent == -1 and not np.allclose(d.action, works)      # random, exactly as the paper
        else:
            np.testing.assert_array_equal(d.action, works)          # what worked for this touch, not tried here
            assert d.parent == 0
        L.record([0.0, 0.0], works, 1.0, d.parent if d.parent >= 0 else -1)
        d = L.decide([0.05, 0.0])                                    # after a success: the best of the 4 nearest
        np.testing.assert_array_equal(d.action, works)
        assert d.parent in (0, 5) and len(d.neighbours) == 4


def test_a_restored_memory_of_either_rule_makes_the_same_next_decision(tmp_path):
    for policy in ("paper", "recover"):
        rng = np.random.default_rng(3)
        L = InstanceLearner(3, LIMITS, rng=np.random.default_rng(7), policy=policy)
        for _ in range(30):
            f = rng.normal(size=3)
            d = L.decide(f)
            L.record(f, d.action, float(rng.random() < 0.5), d.parent)
        L.record(rng.normal(size=3), L.random_action(), 0.0)         # a failure: the rule's own branch
        path = L.save(tmp_path / f"{policy}.h5")
        back = InstanceLearner.load(path, 3, LIMITS, 4, policy)
        assert back.policy == policy
        query = rng.normal(size=3)
        a, b = L.decide(query), back.decide(query)
        np.testing.assert_array_equal(a.action, b.action)
        assert a.parent == b.parent
    from tvgd.errors import DataFormatError
    with pytest.raises(DataFormatError, match="made with policy = 'recover', the settings ask for 'paper'"):
        InstanceLearner.load(tmp_path / "recover.h5", policy="paper")
