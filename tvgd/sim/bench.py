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

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from . import mujoco  # noqa: F401  (sets MUJOCO_GL before the first import)
from .objects import SimObject
from ..errors import SettingsError

# Bumped whenever a change to the bench changes what an episode measures, so that datasets and
# caches labelled under older physics are rebuilt rather than reused.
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
class CameraConfig:
    """An RGB-D camera over the table (OpenCV-style pinhole, square pixels, principal point at the
    image centre).

    The optical axis passes through ``target`` on the table top. ``height`` is the camera's height
    above the table; ``tilt`` leans the camera back from straight down (degrees), so that it looks
    across the table towards the direction ``azimuth`` (degrees from world +y, counter-clockwise)
    and the far side of the table is at the image's top; ``roll`` turns the image about the optical
    axis. ``depth_output`` is what a depth pixel holds: ``"z"``, the distance along the optical
    axis (what renderers give), or ``"range"``, the distance from the camera centre (what the
    Cornell depth images made from point clouds hold).
    """

    height: float = 0.75                # above the table top, m
    fovy: float = 30.0                  # vertical field of view, degrees
    image_size: tuple = (336, 336)      # (rows, columns)
    tilt: float = 0.0                   # degrees from looking straight down
    azimuth: float = 0.0
    roll: float = 0.0
    target: tuple = (0.0, 0.0)          # x, y on the table where the optical axis meets it
    depth_output: str = "z"

    def __post_init__(self):
        if len(self.image_size) != 2 or min(self.image_size) < 1:
            raise SettingsError(f"camera image_size must be (rows, cols), got {self.image_size!r}")
        if self.height <= 0 or not 0 < self.fovy < 180:
            raise SettingsError(f"camera height must be positive and fovy in (0, 180) degrees, got {self.height} "
                                f"and {self.fovy}")
        if not 0 <= self.tilt < 80:
            raise SettingsError(f"camera tilt must be in [0, 80) degrees, got {self.tilt}")
        if self.depth_output not in ("z", "range"):
            raise SettingsError(f"camera depth_output must be 'z' or 'range', got {self.depth_output!r}")

    @property
    def top_down(self) -> bool:
        return self.tilt == 0 and self.roll == 0 and self.azimuth == 0 and tuple(self.target) == (0.0, 0.0)

    @property
    def intrinsics(self) -> np.ndarray:
        rows, cols = self.image_size
        f = (rows / 2) / np.tan(np.deg2rad(self.fovy) / 2)
        # pixel centres sit at integer coordinates, so the principal point is (size - 1) / 2
        return np.array([[f, 0, (cols - 1) / 2], [0, f, (rows - 1) / 2], [0, 0, 1]])

    @property
    def camera_to_world(self) -> np.ndarray:
        """4x4 pose of the OpenCV camera frame (x right, y down, z forward) in the world."""
        t, a, r = np.deg2rad([self.tilt, self.azimuth, self.roll])
        # straight down with image up = world +y, leaned back by the tilt about the camera's x axis
        x, y, z = np.array([1.0, 0, 0]), np.array([0, -np.cos(t), -np.sin(t)]), np.array([0, np.sin(t), -np.cos(t)])
        x, y = np.cos(r) * x + np.sin(r) * y, -np.sin(r) * x + np.cos(r) * y     # roll about the optical axis
        turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        out = np.eye(4)
        out[:3, :3] = turn @ np.stack([x, y, z], axis=1)
        target = np.array([*self.target, 0.0])
        out[:3, 3] = target - out[:3, 2] * self.height / np.cos(t)
        return out

    def project(self, points) -> np.ndarray:
        """World points (N, 3) -> pixel coordinates (N, 2) as (column, row)."""
        return self.project_with_depth(points)[0]

    def project_with_depth(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and the z-depth along the optical axis (N,) of world points."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        t = self.camera_to_world
        cam = (p - t[:3, 3]) @ t[:3, :3]
        uv = cam @ self.intrinsics.T
        return uv[:, :2] / uv[:, 2:3], cam[:, 2]

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame rays with unit z through each pixel centre."""
        rows, cols = self.image_size
        k = self.intrinsics
        v, u = np.mgrid[0:rows, 0:cols]
        return np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones((rows, cols))], axis=-1)

    def to_output_depth(self, z_depth: np.ndarray) -> np.ndarray:
        """A rendered z-depth image in this camera's ``depth_output`` convention."""
        if self.depth_output == "z":
            return z_depth
        return (z_depth * np.linalg.norm(self.pixel_rays(), axis=-1)).astype(z_depth.dtype)

    def back_project(self, depth: np.ndarray) -> np.ndarray:
        """World points (H, W, 3) of a z-depth image (metres along the optical axis, as the camera
        renders it), pixel centres at integer coordinates."""
        if depth.shape != tuple(self.image_size):
            raise SettingsError(f"depth image is {depth.shape}, the camera's {tuple(self.image_size)}")
        cam = self.pixel_rays() * depth[..., None]
        t = self.camera_to_world
        return cam @ t[:3, :3].T + t[:3, 3]

    def metres_to_pixels(self, length: float, z: float) -> float:
        """Image length of a horizontal segment of ``length`` metres at height ``z`` under a
        top-down camera (for a tilted camera, project the segment's ends instead)."""
        if not self.top_down:
            raise SettingsError("metres_to_pixels is for a top-down camera; project() the segment's ends")
        return length * self.intrinsics[0, 0] / (self.height - z)

    def mjcf(self) -> str:
        """The MuJoCo ``<camera>`` element of this camera (MuJoCo's camera looks down its -z with
        +y up: OpenCV's frame with y and z flipped)."""
        t = self.camera_to_world
        x_axis, up = t[:3, 0], -t[:3, 1]
        return f'<camera name="top" pos="{_fmt(t[:3, 3])}" xyaxes="{_fmt(x_axis)} {_fmt(up)}" fovy="{self.fovy}"/>'


# Cameras like the real datasets'. The Cornell preset is a Kinect-like 640x480 camera (focal
# length 580 px, the Kinect depth camera's) whose pose was fitted to the table plane of Cornell's
# depth images: 0.71 m above the table, leaning 50 degrees, so the table is about 1.1 m away at the
# image centre, as in those images; its depth pixels are ranges, as Cornell's depth images made
# from the point clouds are. The Jacquard preset is Jacquard's 1024x1024 top-down view from 1.5 m
# (the depth of the table in Jacquard's images); its 26 degree field of view makes objects of
# 10-15 cm span 150-250 pixels, as Jacquard's objects do.
CAMERA_PRESETS = {
    "bench": CameraConfig(),
    "cornell": CameraConfig(height=0.71, fovy=45.0, image_size=(480, 640), tilt=50.0, depth_output="range"),
    "jacquard": CameraConfig(height=1.5, fovy=26.0, image_size=(1024, 1024)),
}


def camera_preset(name: str, **overrides) -> CameraConfig:
    """A preset camera (``bench``, ``cornell`` or ``jacquard``) with some fields changed."""
    if name not in CAMERA_PRESETS:
        raise SettingsError(f"unknown camera preset {name!r}; the presets are {sorted(CAMERA_PRESETS)}")
    return dataclasses.replace(CAMERA_PRESETS[name], **overrides)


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


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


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


def _n_geoms(o: SimObject) -> int:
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
                    for i, p in enumerate(scene.objects) for k in range(_n_geoms(p.obj)) for side in ("left", "right"))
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


class Bench:
    """One compiled scene with its gripper, and the read-outs of its sensors.

    ``reset()`` returns to the settled scene with the hand parked and the fingers open, so that
    every episode of a scene starts from the same state.
    """

    def __init__(self, scene: Scene, config: BenchConfig | None = None):
        self.scene = scene
        self.config = config or BenchConfig()
        spec = mujoco.MjSpec.from_string(bench_xml(scene, self.config))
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
        self._table_geom = m.geom("table").id
        self._light = m.light("key").id
        self._gripper_geoms = np.array([m.geom(n).id for n in ("palm", "left_link", "right_link", "left_pad",
                                                                "right_pad")])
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
            for part in range(_n_geoms(placed.obj)):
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

    def _sensor_block(self, pad: int) -> np.ndarray:
        n = self.grid[0] * self.grid[1]
        adr = self._tactile_adr[pad]
        return self.data.sensordata[adr:adr + 3 * n].reshape(3, n)[:, self._taxel_order[pad]]

    def taxel_depth(self) -> np.ndarray:
        """How deep the object reaches into the pad at each taxel, (2 pads, rows, cols), metres."""
        return np.stack([self._sensor_block(p)[0] for p in range(2)]).reshape(2, *self.grid)

    def slip_speeds(self) -> np.ndarray:
        """Tangential slip speeds per taxel, (2 pads, 2 directions, rows, cols), m/s."""
        return np.stack([self._sensor_block(p)[1:] for p in range(2)]).reshape(2, 2, *self.grid)

    def pad_normal_forces(self) -> np.ndarray:
        """Force pressing on each pad's face (N), as a force sensor behind the pad reads it: the
        net contact force on the pad projected onto the pad's inward normal (a push on the
        fingertip's edge, e.g. from the table, reads nothing)."""
        d = self.data
        hand_x = d.xmat[self.finger_body[0]].reshape(3, 3)[:, 0]
        loads = d.sensordata[self._load_adr[:, None] + np.arange(3)]      # (2, 3), world frame
        # the left pad's face looks along +x, the right pad's along -x; a push on it points outward
        return np.maximum(0.0, loads @ hand_x * np.array([1.0, -1.0]))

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
        centre = d.sensordata[self._load_adr[pad] + 3:self._load_adr[pad] + 6]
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
        return self.data.sensordata[self._touch_adr] > 0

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
