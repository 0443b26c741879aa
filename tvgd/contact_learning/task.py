"""The contact-learning task on the bench: a long block, a touch, a corrected grasp.

A block longer than the gripper opens (14 cm against 12 cm) lies at a random pose. The
uncorrected grasp is the centre of the block's points seen by the depth camera (back-projected
with the camera's intrinsics), with the gripper's opening axis along the world x axis (yaw 0):
it fails whenever the block lies more along x than across it. One attempt:

1. touch: down to the uncorrected pose, fingers open, then close with a light force; record
   finger positions, motor efforts and both pads' e-skin maps (the no-contact mean subtracted);
   an approach that lands on the block stops there, and that is what the touch records;
2. grasp: from above, at the uncorrected pose plus the correction (dx, dy, dz, dyaw), close with
   the grasp force and lift (then the bench's shake, whose outcome is recorded too);
3. lifted when the aperture after the lift is above 5% of the full opening: the block is still
   between the fingers (``lifted_rate`` counts these). After a lift the block is dropped at a new pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.bench import (Bench, BenchConfig, CameraConfig, GripperConfig, PlacedObject, Scene, quat_to_matrix,
                         yaw_quat)
from ..sim.depth_noise import DepthNoise
from ..sim.episodes import PHASES, WorldGrasp, run_grasp
from ..sim.objects import MATERIALS, SimObject
from .features import contact_features, vision_features
from ..errors import SettingsError


@dataclass(frozen=True)
class ContactTaskSettings:
    block_size: tuple = (0.07, 0.02, 0.02)        # half-extents, m
    workspace: float = 0.05                       # block centre within +- this of the table centre, m
    pad_grid: tuple = (9, 16)                     # e-skin taxels per finger
    touch_force: float = 2.0                      # N, the touch's closing force
    grasp_force: float = 15.0                     # N, the corrected grasp's
    correction_limits: tuple = (0.05, 0.05, 0.0125, np.pi / 2)   # |dx|, |dy|, |dz| (m), |dyaw| (rad)
    lifted_aperture: float = 0.05                # fraction of the full opening
    skin_offset: float = 2000.0                   # Pa, the largest per-taxel offset of the e-skin at rest
    skin_noise: float = 300.0                     # Pa, read-out noise
    depth_noise: float = 0.0008                   # m
    image_size: tuple = (160, 160)

    def __post_init__(self):
        if len(self.block_size) != 3 or min(self.block_size) <= 0 or self.workspace < 0:
            raise SettingsError(f"block_size must be 3 positive half-extents and workspace >= 0, got "
                                f"{self.block_size}, {self.workspace}")
        if len(self.correction_limits) != 4 or min(self.correction_limits) <= 0:
            raise SettingsError(f"correction_limits must be 4 positive bounds, got {self.correction_limits}")
        if not (0 < self.touch_force and 0 < self.grasp_force):
            raise SettingsError(f"touch_force and grasp_force must be positive, got {self.touch_force}, "
                                f"{self.grasp_force}")
        if not 0 < self.lifted_aperture < 1:
            raise SettingsError(f"task.lifted_aperture must be a fraction of the full opening in (0, 1), got "
                                f"{self.lifted_aperture!r}")


@dataclass
class Touch:
    finger_positions: np.ndarray       # (2,) half-openings, m
    finger_efforts: np.ndarray         # (2,) N
    maps: np.ndarray                   # (2, rows, cols) Pa, no-contact mean subtracted
    collided: bool                     # the approach landed on the block

    def features(self) -> np.ndarray:
        return contact_features(self.finger_positions, self.finger_efforts, self.maps)


@dataclass
class AttemptResult:
    lifted: bool                       # the block is still between the fingers after the lift
    outcome: str                       # the bench's: held / slipped / dropped / collided
    aperture: float                    # m, after the lift


class ContactTask:
    """The bench, the block and its pose; ``drop`` a new pose, ``touch``, ``attempt``."""

    def __init__(self, settings: ContactTaskSettings = ContactTaskSettings(), rng: np.random.Generator | None = None,
                 pose_rng: np.random.Generator | None = None):
        """``rng`` (required, seeded) draws the sensors' noise and the random corrections;
        ``pose_rng`` the block's poses (default: ``rng``). Methods compared on one task share a
        ``pose_rng`` seed, so run r of each sees the same sequence of poses."""
        if rng is None:
            raise SettingsError("ContactTask needs rng, a seeded numpy Generator (no hidden fixed seed)")
        self.s = settings
        self.rng = rng
        self.pose_rng = pose_rng if pose_rng is not None else rng
        mat = MATERIALS["long_block"]
        size = tuple(float(v) for v in settings.block_size)
        self.block = SimObject("box", size, mass=float(mat.density * 8 * np.prod(size)), friction=mat.friction,
                               stiffness=mat.stiffness, rgba=mat.rgba, material=mat.name)
        self.config = BenchConfig(gripper=GripperConfig(pad_grid=tuple(settings.pad_grid)),
                                  camera=CameraConfig(image_size=tuple(settings.image_size)))
        self.bench = Bench(Scene((PlacedObject(self.block, (0.0, 0.0)),)), self.config)
        rows, cols = settings.pad_grid
        # the e-skin's per-taxel offset at rest, which the no-contact mean removes
        self.skin_baseline = self.rng.uniform(0, settings.skin_offset, (2, rows, cols))
        self.no_contact = np.mean([self._read_skin() for _ in range(10)], axis=0)   # hand parked: no contact
        self._renderer = None
        self.poses: list = []          # (x, y, yaw) of every pose the block was dropped at
        self.drop()

    # ---- the block ---------------------------------------------------------------------
    def drop(self) -> None:
        """Drop the block at a new random pose and let it settle."""
        xy = self.pose_rng.uniform(-self.s.workspace, self.s.workspace, 2)
        self.place(xy[0], xy[1], float(self.pose_rng.uniform(-np.pi, np.pi)))

    def place(self, x: float, y: float, yaw: float) -> None:
        """Drop the block at (x, y) with its long axis at ``yaw`` and let it settle."""
        self.bench.rearrange(Scene((PlacedObject(self.block, (float(x), float(y)), tuple(yaw_quat(yaw))),)))
        self._view = None
        self.poses.append(self.block_pose())

    def block_pose(self) -> tuple[float, float, float]:
        """The block's settled (x, y, yaw of its long axis), from the simulation."""
        pos, quat = self.bench.object_pose(0)
        axis = quat_to_matrix(quat)[:, 0]
        return float(pos[0]), float(pos[1]), float(np.arctan2(axis[1], axis[0]))

    # ---- seeing ------------------------------------------------------------------------
    def view(self, new: bool = False) -> dict:
        """The depth camera's view: the block's height image and mask, and the uncorrected grasp
        position (the centre of the block's visible points). ``new=True`` takes a new image (new
        sensor noise) of the same pose; otherwise the pose's last image is reused."""
        if self._view is None or new:
            if self._renderer is None:
                from ..sim.render import SceneRenderer
                self._renderer = SceneRenderer(self.s.image_size)
            self.bench.reset()
            _, depth = self._renderer.render(self.bench)
            depth = DepthNoise(sigma=self.s.depth_noise).apply(depth, self.config.camera.intrinsics[0, 0], self.rng)
            points = self.config.camera.back_project(depth)
            mask = points[..., 2] > 0.005                       # above the table
            if not mask.any():
                raise RuntimeError("the depth camera does not see the block")
            centre = points[mask].mean(axis=0)
            self._view = {"height": np.where(mask, points[..., 2], 0.0), "mask": mask, "centre": centre}
        return self._view

    def vision_features(self) -> np.ndarray:
        """Central moments of a new image of the block (each attempt looks again)."""
        v = self.view(new=True)
        return vision_features(v["height"], v["mask"])

    # ---- touching and grasping -------------------------------------------------------------
    def _read_skin(self) -> np.ndarray:
        return self.bench.pressure_maps() + self.skin_baseline + \
            self.rng.normal(0, self.s.skin_noise, self.skin_baseline.shape)

    def _grasp(self, correction=(0.0, 0.0, 0.0, 0.0)) -> WorldGrasp:
        g = self.config.gripper
        dx, dy, dz, dyaw = np.clip(np.asarray(correction, float), -np.asarray(self.s.correction_limits),
                                   self.s.correction_limits)
        x, y, z = self.view()["centre"]
        lowest = g.lowest_grasp_height
        return WorldGrasp(float(x + dx), float(y + dy), float(max(z + dz, lowest)), float(dyaw),
                          g.widest_grasp_opening)

    def touch(self) -> Touch:
        """Close lightly at the uncorrected pose and read the fingers and the e-skin."""
        rec = run_grasp(self.bench, self._grasp(), force=self.s.touch_force, object_index=0, record=False,
                        lift=False)
        b = self.bench
        touch = Touch(b.finger_positions(), b.finger_efforts(), self._read_skin() - self.no_contact,
                      rec.outcome == "collided")
        b.reset()
        return touch

    def attempt(self, correction) -> AttemptResult:
        """Grasp at the uncorrected pose plus ``correction`` and lift."""
        rec = run_grasp(self.bench, self._grasp(correction), force=self.s.grasp_force, object_index=0)
        lift = np.flatnonzero(rec.series["phase"] == PHASES.index("lift")) if rec.series else []
        aperture = float(rec.series["finger_pos"][lift[-1]].sum()) if len(lift) else 0.0
        lifted = rec.outcome != "collided" and aperture > self.s.lifted_aperture * self.config.gripper.max_opening
        self.bench.reset()
        return AttemptResult(bool(lifted), rec.outcome, aperture)

    def random_correction(self) -> np.ndarray:
        limits = np.asarray(self.s.correction_limits)
        return self.rng.uniform(-limits, limits)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
