"""The bench: a table, 1-4 objects, a two-finger gripper with tactile pads, and a top-down camera.

The hand is a MuJoCo mocap body (moved kinematically along any trajectory, x y z and any
rotation) welded to a free body that carries the gripper. The two fingers slide on their own
joints, coupled like the fingers of a real parallel gripper (an equality constraint keeps their
half-openings equal, so a grasped object cannot drift along the opening axis), each driven by a
position actuator whose force limit is the grip force of a force-limited close.

Each finger carries a pad: a colliding box, the only part of the finger that touches objects
(the finger link only meets the table), so the whole grip goes through the pad. A force sensor
behind the pad (MuJoCo's ``contact`` sensor, net force projected on the pad normal) is what an
FSR reads. On the pad's face lies a non-colliding surface with MuJoCo's ``<tactile>`` sensor on a
``builtin="plate"`` mesh: one taxel per plate vertex, reporting how deep the object reaches into
the pad and two tangential slip speeds.

Contact stiffness is physical. MuJoCo's soft contacts are specified per unit of effective mass
(a solref time constant gives a penetration r = (1 - d) tau^2 A f for a force f, where A is the
contact's inverse inertia), so the same time constant is ten times softer on a 20 g object than
on a 200 g one. The bench therefore sets each contact's time constant from the stiffness it should
have (N/m) and the inverse inertia MuJoCo itself uses (``body_invweight0``): pad contacts get the
pad's stiffness in series with the object's, table contacts the object's. Equal forces then give
equal indentations, whatever the object weighs.

Hand frame: origin at the grasp point (between the pad centres), +x the opening axis (the left
finger on -x, the right finger on +x), +z up towards the palm. A grasp's yaw is the opening axis'
angle in the world x-y plane, so it equals the grasp angle phi on the top-down image.

A scene is compiled into its own model (1-2 ms); every episode of the scene restarts from the
settled state of that model.
"""


from __future__ import annotations

import threading

import numpy as np

from . import mujoco  # noqa: F401  (sets MUJOCO_GL before the first import)
from mujoco import rollout
from ..errors import SettingsError
from .camera import CAMERA_PRESETS, CameraConfig, camera_preset
from .mjcf import (CONTACT_IMPEDANCE, FINGER_BIT, PARK, PHYSICS_VERSION, SCENE_BIT, TABLE_HALF, TRANSPARENT_GROUP,
                   BenchConfig, GripperConfig, PlacedObject, Scene, n_object_geoms, bench_xml, object_geom_name,
                   quat_to_matrix, yaw_quat)
from .objects import SimObject

# the camera and the MJCF builder live in their own modules; these names stay importable from here
__all__ = ["Bench", "BenchConfig", "CameraConfig", "CAMERA_PRESETS", "camera_preset", "GripperConfig", "PlacedObject",
           "Scene", "SimObject", "bench_xml", "object_geom_name", "quat_to_matrix", "yaw_quat", "PHYSICS_VERSION",
           "TABLE_HALF", "PARK", "CONTACT_IMPEDANCE", "SCENE_BIT", "FINGER_BIT", "TRANSPARENT_GROUP"]

_PAD_FACING = np.array([1.0, -1.0])     # the left pad's face looks along the hand's +x, the right pad's along -x
# what Bench.roll sets before each step: the actuators' set-points and the hand target's pose
_ROLL_CONTROL = (mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS
                 | mujoco.mjtState.mjSTATE_MOCAP_QUAT)
_ROLLERS = threading.local()             # a mujoco rollout object per thread, each run on its calling thread


def _roller() -> rollout.Rollout:
    if not hasattr(_ROLLERS, "roller"):
        _ROLLERS.roller = rollout.Rollout(nthread=0)
    return _ROLLERS.roller


class Bench:
    """One compiled scene with its gripper, and the read-outs of its sensors.

    ``reset()`` returns to the settled scene with the hand parked and the fingers open, so that
    every episode of a scene starts from the same state.
    """

    def __init__(self, scene: Scene, config: BenchConfig | None = None):
        self.scene = scene
        self.config = config or BenchConfig()
        spec = mujoco.MjSpec.from_string(bench_xml(scene, self.config),   # patterned textures: their PNGs
                                         assets=None if scene.appearance is None else scene.appearance.texture_files())
        for mesh in spec.meshes:
            if mesh.name.startswith("obj"):
                mesh.needsdf = self.config.mesh_sdf
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.n_objects = len(scene.objects)
        self.object_body = np.array([m.body(f"obj{i}").id for i in range(self.n_objects)], dtype=int)
        self.object_qpos = np.array([m.jnt_qposadr[m.joint(f"obj{i}_free").id] for i in range(self.n_objects)])
        self.finger_qpos = np.array([m.jnt_qposadr[m.joint(f"{s}_slide").id] for s in ("left", "right")])
        self.finger_dof = np.array([m.jnt_dofadr[m.joint(f"{s}_slide").id] for s in ("left", "right")])
        self.pad_geom = np.array([m.geom(f"{s}_pad").id for s in ("left", "right")])
        self.finger_body = np.array([m.body(f"{s}_finger").id for s in ("left", "right")])
        self.mocap = m.body_mocapid[m.body("hand_target").id]
        self.hand_qpos = m.jnt_qposadr[m.joint("hand_free").id]
        self.hand_dof = m.jnt_dofadr[m.joint("hand_free").id]
        self._tactile_adr = np.array([m.sensor_adr[m.sensor(f"{s}_tactile").id] for s in ("left", "right")])
        self._load_adr = np.array([m.sensor_adr[m.sensor(f"{s}_load").id] for s in ("left", "right")])
        self._touch_adr = m.sensor_adr[m.sensor("hand_touch").id]
        self._taxel_order, self.grid = self._taxel_layout()
        # where in sensordata each value of _tactile_blocks (pad, channel, taxel in image order) and
        # of the pads' load sensors (pad, x y z) is: one gather per read-out
        n = self.grid[0] * self.grid[1]
        self._tactile_index = (self._tactile_adr[:, None, None] + n * np.arange(3)[None, :, None]
                               + self._taxel_order[:, None, :])
        self._load_index = self._load_adr[:, None] + np.arange(3)
        self._table_geom = m.geom("table").id
        self._light = m.light("key").id
        self._gripper_geoms = np.array([m.geom(n).id for n in ("palm", "left_link", "right_link", "left_pad",
                                                                "right_pad")])
        # Sensors are read far less often than the physics steps (a label search reads a few pad
        # forces per episode of ~700 steps), and computing the two tactile plates every step is a
        # quarter of a step's cost. So mj_step leaves them out, and each read-out computes them from
        # the data's last forward pass: the values mj_step would have left, bitwise (tested).
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._set_contact_stiffness()
        self._lay_out()

    def _set_contact_stiffness(self) -> None:
        """Time constants that give every object contact its physical stiffness (see the module
        docstring): r = (1 - d) tau^2 A f = f / K  =>  tau = 1 / sqrt((1 - d) A K)."""
        m, g = self.model, self.config.gripper

        def time_constant(inverse_inertia: float, stiffness: float) -> float:
            # MuJoCo raises time constants below two time steps to that floor, and the contact is
            # then softer than asked. Pad contacts stay above it for every preset (the lightest,
            # stiffest object gets 4.4 ms at the 2 ms step); table contacts of light, stiff
            # objects fall below it, where they sink less than a micrometre all the same.
            return float(1.0 / np.sqrt((1.0 - CONTACT_IMPEDANCE) * inverse_inertia * stiffness))

        for i, placed in enumerate(self.scene.objects):
            k_obj = placed.obj.stiffness
            inv_obj = m.body_invweight0[self.object_body[i], 0]
            k_pad = 1.0 / (1.0 / k_obj + 1.0 / g.pad_stiffness)                  # pad and object in series
            for part in range(n_object_geoms(placed.obj)):
                name = object_geom_name(i, part)
                m.geom_solref[m.geom(name).id] = (time_constant(inv_obj, k_obj), 1.0)   # against the rigid table
                for side, body in zip(("left", "right"), self.finger_body):
                    tau = time_constant(inv_obj + m.body_invweight0[body, 0], k_pad)
                    m.pair_solref[m.pair(f"{side}_{name}").id] = (tau, 1.0)

    def rearrange(self, scene: Scene) -> None:
        """Switch to ``scene`` without recompiling when it holds the same objects (another view of
        an object set): the objects are re-posed, the light and table re-coloured, and the scene
        settled again. Other objects need a new ``Bench``."""
        if tuple(p.obj for p in scene.objects) != tuple(p.obj for p in self.scene.objects):
            raise SettingsError("rearrange() keeps the compiled objects; this scene has other objects")
        if scene.appearance != self.scene.appearance:
            raise SettingsError("rearrange() keeps the compiled look; this scene has another appearance")
        self.scene = scene
        mujoco.mj_resetData(self.model, self.data)
        self._lay_out()

    def _lay_out(self) -> None:
        """Objects at their start poses, the scene's look, hand parked, fingers open; settle."""
        m, d = self.model, self.data
        for i, placed in enumerate(self.scene.objects):
            a = self.object_qpos[i]
            d.qpos[a:a + 3] = placed.start_position()
            d.qpos[a + 3:a + 7] = placed.quat
        light = np.asarray(self.scene.light_dir, dtype=float)
        light /= np.linalg.norm(light)
        m.light_dir[self._light] = light
        m.light_pos[self._light] = -light * 1.2
        m.light_diffuse[self._light] = self.scene.light_diffuse
        # a textured table shows its texture's colours
        m.geom_rgba[self._table_geom] = self.scene.table_rgba if self.scene.appearance is None else (1, 1, 1, 1)
        self.open_fingers()
        self.park_hand()
        mujoco.mj_forward(m, d)
        self._settle()
        self._settled = self.save_state()

    # ---- state ---------------------------------------------------------------------------
    def save_state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, out, spec)
        return out

    def restore_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def reset(self) -> None:
        self.restore_state(self._settled)

    def roll(self, pos_path: np.ndarray, quat_path: np.ndarray, ctrl: float) -> np.ndarray:
        """One physics step per pose of a hand path, the fingers' set-point held at ``ctrl``, run
        by ``mujoco.rollout`` in C: the same steps as setting the hand's target and the ctrl and
        calling ``mj_step`` for each pose, bitwise (tested), without Python between the steps.
        ``data`` is left after the last step, as ``mj_step`` leaves it. Returns the positions
        (qpos) after each step, (steps, nq)."""
        m, d = self.model, self.data
        n = len(pos_path)
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        start = np.empty((1, mujoco.mj_stateSize(m, full)))
        mujoco.mj_getState(m, d, start[0], full)
        control = np.empty((1, n, m.nu + 7 * m.nmocap))   # _ROLL_CONTROL's layout: ctrl, mocap pos, mocap quat
        control[0, :, :m.nu] = d.ctrl
        control[0, :, :2] = ctrl
        pos = np.repeat(d.mocap_pos[None], n, 0)
        quat = np.repeat(d.mocap_quat[None], n, 0)
        pos[:, self.mocap], quat[:, self.mocap] = pos_path, quat_path
        control[0, :, m.nu:m.nu + 3 * m.nmocap] = pos.reshape(n, -1)
        control[0, :, m.nu + 3 * m.nmocap:] = quat.reshape(n, -1)
        states = np.empty((1, n, start.shape[1]))
        # every array in the shape and type rollout wants, so its checks (most of a short call's
        # cost) are skipped; one rollout object per thread, run on that thread
        _roller().rollout([m], [d], start, control, control_spec=_ROLL_CONTROL, skip_checks=True, nstep=n,
                        initial_warmstart=d.qacc_warmstart[None].copy(), state=states,
                        sensordata=np.empty((1, n, m.nsensordata)))
        return states[0, :, 1:1 + m.nq]                    # a full-physics state: time, then qpos

    def _settle(self) -> None:
        mujoco.mj_step(self.model, self.data, nstep=int(round(self.config.settle_time / self.config.timestep)))
        self.data.qvel[:] = 0
        mujoco.mj_forward(self.model, self.data)

    # ---- hand and fingers ----------------------------------------------------------------
    def park_hand(self) -> None:
        self.place_hand(np.array(PARK), np.array([1.0, 0, 0, 0]))

    def set_hand(self, pos, quat) -> None:
        """Move the hand's target; the hand follows it through the weld."""
        self.data.mocap_pos[self.mocap] = pos
        self.data.mocap_quat[self.mocap] = quat

    def place_hand(self, pos, quat) -> None:
        """Put the hand and its target at a pose at once, at rest (only where it touches nothing)."""
        self.set_hand(pos, quat)
        a = self.hand_qpos
        self.data.qpos[a:a + 3] = pos
        self.data.qpos[a + 3:a + 7] = quat
        self.data.qvel[self.hand_dof:self.hand_dof + 6] = 0

    def open_fingers(self, half_opening: float | None = None) -> None:
        """Put both fingers at ``half_opening`` (default fully open) at once, with the servo there."""
        h = self.config.gripper.max_opening / 2 if half_opening is None else half_opening
        self.data.qpos[self.finger_qpos] = h
        self.data.qvel[self.finger_dof] = 0
        self.data.ctrl[:] = h

    def set_force_limit(self, force: float) -> None:
        """Each finger pushes with at most ``force`` newtons."""
        f = float(np.clip(force, 0.0, self.config.gripper.max_force))
        self.model.actuator_forcerange[:] = [-f, f]

    def finger_positions(self) -> np.ndarray:
        """Half-openings of the left and right finger (m)."""
        return self.data.qpos[self.finger_qpos].copy()

    def finger_efforts(self) -> np.ndarray:
        """Motor effort of each finger actuator (N, positive = closing)."""
        return -self.data.actuator_force[:2].copy()

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.hand_qpos
        return self.data.qpos[a:a + 3].copy(), self.data.qpos[a + 3:a + 7].copy()

    # ---- tactile read-outs ---------------------------------------------------------------
    def _sensordata(self) -> np.ndarray:
        """The sensors of the state the last mj_step / mj_forward computed (its positions,
        contacts and constraint forces), computed now: mj_step itself skips them."""
        m, d = self.model, self.data
        flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        m.opt.disableflags &= ~flag
        try:
            mujoco.mj_sensorPos(m, d)
            mujoco.mj_sensorVel(m, d)
            mujoco.mj_sensorAcc(m, d)
        finally:
            m.opt.disableflags |= flag
        return d.sensordata

    def _taxel_layout(self):
        """Order that turns the sensor's vertex list into a (rows, cols) image per pad: row 0 at the
        palm side, column 0 on the hand's -y side (the same order for both pads)."""
        m = self.model
        mesh = m.mesh("pad_plate").id
        start, n = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        rows, cols = self.config.gripper.pad_grid
        if n != rows * cols:
            raise RuntimeError(f"plate mesh has {n} vertices, expected {rows}x{cols}")
        orders = []
        for side in ("left", "right"):
            skin = m.geom(f"{side}_skin").id
            in_finger = m.mesh_vert[start:start + n] @ quat_to_matrix(m.geom_quat[skin]).T
            z, y = np.round(in_finger[:, 2], 7), np.round(in_finger[:, 1], 7)
            orders.append(np.lexsort((y, -z)))
        return np.stack(orders), (rows, cols)

    def _tactile_blocks(self, data: np.ndarray | None = None) -> np.ndarray:
        """Both plates' sensor values, (2 pads, 3 channels, taxels) in image order."""
        return (self._sensordata() if data is None else data)[self._tactile_index]

    def taxel_depth(self) -> np.ndarray:
        """How deep the object reaches into the pad at each taxel, (2 pads, rows, cols), metres."""
        return self._tactile_blocks()[:, 0].reshape(2, *self.grid)

    def slip_speeds(self) -> np.ndarray:
        """Tangential slip speeds per taxel, (2 pads, 2 directions, rows, cols), m/s."""
        return self._tactile_blocks()[:, 1:].reshape(2, 2, *self.grid)

    def pad_normal_forces(self) -> np.ndarray:
        """Force pressing on each pad's face (N), as a force sensor behind the pad reads it: the
        net contact force on the pad projected onto the pad's inward normal (a push on the
        fingertip's edge, e.g. from the table, reads nothing)."""
        return self._normal_forces(self._sensordata())

    def _normal_forces(self, data: np.ndarray) -> np.ndarray:
        hand_x = self.data.xmat[self.finger_body[0]].reshape(3, 3)[:, 0]
        loads = data[self._load_index]                             # (2, 3), world frame
        return np.maximum(0.0, loads @ hand_x * _PAD_FACING)      # a push on a pad's face points outward

    def pad_readouts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``pad_normal_forces()``, ``taxel_depth()`` and ``slip_speeds()`` from one computation
        of the sensors (what a recorded episode samples)."""
        data = self._sensordata()
        blocks = self._tactile_blocks(data)
        return self._normal_forces(data), blocks[:, 0].reshape(2, *self.grid), blocks[:, 1:].reshape(2, 2, *self.grid)

    def fsr_voltages(self, fsr=None) -> np.ndarray:
        """The two fingertip force sensors' read-outs (V), U = k F + b (the TVGD paper's FSR model
        by default)."""
        from ..tactile import FSRModel
        return (fsr or FSRModel()).newtons_to_volts(self.pad_normal_forces())

    def pressure_maps(self, depth: np.ndarray | None = None, forces: np.ndarray | None = None) -> np.ndarray:
        """Pressure per taxel (2, rows, cols) in pascal; each map sums to its pad's normal force
        (times the taxel area). The force is shared out in proportion to each taxel's indentation;
        a contact too light or too small to reach any taxel (a sphere touching between four
        taxels) is shared among the four taxels around its centre of pressure, as the pad's
        elastomer spreads it. Pass ``depth`` and ``forces`` when they are already read."""
        depth = self.taxel_depth() if depth is None else depth
        forces = self.pad_normal_forces() if forces is None else forces
        share = depth.astype(float, copy=True)
        for pad in range(2):
            total = share[pad].sum()
            if total > 0:
                share[pad] /= total
            elif forces[pad] > 0:
                share[pad] = self._centre_of_pressure_weights(pad)
        return share * forces[:, None, None] / self.config.gripper.taxel_area

    def _centre_of_pressure_weights(self, pad: int) -> np.ndarray:
        """Bilinear weights (rows, cols), summing to 1, of the point where the pad's net force acts."""
        d = self.data
        centre = self._sensordata()[self._load_adr[pad] + 3:self._load_adr[pad] + 6]
        body = self.finger_body[pad]
        local = d.xmat[body].reshape(3, 3).T @ (centre - d.xpos[body])      # finger frame: y across, z along
        g, (rows, cols) = self.config.gripper, self.grid
        # row 0 at the palm side (+z), column 0 on the hand's -y side, vertices spanning the pad
        r = np.clip((g.pad_size[0] / 2 - local[2]) / g.pad_size[0] * (rows - 1), 0, rows - 1)
        c = np.clip((local[1] + g.pad_size[1] / 2) / g.pad_size[1] * (cols - 1), 0, cols - 1)
        out = np.zeros((rows, cols))
        r0, c0 = int(min(r, rows - 2)) if rows > 1 else 0, int(min(c, cols - 2)) if cols > 1 else 0
        fr, fc = r - r0, c - c0
        for dr, wr in ((0, 1 - fr), (1, fr)):
            for dc, wc in ((0, 1 - fc), (1, fc)):
                out[min(r0 + dr, rows - 1), min(c0 + dc, cols - 1)] += wr * wc
        return out

    def optical_images(self, size=(240, 320), pressure: np.ndarray | None = None) -> np.ndarray:
        """DIGIT-like RGB images (2, H, W, 3) of both pads (a finer pad grid gives finer images).

        An optical sensor's gel is far softer than the bench's pad skin: it sinks in by the pad's
        pressure times the gel's compliance (``tvgd.tactile.optical.gel_indentation``), so the
        image shows where and how hard the object presses. Pass ``pressure`` when it is read."""
        from ..tactile.optical import gel_indentation, optical_tactile_image
        pressure = self.pressure_maps() if pressure is None else pressure
        return np.stack([optical_tactile_image(gel_indentation(p), size) for p in pressure])

    # ---- objects -------------------------------------------------------------------------
    def object_pose(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        a = self.object_qpos[i]
        return self.data.qpos[a:a + 3].copy(), self.data.qpos[a + 3:a + 7].copy()

    def object_top(self, i: int) -> float:
        """Height of the object's highest point (its bounding box, rotated)."""
        pos, quat = self.object_pose(i)
        return float(pos[2] + (np.abs(quat_to_matrix(quat)) @ self.scene.objects[i].obj.half_extents)[2])

    def gripper_touches(self) -> bool:
        """Whether the gripper touches anything now (one number from a contact sensor)."""
        return self._sensordata()[self._touch_adr] > 0

    def gripper_contacts(self) -> set:
        """Names of what the gripper touches now: "table", "obj0", "obj1", ..."""
        d, m = self.data, self.model
        found = set()
        for k in range(d.ncon):
            g1, g2 = d.contact.geom1[k], d.contact.geom2[k]
            mine1, mine2 = g1 in self._gripper_geoms, g2 in self._gripper_geoms
            if mine1 != mine2:
                found.add(m.geom(int(g2 if mine1 else g1)).name.split("_part")[0])   # a part is its object
        return found

    def contacts_with_pads(self, i: int) -> np.ndarray:
        """Whether object ``i`` touches the left and the right pad (or finger)."""
        out = np.zeros(2, dtype=bool)
        d, m = self.data, self.model
        for k in range(d.ncon):
            c = d.contact[k]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if self.object_body[i] in (b1, b2):
                for p, body in enumerate(self.finger_body):
                    if body in (b1, b2):
                        out[p] = True
        return out
