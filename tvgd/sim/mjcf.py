"""What the bench is made of and the MJCF it is compiled from: the gripper (fingers, pads and
their tactile plates), the placed objects and the scene, the bench's settings, the physical
constants of the contacts, and ``bench_xml``, which writes one scene as a MuJoCo model (see
``tvgd.sim.bench`` for the physics behind the choices)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..errors import SettingsError
from . import mujoco  # noqa: F401  (sets MUJOCO_GL before the first import)
from .camera import CameraConfig, mjcf_numbers as _fmt
from .objects import SimObject

PHYSICS_VERSION = 2
TABLE_HALF = 0.3          # the table top is z = 0, x, y in [-TABLE_HALF, TABLE_HALF]
PARK = (0.0, 1.0, 0.5)    # where the hand waits, out of the camera's view
# Contact impedance d (MuJoCo solimp), constant so that a contact is a linear spring: the
# penetration under a force f is (1 - d) tau^2 A f (see the module docstring).
CONTACT_IMPEDANCE = 0.99
# Collision groups (contype / conaffinity bits): the scene (table, objects, palm) and the fingers.
# Fingers meet the table through the dynamic filter and objects only through explicit pad pairs.
SCENE_BIT, FINGER_BIT = 1, 2
# The visual group of transparent objects: rendered in colour, left out of the depth image.
TRANSPARENT_GROUP = 3


@dataclass(frozen=True)
class GripperConfig:
    """Geometry and drive of the two-finger gripper (metres, newtons)."""

    pad_grid: tuple = (8, 8)            # taxels (rows along the finger, columns across it)
    pad_size: tuple = (0.024, 0.02)     # pad length along the finger, width across it
    pad_thickness: float = 0.004
    pad_stiffness: float = 5e4          # N/m per contact point: an elastomer skin over the force sensor
    finger_length: float = 0.06         # pad centre to palm
    max_opening: float = 0.12
    finger_kp: float = 3000.0           # N/m of the finger position servo
    finger_damping: float = 15.0
    max_force: float = 40.0             # upper force limit of each finger
    close_speed: float = 0.1            # m/s of each finger while it closes towards the object

    def __post_init__(self):
        if len(self.pad_grid) != 2 or min(self.pad_grid) < 1:
            raise SettingsError(f"pad_grid must be (rows, cols) of at least 1 taxel, got {self.pad_grid!r}")
        positive = ("pad_thickness", "pad_stiffness", "max_opening", "max_force", "close_speed")
        if min(self.pad_size) <= 0 or min(getattr(self, k) for k in positive) <= 0:
            raise SettingsError(f"pad_size, {', '.join(positive)} must be positive")

    @property
    def taxel_area(self) -> float:
        return self.pad_size[0] * self.pad_size[1] / (self.pad_grid[0] * self.pad_grid[1])

    @property
    def lowest_grasp_height(self) -> float:
        """The lowest pad-centre height of a grasp (m): the pads' lower edge stays 4 mm above the table."""
        return self.pad_size[0] / 2 + 0.004

    @property
    def widest_grasp_opening(self) -> float:
        """The widest opening a grasp may ask for (m): 12 mm short of the fingers' travel, so they
        still close a little on an object that fills it."""
        return self.max_opening - 0.012


@dataclass(frozen=True)
class PlacedObject:
    """An object and where it starts: x, y on the table and an orientation (w x y z)."""

    obj: SimObject
    xy: tuple
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    drop_height: float = 0.003          # gap between the lowest point and the table at the start

    def start_position(self) -> np.ndarray:
        rot = quat_to_matrix(self.quat)
        lowest = np.abs(rot) @ self.obj.half_extents       # z half-extent of the rotated bounding box
        return np.array([self.xy[0], self.xy[1], lowest[2] + self.drop_height])


@dataclass(frozen=True)
class Scene:
    """Objects on the table plus the look of the scene (light, table colour)."""

    objects: tuple
    light_dir: tuple = (0.0, 0.0, -1.0)
    light_diffuse: float = 0.7
    table_rgba: tuple = (0.45, 0.42, 0.4, 1.0)
    appearance: object = None           # a tvgd.sim.appearance.Appearance (textures, room, lights), or plain


@dataclass(frozen=True)
class BenchConfig:
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    timestep: float = 0.002
    settle_time: float = 0.4
    # The tactile sensor reads mesh objects through an SDF octree, which costs ~100 ms of compile
    # per mesh. Contacts and forces do not need it: turn it off when no taxel maps are read (the
    # pads then show no taxel depth for mesh objects; their forces stay exact, and their pressure
    # maps put each pad's force at its centre of pressure).
    mesh_sdf: bool = True


def quat_to_matrix(quat) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(quat, dtype=float))
    return out.reshape(3, 3)


def yaw_quat(yaw: float, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Quaternion (w x y z) of the rotation yaw about z, then pitch about y, then roll about x."""
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([roll, pitch, yaw]), "XYZ")
    return q


_SOLIMP = f'solimp="{CONTACT_IMPEDANCE} {CONTACT_IMPEDANCE} 0.001"'


@functools.lru_cache(maxsize=16)
def _plate_frame(g: GripperConfig) -> tuple[int, int]:
    """MuJoCo re-frames a mesh to its principal axes. Compile the pad's plate alone to find which
    of its axes is the normal and which runs across the finger (the one with ``cols`` taxels)."""
    rows, cols = g.pad_grid
    m = mujoco.MjModel.from_xml_string(
        f'<mujoco><asset><mesh name="p" builtin="plate" params="{cols} {rows}" '
        f'scale="{g.pad_size[1] / 2} {g.pad_size[0] / 2} 1"/></asset></mujoco>')
    v = m.mesh_vert[: m.mesh_vertnum[0]]
    normal = int(np.argmin(np.ptp(v, axis=0)))
    in_plane = [a for a in range(3) if a != normal]
    distinct = [len(np.unique(np.round(v[:, a], 7))) for a in in_plane]
    across = in_plane[0] if distinct[0] == cols else in_plane[1]
    return normal, across


def _skin_quat(normal: int, across: int, inward: float) -> np.ndarray:
    """Rotation of the skin frame in the finger frame: the plate normal onto +-x (towards the
    object), the across-finger axis onto y, the third axis onto z."""
    cols = np.zeros((3, 3))
    cols[:, normal] = [inward, 0.0, 0.0]
    cols[:, across] = [0.0, 1.0, 0.0]
    third = 3 - normal - across
    cols[:, third] = np.cross(cols[:, (third + 1) % 3], cols[:, (third + 2) % 3])  # keeps det = +1
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, cols.ravel())
    return q


def _finger_xml(side: str, sign: float, g: GripperConfig, skin_quat: np.ndarray) -> str:
    """One finger: sign -1 for the left finger (on -x), +1 for the right finger (on +x). The finger
    frame's origin is the centre of the pad's inner face."""
    pad_len, pad_w = g.pad_size
    pad_t, link_t = g.pad_thickness, 0.008
    link_half_z = (g.finger_length + pad_len / 2) / 2
    link_z = g.finger_length - link_half_z
    finger = f'contype="{FINGER_BIT}" conaffinity="0"'
    return f"""
    <body name="{side}_finger">
      <joint name="{side}_slide" type="slide" axis="{sign} 0 0" range="0 {g.max_opening / 2}"
             damping="{g.finger_damping}" armature="0.01"/>
      <geom name="{side}_link" type="box" pos="{sign * (pad_t + link_t / 2)} 0 {link_z}" {finger}
            size="{link_t / 2} {pad_w / 2 + 0.002} {link_half_z}" mass="0.04" rgba="0.25 0.25 0.28 1"/>
      <geom name="{side}_pad" type="box" pos="{sign * pad_t / 2} 0 0" size="{pad_t / 2} {pad_w / 2} {pad_len / 2}"
            {finger} mass="0.01" friction="0.01 0.001 0.0001" condim="4" rgba="0.1 0.1 0.1 1"/>
      <!-- the taxels lie on the pad's face: any indentation of the pad shows on the map -->
      <geom name="{side}_skin" type="box" pos="0 0 0" quat="{_fmt(skin_quat)}"
            size="0.0001 0.0001 0.0001" contype="0" conaffinity="0" mass="0" group="4" rgba="0 0 0 0"/>
    </body>"""


def _object_xml(i: int, placed: PlacedObject, textured: bool = False) -> tuple[str, str]:
    o = placed.obj
    # solref is a placeholder: Bench sets it from the object's stiffness once its inertia is known;
    # transparent objects go to their own visual group, which the depth image leaves out
    rgba = (*o.rgba[:3], min(o.rgba[3], 0.35)) if o.transparent else o.rgba
    group = f' group="{TRANSPARENT_GROUP}"' if o.transparent else ""
    look = f'material="obj{i}_mat"' if textured else f'rgba="{_fmt(rgba)}"'
    common = (f'friction="{o.friction:.4g} {0.01 * o.friction:.4g} 0.0001" condim="4" '
              f'contype="{SCENE_BIT}" conaffinity="{SCENE_BIT}" {_SOLIMP} {look}{group}')
    asset = ""
    if o.shape == "mesh":
        # one convex geom per part; the first is named obj{i}, the others obj{i}_part{k}
        names = [object_geom_name(i, k) for k in range(len(o.convex_parts))]
        asset = "".join(f'<mesh name="{n}_mesh" vertex="{_fmt(v)}"/>' for n, v in zip(names, o.convex_parts))
        geom = "".join(f'<geom name="{n}" type="mesh" mesh="{n}_mesh" {common}/>' for n in names)
    else:
        geom = f'<geom name="obj{i}" type="{o.shape}" size="{_fmt(o.size)}" {common}/>'
    # an explicit inertial element puts the centre of mass where the object says
    inertia = _inertia_xml(o)
    body = f"""
    <body name="obj{i}" pos="{_fmt(placed.start_position())}" quat="{_fmt(placed.quat)}">
      <freejoint name="obj{i}_free"/>
      {inertia}
      {geom}
    </body>"""
    return asset, body


def object_geom_name(i: int, part: int = 0) -> str:
    return f"obj{i}" if part == 0 else f"obj{i}_part{part}"


def _inertia_xml(o: SimObject) -> str:
    h = o.half_extents
    # solid-box inertia of the bounding box: close enough for the hold / drop outcome
    diag = o.mass / 3 * np.array([h[1] ** 2 + h[2] ** 2, h[0] ** 2 + h[2] ** 2, h[0] ** 2 + h[1] ** 2])
    return f'<inertial pos="{_fmt(o.com_offset)}" mass="{o.mass:.6g}" diaginertia="{_fmt(diag)}"/>'


def n_object_geoms(o: SimObject) -> int:
    return len(o.convex_parts) if o.shape == "mesh" else 1


def bench_xml(scene: Scene, config: BenchConfig) -> str:
    """The MJCF text of one scene."""
    g, cam = config.gripper, config.camera
    normal, across = _plate_frame(g)
    rows, cols = cam.image_size
    look = scene.appearance
    assets, bodies = [], []
    for i, placed in enumerate(scene.objects):
        a, b = _object_xml(i, placed, textured=look is not None and look.objects[i] is not None)
        assets.append(a)
        bodies.append(b)
    # the look: textures, the room around the table, distractors, more lights (all visual only)
    look_assets, look_world = look.mjcf(np.deg2rad(cam.azimuth)) if look is not None else ("", "")
    table_half = TABLE_HALF if look is None else look.table_half
    table_look = ' material="table_mat"' if look is not None else ""
    shadows = 2048 if look is not None and look.shadows else 0
    palm_z = g.finger_length + 0.01
    plate = (f'<mesh name="pad_plate" builtin="plate" params="{g.pad_grid[1]} {g.pad_grid[0]}" '
             f'scale="{g.pad_size[1] / 2} {g.pad_size[0] / 2} 1"/>')
    fingers = "".join(_finger_xml(side, sign, g, _skin_quat(normal, across, -sign))
                      for side, sign in (("left", -1.0), ("right", 1.0)))
    # the pads touch objects through explicit pairs only, with the object's friction (solref set by Bench)
    pairs = "".join(f'<pair name="{side}_{object_geom_name(i, k)}" geom1="{side}_pad" geom2="{object_geom_name(i, k)}" '
                    f'condim="4" {_SOLIMP} friction="{_fmt([p.obj.friction] * 2 + [0.01 * p.obj.friction, 1e-4, 1e-4])}"/>'
                    for i, p in enumerate(scene.objects) for k in range(n_object_geoms(p.obj)) for side in ("left", "right"))
    return f"""
<mujoco model="tvgd_bench">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{config.timestep}" cone="elliptic" impratio="10" integrator="implicitfast"/>
  <visual>
    <quality offsamples="0" shadowsize="{shadows}"/>
    <headlight ambient="0.15 0.15 0.15" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
    <global offwidth="{max(cols, 64)}" offheight="{max(rows, 64)}"/>
    <map znear="0.01" zfar="10"/>
  </visual>
  <statistic extent="1" center="0 0 0"/>
  <asset>
    {plate}
    {''.join(assets)}
    {look_assets}
  </asset>
  <worldbody>
    <!-- the light's direction and colour and the table's colour are the scene's, set by Bench -->
    <light name="key" pos="0 0 1.2" dir="0 0 -1" directional="true" ambient="0.1 0.1 0.1"/>
    <geom name="table" type="box" pos="0 0 -0.01" size="{table_half} {table_half} 0.01" {_SOLIMP}{table_look}
          contype="{SCENE_BIT}" conaffinity="{SCENE_BIT | FINGER_BIT}" friction="0.5 0.005 0.0005" condim="6"/>  <!-- rolling friction: round objects come to rest -->
    {cam.mjcf()}
    {look_world}
    {''.join(bodies)}
    <body name="hand_target" mocap="true" pos="{_fmt(PARK)}"/>
    <body name="hand" pos="{_fmt(PARK)}" gravcomp="1">
      <freejoint name="hand_free"/>
      <geom name="palm" type="box" pos="0 0 {palm_z}" size="{g.max_opening / 2 + 0.015} 0.02 0.01" mass="0.4"
            contype="{SCENE_BIT}" conaffinity="0" rgba="0.3 0.3 0.35 1"/>
      {fingers}
    </body>
  </worldbody>
  <contact>
    {pairs}
  </contact>
  <equality>
    <!-- the hand follows the mocap target through a stiff weld, so it moves with real velocities
         (a teleported mocap body has none, and friction would not act on the object) -->
    <weld body1="hand_target" body2="hand" solref="0.004 1"/>
    <!-- a parallel gripper: both fingers always open equally -->
    <joint joint1="left_slide" joint2="right_slide" polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>
  <actuator>
    <!-- set-points below 0 (past closed) let a force-limited close saturate at its limit -->
    <position name="left" joint="left_slide" kp="{g.finger_kp}" ctrlrange="{-g.max_force / g.finger_kp} {g.max_opening / 2}"
              forcerange="{-g.max_force} {g.max_force}"/>
    <position name="right" joint="right_slide" kp="{g.finger_kp}" ctrlrange="{-g.max_force / g.finger_kp} {g.max_opening / 2}"
              forcerange="{-g.max_force} {g.max_force}"/>
  </actuator>
  <sensor>
    <tactile name="left_tactile" geom="left_skin" mesh="pad_plate"/>
    <tactile name="right_tactile" geom="right_skin" mesh="pad_plate"/>
    <!-- the net contact force on each pad and where it acts (world frame): the force sensor behind the pad -->
    <contact name="left_load" geom1="left_pad" data="force pos" reduce="netforce"/>
    <contact name="right_load" geom1="right_pad" data="force pos" reduce="netforce"/>
    <!-- how many contacts the gripper has with anything: a collision test that costs nothing -->
    <contact name="hand_touch" subtree1="hand" data="found" num="1"/>
  </sensor>
</mujoco>"""
