"""Episodes on the bench: approach -> close -> lift -> shake -> outcome.

The close works like a real parallel gripper's: the fingers close at ``close_speed`` under
position control until both pads touch, then hold the object with the force limit (a force-limited
close from the start would close at limit / damping, and never reach the object at low limits).

The outcome comes from what the object does in the simulation:

- ``collided``: the gripper hit the table or an object on its way down (a grasp below the table,
  narrower than the object, or into a neighbour); nothing is lifted;
- ``dropped``: not lifted, or no longer between both pads at the end;
- ``slipped``: still held at the end, but it moved in the hand by more than ``slip_distance`` or
  ``slip_angle`` at some moment after the grip closed (during the lift, the shake or the final
  hold; ``EpisodeRecord.slip_phase`` says where it first did);
- ``held``: otherwise.

The shake is a fixed excitation of fast roto-translations of the hand, after the GRASPA stability
procedure.

Derived procedures: a force-controlled grasp at a commanded force, a sweep of one grasp over
several heights, and the minimal holding force of a grasp (a bracket search over force limits that
starts at the static estimate m g / (2 mu)), by force-limited closes or, as the simulated dataset's
force labels and the force-control experiment's oracle are made, by set-points of the fingertip
force loop (``loop_noise=``: the controller the force-controlled grasps run). Force-limited tries
resume from the contact state of the first one; every try stops at the slip; a one-episode
force ramp (``holding_force_ramp``) estimates the same force, less accurately (benchmarks/holding_force.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np

from ..tactile.fsr import FSRModel
from . import mujoco
from .bench import Bench, quat_to_matrix, yaw_quat
from ..errors import SettingsError

class Outcome(str, Enum):
    """What a grasp did with the object: the one vocabulary of every method. The values are the
    strings that records, files and tables hold (``Outcome.HELD == "held"``)."""

    HELD = "held"                      # lifted, shaken and still in the hand, without slipping
    SLIPPED = "slipped"                # still in the hand after the shake, but it slid
    DROPPED = "dropped"                # lost on the lift or the shake
    COLLIDED = "collided"              # the gripper hit something on its way down: no grasp


OUTCOMES = tuple(o.value for o in Outcome)


def kept(outcome) -> bool:
    """Whether a grasp kept the object: held or slipped (the ``kept_rate`` of every method)."""
    return outcome in (Outcome.HELD, Outcome.SLIPPED)


def held(outcome) -> bool:
    """Whether a grasp held the object without slipping (the ``held_rate``)."""
    return outcome == Outcome.HELD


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
    contact_force: float = 0.02        # N on both pads: the close switches from position to force control
    grip_settle: tuple = (0.05, 0.3)   # s, least and most time for the fingers to come to rest on the object
    rest_speed: float = 0.0005         # m/s: fingers slower than this are at rest
    settle_time: float = 0.1           # after lifting
    lift_height: float = 0.10
    lift_time: float = 0.3
    shake_time: float = 0.6
    shake_translation: tuple = (0.025, 0.0, 0.015)  # amplitudes along the hand's x, y, z
    shake_rotation: tuple = (0.35, 0.25, 0.3)       # amplitudes (rad) about the hand's x, y, z
    shake_frequency: tuple = (2.5, 3.0, 2.0)        # Hz of the x / y / z components
    approach_extra_opening: float = 0.012   # the fingers start this much wider than the grasp's opening
    slip_distance: float = 0.005
    slip_angle: float = np.deg2rad(10)
    record_every: int = 10             # record one sample every this many physics steps
    check_every: int = 5               # look for collisions and slip every this many physics steps


@dataclass
class EpisodeRecord:
    outcome: str
    lifted: bool
    grip_force: np.ndarray             # mean normal force on (left, right) pad while lifted, N
    slip_distance: float               # largest displacement of the object in the hand since the grip closed, m
    force_limit: float
    series: dict = field(default_factory=dict, repr=False)   # name -> array over samples
    slip_angle: float = 0.0            # largest rotation of the object in the hand since the grip closed, rad
    slip_phase: str | None = None      # phase in which the slip threshold was first passed
    collision: tuple = ()              # what the gripper hit on its way down ("table", "obj1", ...)
    grip_pressure: np.ndarray | None = field(default=None, repr=False)  # (2, rows, cols) Pa when the grip closed, before the lift
    # the bench's state at the moment both pads touched (``keep_contact_state=True``): ``run_grasp(resume=...)``
    # continues from it at another force without repeating the approach and the close
    contact_state: np.ndarray | None = field(default=None, repr=False)

    @property
    def kept(self) -> bool:
        """Held or slipped (``tvgd.sim.episodes.kept``)."""
        return kept(self.outcome)

    def save(self, path) -> None:
        """Write the outcome and the time series to a ``.npz`` file (plain arrays: it loads
        with ``np.load(path)`` and never unpickles anything)."""
        from ..io.atomic import atomic_path
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, outcome=np.array(self.outcome), lifted=np.array(self.lifted),
                                grip_force=self.grip_force, slip_distance=np.array(self.slip_distance),
                                slip_angle=np.array(self.slip_angle), slip_phase=np.array(self.slip_phase or ""),
                                collision=np.array(",".join(self.collision)),
                                force_limit=np.array(self.force_limit),
                                **({} if self.grip_pressure is None else {"grip_pressure": self.grip_pressure}),
                                **self.series)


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


def _relative_pose(bench: Bench, i: int, qpos: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The object's position and orientation in the hand frame, now or at the positions ``qpos``."""
    q = bench.data.qpos if qpos is None else qpos
    h, o = bench.hand_qpos, bench.object_qpos[i]
    hp, hq, op, oq = q[h:h + 3], q[h + 3:h + 7], q[o:o + 3], q[o + 3:o + 7]
    inv, rel_p, rel_q = np.empty(4), np.empty(3), np.empty(4)
    mujoco.mju_negQuat(inv, hq)
    mujoco.mju_rotVecQuat(rel_p, op - hp, inv)
    mujoco.mju_mulQuat(rel_q, inv, oq)
    return rel_p, rel_q


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    # min / max: np.clip's result, at a tenth of its cost on one number (the slip checks call this often)
    return float(2 * np.arccos(min(max(abs(np.dot(q1, q2)), 0.0), 1.0)))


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
        forces, depth, slip = b.pad_readouts()
        for k, v in zip(self.FIELDS, (b.data.time, phase, hp, hq, b.finger_positions(), b.finger_efforts(),
                                      forces, b.pressure_maps(depth, forces), depth, slip, op, oq)):
            self.rows[k].append(v)

    def arrays(self) -> dict:
        if not self.enabled:
            return {}
        out = {k: np.asarray(v, dtype=np.float32) for k, v in self.rows.items()}
        out["phase"] = out["phase"].astype(np.int8)
        return out


PHASES = ("approach", "close", "lift", "shake", "hold")
ROLL_CHUNK = 50                        # physics steps per mujoco.rollout call in an episode's open-loop phases


class GripController(Protocol):
    """Decides, once per control cycle of the grip, whether to tighten: ``next_force`` returns the
    next force limit (N), or None to stop tightening and lift."""

    cycle_time: float                  # s between decisions

    def next_force(self, bench: Bench, cycle: int, force: float) -> float | None: ...


@dataclass(frozen=True)
class ForceLoop:
    """A fingertip force loop: every ``period`` seconds the two FSR read-outs (volts, with
    ``voltage_noise``) are turned into newtons by the FSR model, and a PI law on the error to the
    set-point gives the force the finger servo is asked for, which becomes its position set-point
    (the servo pushes ``finger_kp`` x (position - set-point)). The motor's force limit stays at the
    gripper's maximum: the loop, not the limit, sets the force."""

    kp: float = 0.3                    # N of command per N of error
    ki: float = 15.0                   # N of command per N.s of integrated error
    period: float = 0.01               # s between sensor reads (100 Hz)
    voltage_noise: float = 0.01        # V, FSR read-out noise
    fsr: FSRModel = FSRModel()         # U = k F + b (the TVGD paper's calibration by default)


def settling_time(rec, setpoint: float, band: float = 0.1) -> float:
    """Seconds from a force-controlled episode's first FSR read (``rec.series["fsr_force"]``) until
    the force the loop read stays within ``band`` of ``setpoint``; inf if it never does."""
    reads = rec.series["fsr_force"]
    t, f = reads[:, 0] - reads[0, 0], reads[:, 1:].mean(axis=1)
    outside = np.flatnonzero(np.abs(f - setpoint) > band * setpoint)
    if not len(outside):
        return 0.0
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < len(t) else float("inf")


class _ForceRegulator:
    def __init__(self, bench: Bench, setpoint: float, loop: ForceLoop, rng: np.random.Generator):
        self.bench, self.setpoint, self.loop, self.rng = bench, float(setpoint), loop, rng
        self.fsr = loop.fsr
        self.integral = 0.0
        self.ctrl = None
        self.measured = []             # (time, left N, right N) at every read

    def update(self) -> float:
        """Read the sensors and return the fingers' position set-point."""
        b, g = self.bench, self.bench.config.gripper
        volts = b.fsr_voltages(self.fsr) + self.rng.normal(0, self.loop.voltage_noise, 2)
        forces = np.maximum(self.fsr.volts_to_newtons(volts), 0.0)
        self.measured.append((b.data.time, *forces))
        error = self.setpoint - float(forces.mean())
        self.integral = float(np.clip(self.integral + error * self.loop.period, -g.max_force / self.loop.ki,
                                      g.max_force / self.loop.ki))
        command = np.clip(self.setpoint + self.loop.kp * error + self.loop.ki * self.integral, 0.0, g.max_force)
        self.ctrl = float(b.finger_positions().mean() - command / g.finger_kp)
        return self.ctrl


def run_grasp(bench: Bench, grasp: WorldGrasp, force: float | None = None, object_index: int | None = None,
              settings: EpisodeSettings | None = None, record: bool = True, close_to: float | None = None,
              reset: bool = True, grip_controller: GripController | None = None,
              max_cycles: int = 500, lift: bool = True, force_setpoint: float | None = None,
              force_loop: ForceLoop | None = None, rng: np.random.Generator | None = None,
              keep_contact_state: bool = False, resume: np.ndarray | None = None,
              until_slip: bool = False) -> EpisodeRecord:
    """Execute one grasp-lift-shake episode from the settled scene.

    ``force`` is the force limit of each finger (N) for a force-limited close (default: the
    gripper's maximum); ``close_to`` instead closes under position control to that half-opening.
    With a ``grip_controller`` the grip starts at ``force`` once both pads touch, and each control
    cycle the controller chooses the next limit (a closed loop that tightens until it judges the
    grasp stable); it stops at the gripper's maximum force or after ``max_cycles`` cycles.
    ``EpisodeRecord.force_limit`` is then the last limit. ``force_setpoint`` (N per finger)
    instead regulates the fingertip force from the FSR read-outs with a ``ForceLoop`` from the
    moment both pads touch to the end (``rng``, a seeded generator, draws the sensor noise, and
    is required with ``force_setpoint``: no hidden fixed seed); the series then has
    ``fsr_force``, the force the loop read. ``lift=False`` stops once the grip has
    closed (a touch), with outcome ``"touched"`` and the bench left in that state, so its
    read-outs show the touch (an approach that collides stops where it touched, as always).

    For searches over the force limit of one grasp: the approach and the close until both pads
    touch do not depend on the force limit, so ``keep_contact_state=True`` keeps the bench's state
    at that moment in ``EpisodeRecord.contact_state``, and ``resume=`` that state continues from it
    (the same episode, step for step, as one started from the settled scene). ``until_slip=True``
    ends the episode as soon as the object has moved in the hand by more than the slip thresholds
    (outcome ``"slipped"``, even if it would have been dropped later): for questions that only ask
    whether a force holds.
    """
    s = settings or EpisodeSettings()
    if force_setpoint is not None and rng is None:
        raise SettingsError("run_grasp: force_setpoint needs rng, a seeded numpy Generator for the FSR noise")
    g = bench.config.gripper
    dt = bench.config.timestep
    m, d = bench.model, bench.data
    if reset:
        bench.reset()
    obj = nearest_object(bench, (grasp.x, grasp.y)) if object_index is None else object_index
    limit = g.max_force if force is None else float(force)
    if not 0 < limit <= g.max_force:
        raise SettingsError(f"force must be in (0, {g.max_force:g}] N (the gripper's limit), got {force!r}")
    if not 0 < grasp.opening <= g.max_opening:
        raise SettingsError(f"grasp opening must be in (0, {g.max_opening:g}] m, got {grasp.opening!r}")
    if not 0 <= obj < bench.n_objects:
        raise SettingsError(f"object_index must be in [0, {bench.n_objects}), got {obj}")
    if close_to is not None and not 0 <= close_to <= g.max_opening / 2:
        raise SettingsError(f"close_to is a half-opening in [0, {g.max_opening / 2:g}] m, got {close_to!r}")
    if sum(x is not None for x in (grip_controller, close_to, force_setpoint)) > 1:
        raise SettingsError("pass at most one of close_to, grip_controller and force_setpoint")
    if (resume is not None or keep_contact_state) and (grip_controller, close_to, force_setpoint) != (None,) * 3:
        raise SettingsError("keep_contact_state and resume are for force-limited closes: not with close_to, "
                            "grip_controller or force_setpoint")
    if force_setpoint is not None and not 0 < force_setpoint <= g.max_force:
        raise SettingsError(f"force_setpoint must be in (0, {g.max_force:g}] N, got {force_setpoint!r}")
    # a force-limited close holds with its set-point past closed, so the servo saturates at the limit
    # (for a controlled grip at any limit up to the maximum)
    hold_target = close_to if close_to is not None else \
        -(g.max_force if grip_controller is not None else limit) / g.finger_kp

    quat = yaw_quat(grasp.yaw)
    top = max(bench.object_top(i) for i in range(bench.n_objects))
    start = grasp.position.copy()
    start[2] = max(grasp.z + 0.02, top + g.pad_size[0] / 2 + s.approach_clearance)
    half_open = min((grasp.opening + s.approach_extra_opening) / 2, g.max_opening / 2)
    bench.set_force_limit(g.max_force)
    bench.place_hand(start, quat)
    bench.open_fingers(half_open)
    mujoco.mj_forward(m, d)
    rec = _Recorder(bench, obj, record)
    slip = _SlipWatch(bench, obj, s)
    regulator = None                   # the force loop, once both pads touch
    loop = force_loop or ForceLoop()
    loop_every = max(int(round(loop.period / dt)), 1)

    def step(pos, q, ctrl, phase, k):
        d.mocap_pos[bench.mocap] = pos
        d.mocap_quat[bench.mocap] = q
        if regulator is not None:
            ctrl = regulator.update() if k % loop_every == 0 or regulator.ctrl is None else regulator.ctrl
        d.ctrl[:2] = ctrl
        mujoco.mj_step(m, d)
        if k % s.record_every == 0:
            rec.sample(phase)
        if phase >= 2 and k % s.check_every == 0:
            slip.check(phase)
            if until_slip and slip.phase is not None:
                raise _SlippedEarly

    def run(pos_path, quat_path, ctrl, phase, after_step=None, first=0):
        """Step along a hand path with a finger set-point, one physics step per entry; the
        entries are the path's from index ``first`` on (which sets the steps that check)."""
        if after_step is None and regulator is None and not record:
            # nothing to do between the steps but the slip checks: the steps run in C, a chunk at
            # a time (so an until_slip try still ends soon after its slip), and the checks read
            # the positions after each step that the rollout returns
            for start in range(0, len(pos_path), ROLL_CHUNK):
                qpos = bench.roll(pos_path[start:start + ROLL_CHUNK], quat_path[start:start + ROLL_CHUNK], ctrl)
                if phase < 2:
                    continue
                k0 = first + start
                for k in range(k0 + (-k0) % s.check_every, k0 + len(qpos), s.check_every):
                    slip.check(phase, qpos[k - k0])
                    if until_slip and slip.phase is not None:
                        raise _SlippedEarly
            return
        for k in range(len(pos_path)):
            step(pos_path[k], quat_path[k], ctrl, phase, first + k)
            if after_step is not None:
                after_step(first + k)

    def still(n):
        return np.repeat(quat[None], n, 0)

    def steps(duration):
        return max(int(round(duration / dt)), 1)

    grip_pressure = None

    contact_state = None

    def episode(outcome, lifted=False, grip_force=np.zeros(2), collision=()):
        series = rec.arrays()
        if regulator is not None and record:
            series["fsr_force"] = np.asarray(regulator.measured, dtype=np.float32).reshape(-1, 3)
        return EpisodeRecord(outcome, lifted, grip_force, slip.distance, limit, series, slip.angle,
                             slip.phase, tuple(sorted(collision)), grip_pressure, contact_state)

    if resume is not None:
        size = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION)
        if np.shape(resume) != (size,):
            raise SettingsError(f"resume is a contact_state of this bench ({size} values), got shape {np.shape(resume)}")
        bench.restore_state(resume)
        if not np.allclose(d.mocap_pos[bench.mocap], grasp.position, atol=1e-9):
            raise SettingsError(f"resume: that contact_state was kept for a grasp at {d.mocap_pos[bench.mocap].round(4)}, "
                                f"not for this one at {grasp.position.round(4)}")
    else:
        # approach: straight down to the grasp point, fingers open; anything touched on the way is a collision
        n = steps(abs(start[2] - grasp.z) / s.approach_speed)
        path = start + np.outer(_smooth(n), grasp.position - start)
        for k in range(n):
            step(path[k], quat, half_open, 0, k)
            if bench.gripper_touches():
                return episode("collided", collision=bench.gripper_contacts())
        # close at close_speed under position control until both pads touch (or, for a
        # position-controlled close, until the set-point is reached) ...
        goal = close_to if close_to is not None else 0.0
        if force_setpoint is not None:
            # a guarded close: until both pads touch, the motor pushes at most the set-point (or the
            # force its damping takes at close_speed, so it still closes at that speed), so pushing an
            # off-centre object along does not spike the force before the loop takes over
            bench.set_force_limit(min(max(force_setpoint, 1.5 * g.finger_damping * g.close_speed), g.max_force))
        n_close = steps(abs(half_open - goal) / g.close_speed)
        ramp = half_open + (goal - half_open) * np.arange(1, n_close + 1) / n_close
        for k in range(n_close):
            step(grasp.position, quat, ramp[k], 1, k)
            if close_to is None and (bench.pad_normal_forces() > s.contact_force).all():
                break
        if keep_contact_state:
            contact_state = bench.save_state()
    if force_setpoint is not None:
        # ... or hand the fingers to the force loop (the motor may push up to its maximum)
        bench.set_force_limit(g.max_force)
        regulator = _ForceRegulator(bench, force_setpoint, loop, rng)
    if grip_controller is None:
        # ... then hold with the force limit until the fingers rest (heavy objects take longer)
        if regulator is None:
            bench.set_force_limit(g.max_force if close_to is not None else limit)
        least, most = steps(s.grip_settle[0]), steps(s.grip_settle[1])
        moves = []                         # finger travel between checks: at rest when two in a row are small
        last = bench.finger_positions()
        for k in range(1, most + 1):
            step(grasp.position, quat, hold_target, 1, k)
            if k % s.check_every == 0:
                now = bench.finger_positions()
                moves.append(np.abs(now - last).max() / (s.check_every * dt))
                last = now
                if k >= least and max(moves[-2:]) < s.rest_speed:
                    break
    else:
        # ... or let the controller tighten, one decision per control cycle
        n_cycle = steps(grip_controller.cycle_time)
        for cycle in range(max_cycles):
            bench.set_force_limit(limit)
            for k in range(n_cycle):
                step(grasp.position, quat, hold_target, 1, k)
            wanted = None if limit >= g.max_force else grip_controller.next_force(bench, cycle, limit)
            if wanted is None:
                break
            limit = float(min(max(wanted, limit), g.max_force))      # a grip only tightens
    grip_pressure = bench.pressure_maps()
    if not lift:
        return episode("touched", grip_force=bench.pad_normal_forces())

    def lift_and_shake():
        n_settle = steps(s.settle_time)
        # lift, then settle; from here on the object must not move in the hand
        slip.start()
        n_lift = steps(s.lift_time)
        path, lifted_pos = lift_path(s, dt, grasp.position)
        object_z0 = bench.object_pose(obj)[0][2]
        forces = []                        # the pads' forces while the lifted object hangs still

        def read_forces(k):
            if k >= n_lift and (k - n_lift) % 5 == 0:
                forces.append(bench.pad_normal_forces())

        run(path[:n_lift], still(n_lift), hold_target, 2)
        run(path[n_lift:], still(len(path) - n_lift), hold_target, 2, after_step=read_forces, first=n_lift)
        grip_force = np.mean(forces, axis=0) if forces else np.zeros(2)
        lifted = bool(bench.contacts_with_pads(obj).all()
                      and bench.object_pose(obj)[0][2] - object_z0 > 0.5 * s.lift_height)
        if not lifted and not record:      # nothing left to learn from this episode: skip the shake
            return episode("dropped", grip_force=grip_force)
        run(*shake_path(s, dt, lifted_pos, quat), hold_target, 3)
        run(np.repeat(lifted_pos[None], n_settle, 0), still(n_settle), hold_target, 4)
        slip.check(4)

        if not lifted or not bench.contacts_with_pads(obj).all():
            outcome = "dropped"
        elif slip.phase is not None:
            outcome = "slipped"
        else:
            outcome = "held"
        return episode(outcome, lifted, grip_force)

    try:
        return lift_and_shake()
    except _SlippedEarly:                     # until_slip: the answer is known, the rest is not simulated
        return episode("slipped", True)


def lift_path(s: EpisodeSettings, dt: float, grasp_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lift's hand positions, one per physics step (up by ``lift_height`` in ``lift_time``,
    then still for ``settle_time``), and the lifted position."""
    n_lift, n_settle = (max(int(round(t / dt)), 1) for t in (s.lift_time, s.settle_time))
    lifted_pos = grasp_pos + [0, 0, s.lift_height]
    return np.concatenate([grasp_pos + np.outer(_smooth(n_lift), [0, 0, s.lift_height]),
                           np.repeat(lifted_pos[None], n_settle, 0)]), lifted_pos


def shake_path(s: EpisodeSettings, dt: float, lifted_pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The shake's hand poses, one per physics step: windowed sinusoids of translation and
    rotation in the hand frame, about the lifted pose."""
    n_shake = max(int(round(s.shake_time / dt)), 1)
    t = np.arange(n_shake) * dt
    window = np.sin(np.pi * t / s.shake_time) ** 2
    w = 2 * np.pi * np.asarray(s.shake_frequency)[:, None] * t
    offsets = (np.asarray(s.shake_translation)[:, None] * np.sin(w) * window).T
    angles = (np.asarray(s.shake_rotation)[:, None] * np.sin(w) * window).T
    pos_path = lifted_pos + offsets @ quat_to_matrix(quat).T
    return pos_path, _quat_multiply(quat, _rotvec_quats(angles))      # rotations about the hand's own axes


class _SlippedEarly(Exception):
    """Raised inside an ``until_slip`` episode the moment the object passes the slip thresholds."""


class _SlipWatch:
    """How far the object has moved in the hand since ``start()`` (the grip closed; the force ramp
    restarts it every shake cycle), and in which phase it first moved further than the slip
    thresholds."""

    def __init__(self, bench: Bench, obj: int, s: EpisodeSettings):
        self.bench, self.obj, self.s = bench, obj, s
        self.reference = None
        self.distance, self.angle, self.phase = 0.0, 0.0, None

    def start(self) -> None:
        self.reference = _relative_pose(self.bench, self.obj)
        self.distance, self.angle, self.phase = 0.0, 0.0, None

    def check(self, phase: int, qpos: np.ndarray | None = None) -> None:
        """Update with the object's pose in the hand now, or at the positions ``qpos``."""
        if self.reference is None:
            return
        p, q = _relative_pose(self.bench, self.obj, qpos)
        moved = p - self.reference[0]
        self.distance = max(self.distance, math.sqrt(moved.dot(moved)))   # np.linalg.norm's own arithmetic
        self.angle = max(self.angle, _angle_between(q, self.reference[1]))
        if self.phase is None and (self.distance > self.s.slip_distance or self.angle > self.s.slip_angle):
            self.phase = PHASES[phase]


def height_sweep(bench: Bench, grasp: WorldGrasp, heights, **kwargs) -> list[EpisodeRecord]:
    """The same grasp executed at each of ``heights`` (z of the grasp point, m)."""
    return [run_grasp(bench, WorldGrasp(grasp.x, grasp.y, float(z), grasp.yaw, grasp.opening), **kwargs)
            for z in heights]


def static_holding_force(bench: Bench, object_index: int) -> float:
    """m g / (2 mu): the grip force (N per finger) at which friction on two pads just carries the
    object's weight. Any grasp that lifts the object needs more."""
    o = bench.scene.objects[object_index].obj
    return float(o.mass * -bench.model.opt.gravity[2] / (2 * o.friction))


def holding_force_bracket(bench: Bench, grasp: WorldGrasp, tolerance: float = 0.02, high: float | None = None,
                          settings: EpisodeSettings | None = None, object_index: int | None = None,
                          high_holds: bool | None = None, resume: np.ndarray | None = None,
                          guess: float | None = None, spread: float = 0.05,
                          loop_noise=None) -> tuple[float, float] | None:
    """Forces (lo, hi) with hi / lo <= 1 + ``tolerance``: the grasp holds the object through the lift
    and the shake without slipping at hi, and does not at lo. ``None`` when even ``high`` (default:
    the gripper's maximum) does not hold it; pass ``high_holds`` when that outcome is known.

    The search starts at the static estimate m g / (2 mu), which cannot hold, doubles until a force
    holds, then bisects in log space. Each try starts from the moment the pads touched (``resume``,
    a ``contact_state``; recorded by the first try when not given), since the approach and the close
    do not depend on the force, and a try that slips ends there: the same answers as full episodes
    at a fraction of the physics.

    With a ``guess`` (e.g. from ``holding_force_ramp``) the search first tries ``guess`` times and
    over ``1 + spread``, widening the step geometrically until the two sides differ, then bisects.

    With ``loop_noise`` (a seed for ``np.random.default_rng``) the forces are set-points of the
    fingertip force loop instead of force limits: each try is the grasp a force-controlled trial
    executes (``run_grasp(force_setpoint=f)``, every try drawing the same FSR noise from that
    seed), judged as the trial is, so the force found is the set-point that trial needs. Those
    tries are whole episodes (the guarded close depends on the set-point), still ended at the slip."""
    if not 0 < tolerance < 1:
        raise SettingsError(f"tolerance is relative, in (0, 1), got {tolerance!r}")
    if loop_noise is not None and resume is not None:
        raise SettingsError("holding_force_bracket: resume is a force-limited close's contact state; "
                            "force-loop tries (loop_noise) run whole episodes")
    hi = bench.config.gripper.max_force if high is None else float(high)
    obj = nearest_object(bench, (grasp.x, grasp.y)) if object_index is None else object_index

    def holds(f):
        nonlocal resume
        if loop_noise is not None:
            r = run_grasp(bench, grasp, force_setpoint=f, rng=np.random.default_rng(loop_noise), settings=settings,
                          record=False, object_index=obj, until_slip=True)
            return r.outcome == "held"
        r = run_grasp(bench, grasp, force=f, settings=settings, record=False, object_index=obj,
                      resume=resume, keep_contact_state=resume is None, until_slip=True)
        if resume is None:
            resume = r.contact_state
        return r.outcome == "held"

    lo = static_holding_force(bench, obj)
    if lo >= hi or not (holds(hi) if high_holds is None else high_holds):
        return None
    if guess is not None and lo < guess < hi:
        factor = 1 + spread
        f = min(guess * factor, hi)
        if holds(f):                       # hi is the guess' upper side: widen downwards until a force fails
            hi, f = f, guess / factor
            while f > lo and holds(f):
                hi, factor = f, factor ** 2
                f = hi / factor
            if f > lo:
                lo = f
                return _bisect(holds, lo, hi, tolerance)
        else:                              # widen upwards until a force holds
            lo = f
            while lo * factor < hi and not holds(lo * factor):
                lo, factor = lo * factor, factor ** 2
            hi = min(lo * factor, hi)
            return _bisect(holds, lo, hi, tolerance)
    if holds(lo):
        # more than friction holds it (e.g. the pads' edges carry it from below): search downwards
        hi, lo = lo, lo / 2
        while holds(lo):
            if lo < 1e-3:
                return 0.0, lo             # held with next to no grip
            hi, lo = lo, lo / 2
    f = 2 * lo
    while f < hi:
        if holds(f):
            hi = f
            break
        lo, f = f, 2 * f
    return _bisect(holds, lo, hi, tolerance)


def _bisect(holds, lo: float, hi: float, tolerance: float) -> tuple[float, float]:
    """Narrow a bracket (lo fails, hi holds) in log space to hi / lo <= 1 + tolerance."""
    while hi / lo > 1 + tolerance:
        mid = float(np.sqrt(lo * hi))
        if holds(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


@dataclass(frozen=True)
class RampMeasurement:
    """What one force-ramp episode measured (``holding_force_ramp``)."""

    force: float                       # the estimate of the minimal holding force, N per finger
    onset_force: float                 # the force limit at the moment the object slipped, N
    start_force: float                 # the secure force it was lifted with, N
    cycles: int                        # shake cycles run (the last one is where it slipped)
    sim_time: float                    # simulated seconds of the episode after the grip closed


def holding_force_ramp(bench: Bench, grasp: WorldGrasp, start_force: float, rate: float = 0.15,
                       settings: EpisodeSettings | None = None, object_index: int | None = None,
                       resume: np.ndarray | None = None, floor: float = 1e-3) -> RampMeasurement | None:
    """The minimal holding force in one episode, as grip-force studies measure it: lift at a secure
    ``start_force``, then repeat the episode's shake while the force limit falls by ``rate`` per
    cycle (geometrically), until the object slips.

    Each shake cycle asks what one episode asks (does it move in the hand by more than the slip
    thresholds during a shake?), at a force that falls within the cycle. The cycle that slips ran
    from f to f / (1 + rate) and the one before it held, so the estimate is the cycle's middle,
    f / sqrt(1 + rate): the force at the slip onset corrected for the ramp rate.

    ``None`` when the object is not lifted or slips at ``start_force`` already (it is not a secure
    force), or when it still holds at ``floor`` (N). ``resume`` is a contact state from ``run_grasp``
    (``keep_contact_state=True``) to start from instead of approaching again."""
    if not 0 < rate < 1:
        raise SettingsError(f"rate is the force's relative fall per shake cycle, in (0, 1), got {rate!r}")
    s = settings or EpisodeSettings()
    g, dt = bench.config.gripper, bench.config.timestep
    m, d = bench.model, bench.data
    obj = nearest_object(bench, (grasp.x, grasp.y)) if object_index is None else object_index
    touch = run_grasp(bench, grasp, force=start_force, object_index=obj, settings=s, record=False,
                      lift=False, resume=resume)
    if touch.outcome != "touched":
        return None
    quat = yaw_quat(grasp.yaw)
    d.ctrl[:2] = -start_force / g.finger_kp          # past closed: the servo saturates at the (falling) limit
    object_z0 = bench.object_pose(obj)[0][2]
    t0 = d.time
    watch = _SlipWatch(bench, obj, s)

    def slipped(phase: int) -> bool:
        watch.check(phase)
        return watch.phase is not None or not bench.contacts_with_pads(obj).all()

    watch.start()
    lift, lifted_pos = lift_path(s, dt, grasp.position)
    for k, pos in enumerate(lift):
        d.mocap_pos[bench.mocap] = pos
        mujoco.mj_step(m, d)
        if k % s.check_every == 0 and slipped(2):
            return None
    if bench.object_pose(obj)[0][2] - object_z0 < 0.5 * s.lift_height:
        return None
    shake_pos, shake_quat = shake_path(s, dt, lifted_pos, quat)
    n = len(shake_pos)
    fall = np.log1p(rate) / n                        # per physics step
    force = float(start_force)
    cycle = 0
    while force > floor:
        cycle += 1
        watch.start()
        for k in range(n):
            force = start_force * np.exp(-fall * ((cycle - 1) * n + k + 1))
            bench.set_force_limit(force)
            d.mocap_pos[bench.mocap] = shake_pos[k]
            d.mocap_quat[bench.mocap] = shake_quat[k]
            mujoco.mj_step(m, d)
            if k % s.check_every == 0 and slipped(3):
                if cycle == 1:
                    return None                  # it slips at the start force: not a secure force
                cycle_start = start_force * np.exp(-fall * (cycle - 1) * n)
                return RampMeasurement(float(cycle_start / np.sqrt(1 + rate)), float(force), float(start_force),
                                       cycle, float(d.time - t0))
    return None


def minimal_holding_force(bench: Bench, grasp: WorldGrasp, tolerance: float = 0.02, high: float | None = None,
                          settings: EpisodeSettings | None = None, object_index: int | None = None,
                          high_holds: bool | None = None, resume: np.ndarray | None = None,
                          loop_noise=None) -> float | None:
    """The smallest finger force limit (N) at which the grasp holds the object through the lift and
    the shake without slipping, to within ``tolerance`` (relative; the value returned holds, and a
    force ``1 + tolerance`` times smaller does not). ``None`` when even ``high`` does not hold it.
    With ``loop_noise``, the smallest set-point of the fingertip force loop that does
    (``holding_force_bracket``)."""
    bracket = holding_force_bracket(bench, grasp, tolerance, high, settings, object_index, high_holds, resume,
                                    loop_noise=loop_noise)
    return None if bracket is None else bracket[1]
