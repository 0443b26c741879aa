"""The bench's RGB-D camera: its pose over the table, pinhole intrinsics, the MuJoCo ``<camera>``
element written from that pose, and the presets of the datasets it imitates (``bench``,
``cornell``, ``jacquard``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError


def mjcf_numbers(values) -> str:
    """Numbers as an MJCF attribute value."""
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))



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
        return f'<camera name="top" pos="{mjcf_numbers(t[:3, 3])}" xyaxes="{mjcf_numbers(x_axis)} {mjcf_numbers(up)}" fovy="{self.fovy}"/>'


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
