"""Where a top-down grasp can go on a settled object: its width along any horizontal direction,
and its narrowest horizontal side (the side a parallel gripper closes across), shared by the
datasets of every method."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bench import Bench, quat_to_matrix


def support_width(bench: Bench, i: int, direction: np.ndarray) -> float:
    """Width of object ``i`` along the horizontal unit vector ``direction`` (m)."""
    obj = bench.scene.objects[i].obj
    _, quat = bench.object_pose(i)
    rot = quat_to_matrix(quat)
    d_local = rot.T @ np.array([direction[0], direction[1], 0.0])   # direction in the object frame
    s = np.asarray(obj.size, dtype=float)
    if obj.shape == "sphere":
        return 2 * s[0]
    if obj.shape == "ellipsoid":
        return 2 * float(np.sqrt(np.sum((d_local * s[:3]) ** 2)))
    if obj.shape == "box":
        return 2 * float(np.abs(d_local) @ s[:3])
    if obj.shape == "cylinder":
        return 2 * float(s[0] * np.hypot(d_local[0], d_local[1]) + s[1] * abs(d_local[2]))
    if obj.shape == "capsule":
        return 2 * float(s[0] + s[1] * abs(d_local[2]))
    proj = np.asarray(obj.vertices) @ d_local
    return float(proj.max() - proj.min())


@dataclass(frozen=True)
class NarrowestSide:
    """Object ``i``'s narrowest horizontal side, as the bench has settled it."""

    position: np.ndarray               # (3,) the object's centre, m
    opening: np.ndarray                # (2,) unit vector across the side: the gripper's opening axis
    along: np.ndarray                  # (2,) unit vector along the side
    width: float                       # m, the object's extent along ``opening``
    half_length: float                 # m, half its extent along ``along``

    @property
    def yaw(self) -> float:
        """The opening axis' angle in the world x-y plane (a grasp's yaw)."""
        return float(np.arctan2(self.opening[1], self.opening[0]))


def narrowest_side(bench: Bench, i: int = 0) -> NarrowestSide:
    """Across which of its horizontal axes object ``i`` is narrowest (its axes that lie mostly in
    the table's plane; an upright object's vertical axis is not one)."""
    pos, quat = bench.object_pose(i)
    rot = quat_to_matrix(quat)
    axes = [rot[:2, k] / np.linalg.norm(rot[:2, k]) for k in range(3) if np.linalg.norm(rot[:2, k]) > 0.5]
    widths = [support_width(bench, i, a) for a in axes]
    k = int(np.argmin(widths))
    along = np.array([-axes[k][1], axes[k][0]])
    return NarrowestSide(pos, axes[k], along, float(widths[k]), support_width(bench, i, along) / 2)
