"""``tvgd/ContactCorrection-v0``: the contact-learning task as a Gymnasium environment.

One episode = one attempt. ``reset`` drops the block at a new pose after a lift (the first
reset, or one given a seed, always does) and touches it at the uncorrected pose; the observation
is the touch's feature vector (``observation="features"``: finger positions, efforts, the raw
moments of both maps) or the touch itself (``observation="maps"``: the two e-skin maps and the
four finger readings). ``step(action)`` grasps with the correction and ends the episode; reward
1 when the block was lifted, else 0. The action is normalised to [-1, 1]^4 and scaled to the correction
limits (dx, dy, dz, dyaw: +-50 mm, +-50 mm, +-12.5 mm, +-90 degrees by default).

    import gymnasium, tvgd.contact_learning
    env = gymnasium.make("tvgd/ContactCorrection-v0")

``pose_seed`` draws the block's poses from their own stream, apart from the sensors' noise and
the environment's seed: what lets another method face the same sequence of poses.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from .features import contact_feature_names
from .task import ContactTask, ContactTaskSettings
from ..errors import SettingsError


class ContactCorrectionEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(self, observation: str = "features", settings: ContactTaskSettings | None = None,
                 render_mode: str | None = None, pose_seed=None):
        if observation not in ("features", "maps"):
            raise SettingsError(f"observation must be 'features' or 'maps', got {observation!r}")
        self.settings = settings or ContactTaskSettings()
        self.observation = observation
        self.render_mode = render_mode
        self.pose_seed = pose_seed
        rows, cols = self.settings.pad_grid
        if observation == "features":
            n = len(contact_feature_names())
            self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float64)
        else:
            self.observation_space = spaces.Dict({
                "maps": spaces.Box(-np.inf, np.inf, (2, rows, cols), np.float64),
                "fingers": spaces.Box(-np.inf, np.inf, (4,), np.float64)})
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.limits = np.asarray(self.settings.correction_limits, dtype=float)
        self.task: ContactTask | None = None
        self._last_lifted = True
        self._touch = None

    def _observe(self):
        t = self._touch       # fresh arrays every call: the terminal observation is the touch again
        if self.observation == "features":
            return t.features()
        return {"maps": t.maps.copy(), "fingers": np.concatenate([t.finger_positions, t.finger_efforts])}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.task is None or seed is not None:
            if self.task is not None:
                self.task.close()
            poses = None if self.pose_seed is None else np.random.default_rng(self.pose_seed)
            self.task = ContactTask(self.settings, self.np_random, poses)
        elif self._last_lifted:
            self.task.drop()
        self._touch = self.task.touch()
        return self._observe(), {"block_pose": self.task.block_pose(), "collided": self._touch.collided}

    def correction(self, action) -> np.ndarray:
        """The correction (m, m, m, rad) of a normalised action."""
        return np.clip(np.asarray(action, dtype=float), -1.0, 1.0) * self.limits

    def step(self, action):
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        result = self.task.attempt(self.correction(action))
        self._last_lifted = result.lifted
        # "is_success" is the key Gymnasium wrappers and stable-baselines3 read
        info = {"lifted": result.lifted, "is_success": result.lifted, "outcome": result.outcome,
                "aperture": result.aperture}
        return self._observe(), float(result.lifted), True, False, info

    def render(self):
        if self.task is None:
            return None
        h = self.task.view()["height"]
        return (np.clip(h / max(h.max(), 1e-6), 0, 1)[..., None].repeat(3, -1) * 255).astype(np.uint8)

    def close(self):
        if self.task is not None:
            self.task.close()
            self.task = None


gymnasium.register("tvgd/ContactCorrection-v0", entry_point="tvgd.contact_learning.env:ContactCorrectionEnv")
