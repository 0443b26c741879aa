"""Episodes on the bench: approach -> close -> lift -> shake -> outcome.

The outcome comes from what the object does in the simulation: ``dropped`` (not lifted, or no
longer between both fingers at the end), ``slipped`` (still held, but it moved in the hand by more
than ``slip_distance`` or ``slip_angle`` during the shake) or ``held``. The shake is a fixed
excitation of fast roto-translations of the hand, after the GRASPA stability procedure.

Derived procedures: a force-controlled grasp at a commanded force, a sweep of one grasp over
several heights, and the minimal holding force of a grasp (a bisection over force limits), from
which the force labels of the simulated dataset are made.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import mujoco
from .bench import Bench, quat_to_matrix, yaw_quat

OUTCOMES = ("held", "slipped", "dropped")


@dataclass(frozen=True)
class WorldGrasp:
    """A top-down grasp in the world: centre (x, y, z) between the pad centres, the opening axis'
    yaw, and the opening (m) the fingers start from."""

    x: float
    y: float
    z: float
    yaw: float
    opening: float

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])


@dataclass(frozen=True)
class EpisodeSettings:
    """Timing (s), distances (m) and the shake of an episode."""

    approach_clearance: float = 0.03   # start this far above the highest object
    approach_speed: float = 0.5
    close_time: float = 0.25
    settle_time: float = 0.1           # after closing, and after lifting
    lift_height: float = 0.10
    lift_time: float = 0.3
    shake_time: float = 0.6
    shake_translation: tuple = (0.025, 0.0, 0.015)  # amplitudes along the hand's x, y, z
    shake_rotation: tuple = (0.35, 0.25, 0.3)       # amplitudes (rad) about the hand's x, y, z
    shake_frequency: tuple = (2.5, 3.0, 2.0)        # Hz of the x / y / z components
    opening_margin: float = 0.012      # the fingers start this much wider than the grasp's opening
    slip_distance: float = 0.005
    slip_angle: float = np.deg2rad(10)
    record_every: int = 10             # record one sample every this many physics steps


@dataclass
class EpisodeRecord:
    outcome: str
    lifted: bool
    grip_force: np.ndarray             # mean normal force on (left, right) pad while lifted, N
    slip_distance: float               # how far the object moved in the hand during the shake, m
    force_limit: float
    series: dict = field(default_factory=dict, repr=False)   # name -> array over samples

    @property
    def success(self) -> bool:
        return self.outcome != "dropped"

    def save(self, path) -> None:
        """Write the outcome and the time series to a ``.npz`` file (plain arrays: it loads
        with ``np.load(path)`` and never unpickles anything)."""
        from ..io.atomic import atomic_path
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, outcome=np.array(self.outcome), lifted=np.array(self.lifted),
                                grip_force=self.grip_force, slip_distance=np.array(self.slip_distance),
                                force_limit=np.array(self.force_limit), **self.series)


def _smooth(n: int) -> np.ndarray:
    """0 -> 1 over n samples with zero velocity at both ends."""
    s = np.linspace(0.0, 1.0, max(n, 1))
    return 0.5 - 0.5 * np.cos(np.pi * s)


def _rotvec_quats(rotvecs: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) of rotation vectors (N, 3)."""
    angle = np.linalg.norm(rotvecs, axis=1, keepdims=True)
    axis = np.divide(rotvecs, angle, out=np.zeros_like(rotvecs), where=angle > 0)
    return np.hstack([np.cos(angle / 2), axis * np.sin(angle / 2)])


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of a quaternion (4,) with quaternions (N, 4), w x y z."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)


def _relative_pose(bench: Bench, i: int) -> tuple[np.ndarray, np.ndarray]:
    """The object's position and orientation in the hand frame."""
    hp, hq = bench.hand_pose()
    op, oq = bench.object_pose(i)
    inv = np.zeros(4)
    mujoco.mju_negQuat(inv, hq)
    rel_p = np.zeros(3)
    mujoco.mju_rotVecQuat(rel_p, op - hp, inv)
    rel_q = np.zeros(4)
    mujoco.mju_mulQuat(rel_q, inv, oq)
    return rel_p, rel_q


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(2 * np.arccos(np.clip(abs(np.dot(q1, q2)), 0.0, 1.0)))


def nearest_object(bench: Bench, xy) -> int:
    centres = np.array([bench.object_pose(i)[0][:2] for i in range(bench.n_objects)])
    return int(np.argmin(np.linalg.norm(centres - np.asarray(xy)[:2], axis=1)))


class _Recorder:
    FIELDS = ("time", "phase", "hand_pos", "hand_quat", "finger_pos", "finger_effort", "pad_force",
              "pressure", "taxel_depth", "slip", "object_pos", "object_quat")

    def __init__(self, bench: Bench, obj: int, enabled: bool):
        self.bench, self.obj, self.enabled = bench, obj, enabled
        self.rows = {k: [] for k in self.FIELDS}

    def sample(self, phase: int) -> None:
        if not self.enabled:
            return
        b = self.bench
        hp, hq = b.hand_pose()
        op, oq = b.object_pose(self.obj)
        forces, depth = b.pad_normal_forces(), b.taxel_depth()
        for k, v in zip(self.FIELDS, (b.data.time, phase, hp, hq, b.finger_positions(), b.finger_efforts(),
                                      forces, b.pressure_maps(depth, forces), depth, b.slip_speeds(), op, oq)):
            self.rows[k].append(v)

    def arrays(self) -> dict:
        if not self.enabled:
            return {}
        out = {k: np.asarray(v, dtype=np.float32) for k, v in self.rows.items()}
        out["phase"] = out["phase"].astype(np.int8)
        return out


PHASES = ("approach", "close", "lift", "shake", "hold")


def run_grasp(bench: Bench, grasp: WorldGrasp, force: float | None = None, object_index: int | None = None,
              settings: EpisodeSettings | None = None, record: bool = True, close_to: float | None = None,
              reset: bool = True) -> EpisodeRecord:
    """Execute one grasp-lift-shake episode from the settled scene.

    ``force`` is the force limit of each finger (N) for a force-limited close (default: the
    gripper's maximum); ``close_to`` instead closes under position control to that half-opening.
    """
    s = settings or EpisodeSettings()
    g = bench.config.gripper
    dt = bench.config.timestep
    m, d = bench.model, bench.data
    if reset:
        bench.reset()
    obj = nearest_object(bench, (grasp.x, grasp.y)) if object_index is None else object_index
    limit = g.max_force if force is None else float(force)
    if not 0 < limit <= g.max_force:
        raise ValueError(f"force must be in (0, {g.max_force:g}] N (the gripper's limit), got {force!r}")
    if not 0 < grasp.opening <= g.max_opening:
        raise ValueError(f"grasp opening must be in (0, {g.max_opening:g}] m, got {grasp.opening!r}")
    if not 0 <= obj < bench.n_objects:
        raise ValueError(f"object_index must be in [0, {bench.n_objects}), got {obj}")
    if close_to is not None and not 0 <= close_to <= g.max_opening / 2:
        raise ValueError(f"close_to is a half-opening in [0, {g.max_opening / 2:g}] m, got {close_to!r}")
    bench.set_force_limit(g.max_force if close_to is not None else limit)
    target = close_to if close_to is not None else -limit / g.finger_kp

    quat = yaw_quat(grasp.yaw)
    top = max(bench.object_top(i) for i in range(bench.n_objects))
    start = grasp.position.copy()
    start[2] = max(grasp.z + 0.02, top + g.pad_size[0] / 2 + s.approach_clearance)
    half_open = min((grasp.opening + s.opening_margin) / 2, g.max_opening / 2)
    bench.place_hand(start, quat)
    bench.open_fingers(half_open)
    mujoco.mj_forward(m, d)
    rec = _Recorder(bench, obj, record)

    def run(pos_path, quat_path, ctrl_path, phase, after_step=None):
        """Step along a hand path with finger set-points, one physics step per entry."""
        for k in range(len(pos_path)):
            d.mocap_pos[bench.mocap] = pos_path[k]
            d.mocap_quat[bench.mocap] = quat_path[k]
            d.ctrl[:2] = ctrl_path[k]
            mujoco.mj_step(m, d)
            if after_step is not None:
                after_step(k)
            if k % s.record_every == 0:
                rec.sample(phase)

    def still(n):
        return np.repeat(quat[None], n, 0), np.full(n, target)

    def steps(duration):
        return max(int(round(duration / dt)), 1)

    # approach: straight down to the grasp point
    n = steps(abs(start[2] - grasp.z) / s.approach_speed)
    path = start + np.outer(_smooth(n), grasp.position - start)
    run(path, np.repeat(quat[None], n, 0), np.full(n, half_open), 0)
    # close with a ramped set-point (an instant set-point would teleport the fingers), then settle
    n_close, n_settle = steps(s.close_time), steps(s.settle_time)
    ctrl = np.concatenate([half_open + _smooth(n_close) * (target - half_open), np.full(n_settle, target)])
    here = np.repeat(grasp.position[None], len(ctrl), 0)
    run(here, np.repeat(quat[None], len(ctrl), 0), ctrl, 1)
    # lift, then settle
    n_lift = steps(s.lift_time)
    lifted_pos = grasp.position + [0, 0, s.lift_height]
    path = np.concatenate([grasp.position + np.outer(_smooth(n_lift), [0, 0, s.lift_height]),
                           np.repeat(lifted_pos[None], n_settle, 0)])
    object_z0 = bench.object_pose(obj)[0][2]
    forces = []                        # the pads' forces while the lifted object hangs still

    def read_forces(k):
        if k >= n_lift and (k - n_lift) % 5 == 0:
            forces.append(bench.pad_normal_forces())

    run(path, *still(len(path)), 2, after_step=read_forces)
    grip_force = np.mean(forces, axis=0) if forces else np.zeros(2)
    lifted = bool(bench.contacts_with_pads(obj).all()
                  and bench.object_pose(obj)[0][2] - object_z0 > 0.5 * s.lift_height)
    if not lifted and not record:      # nothing left to learn from this episode: skip the shake
        return EpisodeRecord("dropped", False, grip_force, 0.0, limit, {})
    rel_p0, rel_q0 = _relative_pose(bench, obj)
    # shake: windowed sinusoids of translation and rotation in the hand frame
    n_shake = steps(s.shake_time)
    t = np.arange(n_shake) * dt
    window = np.sin(np.pi * t / s.shake_time) ** 2
    w = 2 * np.pi * np.asarray(s.shake_frequency)[:, None] * t
    offsets = (np.asarray(s.shake_translation)[:, None] * np.sin(w) * window).T
    angles = (np.asarray(s.shake_rotation)[:, None] * np.sin(w) * window).T
    pos_path = lifted_pos + offsets @ quat_to_matrix(quat).T
    quat_path = _quat_multiply(quat, _rotvec_quats(angles))      # rotations about the hand's own axes
    run(pos_path, quat_path, np.full(n_shake, target), 3)
    run(np.repeat(lifted_pos[None], n_settle, 0), *still(n_settle), 4)

    rel_p1, rel_q1 = _relative_pose(bench, obj)
    moved = float(np.linalg.norm(rel_p1 - rel_p0))
    still_held = bool(bench.contacts_with_pads(obj).all())
    if not lifted or not still_held:
        outcome = "dropped"
    elif moved > s.slip_distance or _angle_between(rel_q0, rel_q1) > s.slip_angle:
        outcome = "slipped"
    else:
        outcome = "held"
    return EpisodeRecord(outcome, lifted, grip_force, moved, limit, rec.arrays())


def force_controlled_grasp(bench: Bench, grasp: WorldGrasp, force: float, **kwargs) -> EpisodeRecord:
    """A grasp whose fingers close until each pushes with ``force`` newtons (the FQ / FRR experiments)."""
    return run_grasp(bench, grasp, force=force, **kwargs)


def height_sweep(bench: Bench, grasp: WorldGrasp, heights, **kwargs) -> list[EpisodeRecord]:
    """The same grasp executed at each of ``heights`` (z of the grasp point, m)."""
    return [run_grasp(bench, WorldGrasp(grasp.x, grasp.y, float(z), grasp.yaw, grasp.opening), **kwargs)
            for z in heights]


def minimal_holding_force(bench: Bench, grasp: WorldGrasp, low: float = 0.5, high: float | None = None,
                          iterations: int = 5, settings: EpisodeSettings | None = None,
                          object_index: int | None = None, high_holds: bool | None = None) -> float | None:
    """The smallest finger force limit (N) at which the grasp holds the object through the shake
    without slipping, to within a factor (high / low) ** (1 / 2 ** iterations); ``None`` when even
    ``high`` (default: the gripper's maximum) does not hold it. Pass ``high_holds`` when the
    outcome at ``high`` is already known."""
    high = bench.config.gripper.max_force if high is None else high
    if not 0 < low < high:
        raise ValueError(f"need 0 < low < high, got low={low} and high={high}")

    def holds(f):
        return run_grasp(bench, grasp, force=f, settings=settings, record=False,
                         object_index=object_index).outcome == "held"

    if not (holds(high) if high_holds is None else high_holds):
        return None
    lo, hi = low, high
    for _ in range(iterations):
        mid = float(np.sqrt(lo * hi))       # bisect in log space: forces span two decades
        if holds(mid):
            hi = mid
        else:
            lo = mid
    return hi
