"""The learning experiment: runs of the instance-based learner (contact or vision features), a
random-correction baseline and a TD3 baseline (stable-baselines3) on the same task, and their
lifted rate (the block still between the fingers after the lift) in a sliding window of attempts.

Every run is one process-level task with its own seeds, so runs go in parallel and the same
seed gives the same curves. Run r of every method draws the block's poses from one stream
(common random numbers: ``pose_seed``), so the methods' curves differ by what they do, not by
the poses they were dealt; ``paired_differences`` compares each learner with the random
baseline run by run.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .features import contact_feature_names
from .learner import POLICIES, InstanceLearner
from .task import ContactTask, ContactTaskSettings
from ..errors import SettingsError

# the learners with the experiment's policy, the same with the paper's rule (``_paper``), and the baselines
METHODS = ("contact", "vision", "contact_paper", "vision_paper", "random", "uncorrected", "td3")
LEARNERS = ("contact", "vision", "contact_paper", "vision_paper")
N_FEATURES = {"contact": len(contact_feature_names()), "vision": 7}
EARLY = 100                            # attempts 1-100 are the start; 101 on, the stationary rate
BOOTSTRAP = 2000


def variant_of(method: str) -> str:
    """The features a learner method uses (``contact_paper`` -> ``contact``)."""
    return method.removesuffix("_paper")


def policy_of(method: str, s: "ExperimentSettings") -> str:
    return "paper" if method.endswith("_paper") else s.policy


@dataclass(frozen=True)
class ExperimentSettings:
    methods: tuple = ("contact", "vision", "random", "td3")
    runs: int = 3
    attempts: int = 300
    policy: str = "recover"            # the learners' rule: recover (tvgd's) or paper (the paper's, exactly)
    window: int = 10
    k: int = 4
    td3_long_attempts: int = 1000      # one more TD3 run with this budget (0: none)
    td3_learning_starts: int = 20
    td3_noise: float = 0.3             # std of TD3's exploration noise, in normalised action units
    seed: int = 0

    def __post_init__(self):
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise SettingsError(f"methods must be among {list(METHODS)}, got {list(self.methods)}")
        if self.runs < 1 or self.attempts < 1 or self.window < 1 or self.k < 1:
            raise SettingsError("runs, attempts, window and k must be at least 1")
        if self.policy not in POLICIES:
            raise SettingsError(f"policy must be one of {list(POLICIES)}, got {self.policy!r}")


def _task_seed(s: ExperimentSettings, method: str, run: int, prior: int = 0) -> list[int]:
    """The seed of a method's own randomness (sensor noise, random actions)."""
    return [s.seed, list(METHODS).index(method), run, prior]


POSE_STREAM = 99          # tells the pose stream's seed apart from every method's own


def pose_seed(s: ExperimentSettings, run: int, prior: int = 0) -> list[int]:
    """The seed of run ``run``'s block poses: the same for every method."""
    return [s.seed, POSE_STREAM, run, prior]


def run_learner(method: str, task_settings: ContactTaskSettings, s: ExperimentSettings, run: int,
                learner: InstanceLearner | None = None, progress=None) -> tuple[dict, InstanceLearner]:
    """``s.attempts`` attempts of the learner (``method``: its features, and ``_paper`` for the
    paper's rule); ``learner`` continues a restored memory."""
    variant = variant_of(method)
    prior = 0 if learner is None else learner.n
    # the task's own noise is the variant's, whatever the rule: both rules touch the same skin
    task = ContactTask(task_settings, np.random.default_rng(_task_seed(s, variant, run, prior)),
                       np.random.default_rng(pose_seed(s, run, prior)))
    if learner is None:
        learner = InstanceLearner(N_FEATURES[variant], task_settings.correction_limits, s.k,
                                  rng=np.random.default_rng(_task_seed(s, variant, run) + [1]),
                                  policy=policy_of(method, s))
    lifted, outcomes, reused = [], [], []
    for t in range(s.attempts):
        if t > 0 and lifted[-1]:
            task.drop()                                   # a new pose after each lift
        feature = task.touch().features() if variant == "contact" else task.vision_features()
        decision = learner.decide(feature)
        result = task.attempt(decision.action)
        learner.record(feature, decision.action, float(result.lifted), decision.parent)
        lifted.append(result.lifted)
        outcomes.append(result.outcome)
        reused.append(decision.parent >= 0)
        if progress is not None:
            progress()
    task.close()
    return {"method": method, "run": run, "lifted": lifted, "outcomes": outcomes, "reused": reused,
            "poses": task.poses}, learner


def run_random(task_settings: ContactTaskSettings, s: ExperimentSettings, run: int) -> dict:
    task = ContactTask(task_settings, np.random.default_rng(_task_seed(s, "random", run)),
                       np.random.default_rng(pose_seed(s, run)))
    lifted, outcomes = [], []
    for t in range(s.attempts):
        if t > 0 and lifted[-1]:
            task.drop()
        result = task.attempt(task.random_correction())
        lifted.append(result.lifted)
        outcomes.append(result.outcome)
    task.close()
    return {"method": "random", "run": run, "lifted": lifted, "outcomes": outcomes, "poses": task.poses}


def run_uncorrected(task_settings: ContactTaskSettings, s: ExperimentSettings, run: int) -> dict:
    """The grasp as planned, without a correction, at each pose of run ``run``'s stream (a new
    pose every attempt): the task's own success rate, the share of poses the plain grasp lifts."""
    task = ContactTask(task_settings, np.random.default_rng(_task_seed(s, "uncorrected", run)),
                       np.random.default_rng(pose_seed(s, run)))
    lifted, outcomes = [], []
    for t in range(s.attempts):
        if t > 0:
            task.drop()
        result = task.attempt(np.zeros(len(task_settings.correction_limits)))
        lifted.append(result.lifted)
        outcomes.append(result.outcome)
    task.close()
    return {"method": "uncorrected", "run": run, "lifted": lifted, "outcomes": outcomes, "poses": task.poses}


def run_td3(task_settings: ContactTaskSettings, s: ExperimentSettings, run: int, attempts: int) -> dict:
    """TD3 on ``tvgd/ContactCorrection-v0`` (feature observations, normalised by a running mean
    and std), one gradient step per attempt, for ``attempts`` attempts.

    The same seed gives the same actions on one machine: one torch thread, deterministic torch
    algorithms, and the exploration noise and the replay buffer's batches drawn from their own
    seeded generators. Across CPU families (AVX2 against AVX-512 kernels) floating-point sums may
    differ in the last bit, and a learner's feedback can grow that into another curve."""
    import gymnasium
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.noise import ActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from .env import ContactCorrectionEnv

    seeds = np.random.SeedSequence(_task_seed(s, "td3", run, attempts)).spawn(3)
    noise_rng, batch_rng = np.random.default_rng(seeds[1]), np.random.default_rng(seeds[2])

    class SeededNoise(ActionNoise):
        def __call__(self) -> np.ndarray:
            return noise_rng.normal(0.0, s.td3_noise, 4)

    class SeededReplayBuffer(ReplayBuffer):
        def sample(self, batch_size, env=None):
            upper = self.buffer_size if self.full else self.pos
            return self._get_samples(batch_rng.integers(0, upper, size=batch_size), env=env)

    log: dict = {"lifted": [], "outcomes": [], "actions": []}

    class Record(gymnasium.Wrapper):
        def step(self, action):
            out = super().step(action)
            log["actions"].append([float(a) for a in np.ravel(action)])
            log["lifted"].append(bool(out[4]["lifted"]))
            log["outcomes"].append(out[4]["outcome"])
            return out

    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    try:
        env = Record(ContactCorrectionEnv("features", task_settings, pose_seed=pose_seed(s, run)))
        venv = VecNormalize(DummyVecEnv([lambda: env]), norm_obs=True, norm_reward=False)
        model = TD3("MlpPolicy", venv, learning_starts=min(s.td3_learning_starts, attempts), train_freq=1,
                    gradient_steps=1, action_noise=SeededNoise(), replay_buffer_class=SeededReplayBuffer,
                    policy_kwargs={"net_arch": [64, 64]}, seed=int(seeds[0].generate_state(1)[0]), device="cpu",
                    verbose=0)
        model.learn(total_timesteps=attempts)
        poses = env.unwrapped.task.poses if env.unwrapped.task is not None else []
        venv.close()
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
    return {"method": "td3" if attempts == s.attempts else "td3_long", "run": run,
            "lifted": log["lifted"][:attempts], "outcomes": log["outcomes"][:attempts], "poses": poses,
            "actions": log["actions"][:attempts]}


def run_task(task) -> dict:
    """One run (a process-level task): ``(method, run, attempts, task settings, experiment
    settings, memory path or None, where to save the memory or None)``."""
    method, run, attempts, task_settings, settings, memory_in, memory_out = task
    ts, s = ContactTaskSettings(**task_settings), ExperimentSettings(**settings)
    if method in LEARNERS:
        learner = InstanceLearner.load(memory_in, N_FEATURES[variant_of(method)], ts.correction_limits, s.k,
                                       policy_of(method, s)) if memory_in else None
        out, learner = run_learner(method, ts, s, run, learner)
        if memory_out:
            learner.save(memory_out, variant=variant_of(method), run=run)
        return out
    if method == "random":
        return run_random(ts, s, run)
    if method == "uncorrected":
        return run_uncorrected(ts, s, run)
    return run_td3(ts, s, run, attempts)


def windowed_rate(lifted, window: int) -> np.ndarray:
    """Success rate over the last ``window`` attempts after each attempt (fewer at the start)."""
    x = np.asarray(lifted, dtype=float)
    c = np.concatenate([[0.0], np.cumsum(x)])
    t = np.arange(1, len(x) + 1)
    start = np.maximum(t - window, 0)
    return (c[t] - c[start]) / (t - start)


def summarise(results: list[dict], window: int) -> tuple[dict, dict]:
    """Per method: the mean windowed curve over its runs, ``final_window_lifted_rate`` (the
    windowed lifted rate after the last attempt, averaged over runs) and ``first_above_0_8`` (the
    first attempt, counted from 1, with a full window at which the mean curve exceeds 0.8, or
    None)."""
    curves, metrics = {}, {}
    for method in dict.fromkeys(r["method"] for r in results):
        runs = [windowed_rate(r["lifted"], window) for r in results if r["method"] == method]
        n = min(len(c) for c in runs)
        mean = np.mean([c[:n] for c in runs], axis=0)
        above = np.flatnonzero(mean[window - 1:] > 0.8)
        curves[method] = {"mean": mean, "runs": [c[:n] for c in runs]}
        all_outcomes = [o for r in results if r["method"] == method for o in r["outcomes"]]
        metrics[method] = {
            "final_window_lifted_rate": float(np.mean([c[-1] for c in runs])),
            "first_above_0_8": int(above[0] + window) if len(above) else None,
            "lifted_rate": float(np.mean([s for r in results if r["method"] == method for s in r["lifted"]])),
            "runs": len(runs), "attempts": n,
            "outcomes": {o: all_outcomes.count(o) for o in sorted(set(all_outcomes))}}
        lifted_runs = [np.asarray(r["lifted"], float) for r in results if r["method"] == method]
        for name, part in (("stationary_lifted_rate", slice(EARLY, None)), ("early_lifted_rate", slice(0, EARLY))):
            point, lo, hi = pooled_rate_interval([x[part] for x in lifted_runs])
            metrics[method][name] = point
            metrics[method][f"{name}_interval"] = None if point is None else [lo, hi]
        mine = [r for r in results if r["method"] == method and "reused" in r]
        if mine:
            # how often a reused correction worked (p_k), and one drawn otherwise (p_r): what bounds the learner
            succ = np.concatenate([r["lifted"] for r in mine]).astype(bool)
            reused = np.concatenate([r["reused"] for r in mine]).astype(bool)
            metrics[method]["reuse_success_rate"] = float(succ[reused].mean()) if reused.any() else None
            metrics[method]["random_success_rate"] = float(succ[~reused].mean()) if (~reused).any() else None
            metrics[method]["reuse_attempts"], metrics[method]["random_attempts"] = int(reused.sum()), int((~reused).sum())
            metrics[method]["reused_fraction"] = float(reused.mean())
    for method, paired in paired_differences(results, window).items():
        metrics[method]["minus_random"] = paired
    return curves, metrics


def pooled_rate_interval(runs: list, n: int = BOOTSTRAP, seed: int = 0) -> tuple:
    """The share of successes pooled over ``runs`` (arrays of 0 / 1 per attempt) and its 95%
    interval from a two-stage bootstrap: the runs drawn with replacement, then the attempts within
    each drawn run. (None, None, None) where no run has an attempt."""
    runs = [np.asarray(x, float) for x in runs if len(x)]
    if not runs:
        return (None, None, None)
    rng = np.random.default_rng(seed)
    point = float(np.concatenate(runs).mean())
    draws = np.empty(n)
    for b in range(n):
        picked = [runs[i] for i in rng.integers(len(runs), size=len(runs))]
        draws[b] = np.concatenate([x[rng.integers(len(x), size=len(x))] for x in picked]).mean()
    lo, hi = np.percentile(draws, [2.5, 97.5])
    return (point, float(lo), float(hi))


def paired_differences(results: list[dict], window: int) -> dict:
    """Per method other than random: run r's lifted rate (over the attempts both ran) and final
    windowed lifted rate minus those of random's run r, which faced the same block poses; per
    run and their mean."""
    random_runs = {r["run"]: r["lifted"] for r in results if r["method"] == "random"}
    out = {}
    for method in dict.fromkeys(r["method"] for r in results):
        mine = [r for r in results if r["method"] == method and r["run"] in random_runs]
        if method == "random" or not mine:
            continue
        rate, final, stationary = [], [], []
        for r in mine:
            n = min(len(r["lifted"]), len(random_runs[r["run"]]))
            a, b = np.asarray(r["lifted"][:n], float), np.asarray(random_runs[r["run"]][:n], float)
            rate.append(float(a.mean() - b.mean()))
            final.append(float(windowed_rate(a, window)[-1] - windowed_rate(b, window)[-1]))
            if n > EARLY:
                stationary.append(float(a[EARLY:].mean() - b[EARLY:].mean()))
        out[method] = {"runs": [r["run"] for r in mine],
                       "lifted_rate": {"per_run": rate, "mean": float(np.mean(rate))},
                       "final_window_lifted_rate": {"per_run": final, "mean": float(np.mean(final))},
                       "stationary_lifted_rate": {"per_run": stationary,
                                                  "mean": float(np.mean(stationary)) if stationary else None}}
    return out


def experiment_tasks(task_settings: ContactTaskSettings, s: ExperimentSettings, out_dir: Path | None = None,
                     resume_from: Path | None = None) -> list[tuple]:
    """One task per run. With ``resume_from``, every learner run continues its memory there; each
    memory is checked against these settings now, before any run starts."""
    tasks, missing = [], []
    for method in s.methods:
        for run in range(s.runs):
            memory_in = memory_out = None
            if method in LEARNERS:
                name = f"memory_{method}_run{run}.h5"
                if resume_from is not None:
                    memory_in = str(Path(resume_from) / name)
                    if Path(memory_in).is_file():
                        InstanceLearner.load(memory_in, N_FEATURES[variant_of(method)], task_settings.correction_limits,
                                             s.k, policy_of(method, s))
                    else:
                        missing.append(name)
                memory_out = None if out_dir is None else str(Path(out_dir) / name)
            tasks.append((method, run, s.attempts, asdict(task_settings), asdict(s), memory_in, memory_out))
    if missing:
        raise FileNotFoundError(f"{resume_from}: resume_from has no learner memory {', '.join(missing)}; it must be "
                                "the run directory of an earlier experiment with the same methods and runs")
    if "td3" in s.methods and s.td3_long_attempts > s.attempts:
        tasks.append(("td3", 0, s.td3_long_attempts, asdict(task_settings), asdict(s), None, None))
    # longest first, so the two cores stay busy to the end
    return sorted(tasks, key=lambda t: -(t[2] * (5 if t[0] == "td3" else 1)))
