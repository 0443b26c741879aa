"""The instance-based learner of "A Simple Learning Algorithm for Contact-Rich Robotic Grasping".

A memory of (feature, action, reward, parent). The expected reward of a stored action is the
mean of its own reward and its children's (the attempts that reused it). A decision:

- if the previous attempt failed, or fewer than two attempts were made: a random correction;
- else: the k = 4 stored observations nearest to the new one, with every feature component
  divided by its standard deviation over all stored features and the new one (recomputed at each
  decision); the correction of the neighbour with the highest expected reward is reused (ties:
  the nearer), and the new attempt becomes its child. When every neighbour's expected reward is
  0 (none of their corrections ever worked), a random correction is sampled instead: the paper's
  rule is silent there, and reusing a known failure only repeats it.

That is ``policy="paper"``. Its long-run success rate is set by how it recovers from a failure:
with p_k the share of reused corrections that work and p_r the share of random ones, a run
settles at about p_r / (1 - p_k + p_r) (0.79 at the measured p_k = 0.91, p_r = 0.3), however good
its memory. ``policy="recover"`` (the experiment's default) keeps the paper's rule after a
success and changes only what follows a failure, where the block is left in place and touched
again: it looks at the ``recovery_neighbours`` nearest stored observations and reuses the
correction with the highest expected reward among those that worked before and are not within
``retry_distance`` (a share of each correction limit) of a correction that already failed on this
pose (the attempts since the last success); only when none is left does it draw a random one.
Where a neighbour's correction worked but every such one was tried, it tries near the best of
them (Gaussian, ``local_spread`` of the limits) for the first ``local_tries`` failures.

Learning is online: there is no training phase. The memory is saved to HDF5 and restored with
its random state and its policy, so a restored learner makes the same next decision (the
failures since the last success, which the recovery avoids, are the memory's own last entries).

The nearest neighbours are found by a brute-force scan with scipy's standardised Euclidean
distance: the scaling changes at every decision, so a tree would have to be rebuilt each time
(``benchmarks/contact_learning.py`` compares it with scikit-learn's ``NearestNeighbors``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.distance import cdist

from ..io.atomic import atomic_path
from ..io.errors import DataFormatError, SettingsError


@dataclass
class Decision:
    action: np.ndarray
    parent: int                        # index of the reused memory entry, -1 for a random action
    neighbours: np.ndarray             # indices of the k nearest entries (empty for a random action)


POLICIES = ("paper", "recover")


@dataclass(frozen=True)
class RecoverySettings:
    """How ``policy="recover"`` decides after a failure (chosen on validation seeds, see
    benchmarks/README.md)."""

    recovery_neighbours: int = 16      # stored observations looked at after a failure
    retry_distance: float = 0.15       # of each correction limit: closer than this to a failed correction is that correction
    local_tries: int = 2               # failures on one pose up to which it tries near what worked
    local_spread: float = 0.15         # std of a try near a working correction, of each limit

    def __post_init__(self):
        if self.recovery_neighbours < 1 or not 0 <= self.retry_distance <= 1 or self.local_tries < 0 \
                or not 0 < self.local_spread <= 1:
            raise SettingsError(f"recovery settings out of range: {self}")


class InstanceLearner:
    def __init__(self, n_features: int, limits, k: int = 4, rng: np.random.Generator | None = None,
                 capacity: int = 256, policy: str = "paper", recovery: RecoverySettings = RecoverySettings()):
        self.limits = np.asarray(limits, dtype=float)
        self.k = int(k)
        if policy not in POLICIES:
            raise SettingsError(f"policy must be one of {list(POLICIES)}, got {policy!r}")
        self.policy, self.recovery = policy, recovery
        if rng is None:     # the random actions' generator: required, so no run hides a fixed seed
            raise SettingsError("InstanceLearner needs rng, a seeded numpy Generator")
        self.rng = rng
        self.n = 0
        self._features = np.empty((capacity, n_features))
        self._actions = np.empty((capacity, len(self.limits)))
        self._rewards = np.empty(capacity)
        self._parents = np.empty(capacity, dtype=np.int64)
        # running sums of each entry's reward and its children's, for expected rewards in O(1)
        self._reward_sum = np.empty(capacity)
        self._reward_count = np.empty(capacity)
        self._sum = np.zeros(n_features)          # of the stored features, for the running std
        self._sum_sq = np.zeros(n_features)
        self.last_failed = False

    # ---- memory ------------------------------------------------------------------------
    @property
    def features(self) -> np.ndarray:
        return self._features[:self.n]

    @property
    def actions(self) -> np.ndarray:
        return self._actions[:self.n]

    @property
    def rewards(self) -> np.ndarray:
        return self._rewards[:self.n]

    @property
    def parents(self) -> np.ndarray:
        return self._parents[:self.n]

    def expected_rewards(self) -> np.ndarray:
        """Mean of each entry's own reward and its children's."""
        return self._reward_sum[:self.n] / self._reward_count[:self.n]

    def children(self, i: int) -> np.ndarray:
        return np.flatnonzero(self.parents == i)

    def _grow(self) -> None:
        for name in ("_features", "_actions", "_rewards", "_parents", "_reward_sum", "_reward_count"):
            old = getattr(self, name)
            new = np.empty((2 * len(old),) + old.shape[1:], dtype=old.dtype)
            new[:self.n] = old[:self.n]
            setattr(self, name, new)

    def record(self, feature, action, reward: float, parent: int = -1) -> int:
        """Store an attempt; its reward also counts towards its parent's expected reward."""
        if self.n == len(self._features):
            self._grow()
        i = self.n
        f = np.asarray(feature, dtype=float)
        self._features[i], self._actions[i], self._rewards[i], self._parents[i] = f, action, reward, parent
        self._reward_sum[i], self._reward_count[i] = reward, 1.0
        if parent >= 0:
            self._reward_sum[parent] += reward
            self._reward_count[parent] += 1.0
        self._sum += f
        self._sum_sq += f * f
        self.n += 1
        self.last_failed = reward <= 0
        return i

    # ---- deciding ----------------------------------------------------------------------
    def random_action(self) -> np.ndarray:
        return self.rng.uniform(-self.limits, self.limits)

    def _variance(self, feature: np.ndarray) -> np.ndarray:
        """Per-component variance of the stored features and the new one (1 where it is 0)."""
        n = self.n + 1
        mean = (self._sum + feature) / n
        var = np.maximum((self._sum_sq + feature * feature) / n - mean * mean, 0.0)
        return np.where(var > 1e-24, var, 1.0)

    def nearest(self, feature, k: int | None = None) -> np.ndarray:
        """Indices of the k stored entries nearest to ``feature`` (each component over its std), nearest first."""
        f = np.asarray(feature, dtype=float)
        d = cdist(f[None], self.features, "seuclidean", V=self._variance(f))[0]
        k = min(self.k if k is None else k, self.n)
        idx = np.argpartition(d, k - 1)[:k] if k < self.n else np.arange(self.n)
        return idx[np.argsort(d[idx], kind="stable")]

    def failed_here(self) -> np.ndarray:
        """The corrections tried since the last success (after a failure the block stays where it
        was, so these all failed on the pose now touched)."""
        ok = np.flatnonzero(self.rewards > 0)
        return self.actions[(ok[-1] + 1 if len(ok) else 0):]

    def _recover(self, feature) -> Decision:
        r = self.recovery
        near = self.nearest(feature, r.recovery_neighbours)
        expected = self.expected_rewards()[near]
        failed = self.failed_here()
        apart = np.array([np.abs((failed - self.actions[i]) / self.limits).max(axis=1).min() > r.retry_distance
                          for i in near]) if len(failed) else np.ones(len(near), bool)
        fresh = np.flatnonzero((expected > 0) & apart)
        if len(fresh):
            best = int(near[fresh[int(np.argmax(expected[fresh]))]])     # the nearest of ties
            return Decision(self.actions[best].copy(), best, near)
        if expected.max() > 0 and len(failed) <= r.local_tries:
            # every working correction nearby was tried here: try near the best of them
            centre = self.actions[int(near[int(np.argmax(expected))])]
            step = self.rng.normal(0.0, r.local_spread, len(self.limits)) * self.limits
            return Decision(np.clip(centre + step, -self.limits, self.limits), -1, near)
        return Decision(self.random_action(), -1, near)

    def decide(self, feature) -> Decision:
        if self.n < 2:
            return Decision(self.random_action(), -1, np.zeros(0, dtype=int))
        if self.last_failed:
            if self.policy == "recover":
                return self._recover(feature)
            return Decision(self.random_action(), -1, np.zeros(0, dtype=int))
        near = self.nearest(feature)
        expected = self.expected_rewards()[near]
        if expected.max() <= 0:
            # no neighbour's correction ever worked: reusing one would repeat a known failure
            return Decision(self.random_action(), -1, near)
        best = int(near[int(np.argmax(expected))])        # argmax takes the first, i.e. the nearest, of ties
        return Decision(self.actions[best].copy(), best, near)

    # ---- saving ------------------------------------------------------------------------
    def save(self, path, **attrs) -> Path:
        import h5py
        path = Path(path)
        with atomic_path(path, suffix=".h5") as tmp, h5py.File(tmp, "w") as f:
            for name in ("features", "actions", "rewards", "parents"):
                f.create_dataset(name, data=getattr(self, name))
            f.attrs["limits"] = self.limits
            f.attrs["k"] = self.k
            f.attrs["policy"] = self.policy
            f.attrs["recovery"] = json.dumps(asdict(self.recovery))
            f.attrs["last_failed"] = self.last_failed
            f.attrs["rng_state"] = json.dumps(self.rng.bit_generator.state)
            for key, value in attrs.items():
                f.attrs[key] = value
        return path

    @classmethod
    def load(cls, path, n_features: int | None = None, limits=None, k: int | None = None,
             policy: str | None = None) -> "InstanceLearner":
        """Restore a memory saved by ``save``. Every array is checked before it is used (finite
        features of one width, actions within the file's correction limits, rewards 0 or 1,
        parents pointing to earlier entries). ``n_features``, ``limits``, ``k`` and ``policy``,
        when given, are what the caller's settings expect: a file that disagrees is refused,
        naming both values, instead of overriding the settings. A memory saved before policies
        existed is the paper's."""
        import h5py

        from ..io.limits import check_hdf5_declared
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such learner memory")
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            raise DataFormatError(path, f"not a readable HDF5 file ({e})") from None
        with f:
            missing = [k for k in ("features", "actions", "rewards", "parents") if k not in f] + \
                      [a for a in ("limits", "k", "last_failed", "rng_state") if a not in f.attrs]
            if missing:
                raise DataFormatError(path, f"not a learner memory: missing {missing}")
            for name in ("features", "actions", "rewards", "parents"):
                check_hdf5_declared(path, name, f[name])
            raw_limits = np.asarray(f.attrs["limits"])
            # not numbers: refused by the layout check below, naming the attribute
            file_limits = raw_limits.astype(float) if raw_limits.dtype.kind in "fiu" else np.array([np.nan])
            file_k, last_failed, state_text = f.attrs["k"], f.attrs["last_failed"], f.attrs["rng_state"]
            file_policy = f.attrs.get("policy", "paper")
            recovery_text = f.attrs.get("recovery", json.dumps(asdict(RecoverySettings())))
            shapes = {name: f[name].shape for name in ("features", "actions", "rewards", "parents")}
            _check_memory_layout(path, shapes, file_limits, file_k)
            features, actions = f["features"][()], f["actions"][()]
            rewards, parents = f["rewards"][()], f["parents"][()]
        _check_memory_values(path, features, actions, rewards, parents, file_limits)
        if not isinstance(last_failed, (bool, np.bool_)):      # "no" or 2 would read as True
            shown = last_failed.tolist() if isinstance(last_failed, np.generic) else last_failed
            raise DataFormatError(path, f"attribute 'last_failed' must be a boolean (true or false), got {shown!r}")
        file_k = int(file_k)
        if isinstance(file_policy, bytes):
            file_policy = file_policy.decode(errors="replace")
        if file_policy not in POLICIES:
            raise DataFormatError(path, f"attribute 'policy' must be one of {list(POLICIES)}, got {file_policy!r}")
        if policy is not None and policy != file_policy:
            raise DataFormatError(path, f"the memory was made with policy = {file_policy!r}, the settings ask for "
                                        f"{policy!r}: resume with the settings of the run that wrote it, or start a "
                                        "new memory")
        try:
            recovery = RecoverySettings(**json.loads(recovery_text))
        except (TypeError, ValueError) as e:
            raise DataFormatError(path, f"attribute 'recovery' is not the recovery settings ({e})") from None
        expected = {"n_features": (n_features, features.shape[1]), "k": (k, file_k),
                    "limits": (None if limits is None else np.asarray(limits, float), file_limits)}
        for name, (want, have) in expected.items():
            same = want is None or (np.shape(want) == np.shape(have) and np.allclose(want, have, rtol=1e-9, atol=0))
            if not same:
                raise DataFormatError(path, f"the memory was made with {name} = {np.asarray(have).tolist()}, the "
                                            f"settings ask for {np.asarray(want).tolist()}: resume with the "
                                            "settings of the run that wrote it, or start a new memory")
        try:
            state = json.loads(state_text)
            rng = np.random.default_rng()
            rng.bit_generator.state = state
        except (TypeError, ValueError, KeyError) as e:
            raise DataFormatError(path, f"attribute 'rng_state' is not a saved PCG64 random state ({e})") from None
        n = len(features)
        learner = cls(features.shape[1], file_limits, file_k, rng=rng, capacity=max(256, n), policy=file_policy,
                      recovery=recovery)
        for feat, act, rew, par in zip(features, actions, rewards, parents):
            learner.record(feat, act, float(rew), int(par))
        learner.last_failed = bool(last_failed)
        return learner


def _check_memory_layout(path, shapes: dict, limits: np.ndarray, k) -> None:
    """Shapes and attributes, before any array is read."""
    if limits.ndim != 1 or len(limits) == 0 or not np.isfinite(limits).all() or (limits <= 0).any():
        raise DataFormatError(path, f"attribute 'limits' must be positive finite bounds, got {limits.tolist()}")
    if np.asarray(k).ndim or np.asarray(k).dtype.kind not in "iu" or int(k) < 1:
        raise DataFormatError(path, f"attribute 'k' must be a positive integer, got {k!r}")
    if len(shapes["features"]) != 2 or shapes["features"][1] < 1:
        raise DataFormatError(path, f"dataset 'features' has shape {shapes['features']}; expected (entries, features)")
    n = shapes["features"][0]
    want = {"actions": (n, len(limits)), "rewards": (n,), "parents": (n,)}
    for name, shape in want.items():
        if shapes[name] != shape:
            raise DataFormatError(path, f"dataset {name!r} has shape {shapes[name]}; expected {shape} "
                                        f"({n} entries, {len(limits)} action components)")


def _check_memory_values(path, features, actions, rewards, parents, limits) -> None:
    for name, values in (("features", features), ("actions", actions), ("rewards", rewards)):
        if values.dtype.kind not in "fiu":
            raise DataFormatError(path, f"dataset {name!r} holds {values.dtype}, not numbers")
        bad = np.flatnonzero(~np.isfinite(values.reshape(len(values), -1)).all(axis=1))
        if len(bad):
            raise DataFormatError(path, f"dataset {name!r}: entry {int(bad[0])} is not finite")
    outside = np.flatnonzero((np.abs(actions) > limits * (1 + 1e-9)).any(axis=1))
    if len(outside):
        raise DataFormatError(path, f"dataset 'actions': entry {int(outside[0])} ({actions[outside[0]].tolist()}) "
                                    f"is outside the correction limits {limits.tolist()}")
    not_binary = np.flatnonzero((rewards != 0) & (rewards != 1))
    if len(not_binary):
        first = int(not_binary[0])
        raise DataFormatError(path, f"dataset 'rewards': entry {first} is {float(rewards[first])!r}; a reward is 0 "
                                    "(failed) or 1 (succeeded)")
    if parents.dtype.kind not in "iu":
        raise DataFormatError(path, f"dataset 'parents' holds {parents.dtype}, not entry indices")
    backwards = np.flatnonzero((parents < -1) | (parents >= np.arange(len(parents))))
    if len(backwards):
        raise DataFormatError(path, f"dataset 'parents': entry {int(backwards[0])} names parent "
                                    f"{int(parents[backwards[0]])}; a parent is an earlier entry, or -1")
