"""A Gymnasium environment over the bench, so standard RL baselines can be run against it.

One episode = one grasp: ``reset`` lays out a random scene and returns the top-down RGB-D image;
``step`` executes a grasp and ends the episode. The action is normalised to [-1, 1]^6, as
``ContactCorrection-v0``'s is, and mapped linearly onto ``(x, y, z, yaw, opening, force)``
between ``grasp_low`` and ``grasp_high`` (metres, radians, newtons), so that RL baselines see
every component on one scale. Reward: 1 when the object is held through the shake, 0.5 when it
slipped in the hand, 0 when dropped or when the gripper hit the table or an object on its way
down, minus ``force_cost`` per newton of finger force (the TVGD argument: hold with no more
force than needed).

    import gymnasium, tvgd.sim.env
    env = gymnasium.make("tvgd/TopDownGrasp-v0")
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from .bench import Bench, BenchConfig, CameraConfig, GripperConfig
from .depth_noise import DepthNoise
from .episodes import WorldGrasp, run_grasp
from .render import SceneRenderer
from .scenes import WORKSPACE, random_scene

REWARD = {"held": 1.0, "slipped": 0.5, "dropped": 0.0, "collided": 0.0}


class TopDownGraspEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}     # one frame per grasp

    def __init__(self, image_size=(336, 336), n_objects=(1, 4), force_cost: float = 0.01,
                 depth_noise: float = 0.0008, pad_grid=(8, 8), render_mode: str | None = None):
        self.config = BenchConfig(gripper=GripperConfig(pad_grid=tuple(pad_grid)),
                                  camera=CameraConfig(image_size=tuple(image_size)))
        self.n_objects, self.force_cost, self.depth_noise = tuple(n_objects), force_cost, depth_noise
        self.render_mode = render_mode
        rows, cols = image_size
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (rows, cols, 3), np.uint8),
            "depth": spaces.Box(0.0, 10.0, (rows, cols), np.float32)})
        g = self.config.gripper
        # the grasp the normalised action's -1 and +1 stand for: x, y, z (m), yaw (rad), opening (m), force (N)
        self.grasp_low = np.array([-WORKSPACE - 0.03, -WORKSPACE - 0.03, g.lowest_grasp_height, -np.pi / 2, 0.01, 0.5])
        self.grasp_high = np.array([WORKSPACE + 0.03, WORKSPACE + 0.03, 0.15, np.pi / 2, g.widest_grasp_opening,
                                    g.max_force])
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self._renderer = None
        self.bench = None
        self._observation = None

    @property
    def camera(self) -> CameraConfig:
        """Intrinsics and extrinsics of the observation camera (for ``GraspPlanner.to_robot``)."""
        return self.config.camera

    def _observe(self) -> dict:
        if self._renderer is None:
            self._renderer = SceneRenderer(self.config.camera.image_size)
        rgb, depth = self._renderer.render(self.bench)
        depth = DepthNoise(sigma=self.depth_noise).apply(depth, self.config.camera.intrinsics[0, 0], self.np_random)
        self._observation = {"rgb": rgb, "depth": np.clip(depth, 0.0, 10.0).astype(np.float32)}
        return self._observation

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.bench = Bench(random_scene(self.np_random, n_objects=self.n_objects), self.config)
        return self._observe(), {"n_objects": self.bench.n_objects}

    def step(self, action):
        if self.bench is None:
            raise RuntimeError("call reset() before step()")
        a = self.grasp_from_action(action)
        grasp = WorldGrasp(*map(float, a[:5]))
        rec = run_grasp(self.bench, grasp, force=float(a[5]), record=False)
        reward = REWARD[rec.outcome] - self.force_cost * float(a[5])
        info = {"outcome": rec.outcome, "grip_force": rec.grip_force, "slip_distance": rec.slip_distance}
        # the episode ends here: the terminal observation is the image the grasp was planned on
        return {k: v.copy() for k, v in self._observation.items()}, reward, True, False, info

    def grasp_from_action(self, action) -> np.ndarray:
        """``(x, y, z, yaw, opening, force)`` in metres, radians and newtons for a normalised action."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return self.grasp_low + (a + 1.0) / 2.0 * (self.grasp_high - self.grasp_low)

    def action_from_grasp(self, grasp) -> np.ndarray:
        """The normalised action of ``(x, y, z, yaw, opening, force)`` (the inverse of ``grasp_from_action``)."""
        g = np.asarray(grasp, dtype=np.float64)
        return (2.0 * (g - self.grasp_low) / (self.grasp_high - self.grasp_low) - 1.0).astype(np.float32)

    def render(self):
        return None if self._observation is None else self._observation["rgb"]

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


gymnasium.register("tvgd/TopDownGrasp-v0", entry_point="tvgd.sim.env:TopDownGraspEnv")
