"""Planar grasps as rectangles: the vocabulary of the GG-CNN / GR-ConvNet code bases.

Conventions:
- corners are ``(x, y)`` pixels, shape ``(4, 2)``, in the order the Cornell files list them;
- the first edge ``p0 -> p1`` is the gripper opening, ``p1 -> p2`` the jaw;
- the angle ``phi`` of the opening axis is measured counter-clockwise as seen on the image
  (image y points down, hence the minus sign) and wrapped into ``[-pi/2, pi/2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np
from ..errors import SettingsError


def wrap_angle(phi: np.ndarray | float) -> np.ndarray | float:
    """Wrap a grasp angle into [-pi/2, pi/2): a grasp is symmetric under a half turn."""
    return (np.asarray(phi) + np.pi / 2) % np.pi - np.pi / 2


def angle_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Absolute difference of two grasp angles with wrap-around at +-90 degrees, in [0, pi/2]."""
    d = np.abs(np.asarray(a) - np.asarray(b)) % np.pi
    return np.minimum(d, np.pi - d)


def corners_from_params(center, angle, opening, jaw) -> np.ndarray:
    """Corner arrays ``(..., 4, 2)`` from centres ``(..., 2)``, angles, openings and jaw widths."""
    center = np.asarray(center, dtype=np.float64)
    angle, opening, jaw = (np.asarray(v, dtype=np.float64) for v in (angle, opening, jaw))
    # unit vector along the opening (image y is down) and along the jaw
    u = np.stack([np.cos(angle), -np.sin(angle)], axis=-1)
    v = np.stack([np.sin(angle), np.cos(angle)], axis=-1)
    hu = u * (opening[..., None] / 2)
    hv = v * (jaw[..., None] / 2)
    return np.stack([center - hu - hv, center + hu - hv, center + hu + hv, center - hu + hv], axis=-2)


def _params_from_corners(corners: np.ndarray):
    corners = np.asarray(corners, dtype=np.float64)
    d01 = corners[..., 1, :] - corners[..., 0, :]
    d12 = corners[..., 2, :] - corners[..., 1, :]
    center = corners.mean(axis=-2)
    angle = wrap_angle(np.arctan2(-d01[..., 1], d01[..., 0]))
    return center, angle, np.linalg.norm(d01, axis=-1), np.linalg.norm(d12, axis=-1)


@dataclass(frozen=True)
class Grasp:
    """A grasp: centre ``(x, y)`` in pixels, angle (rad), opening and jaw width in pixels.

    ``quality`` is the network's score at the grasp centre; ``force`` is the optional (left,
    right) fingertip force in newtons.
    """

    center: tuple[float, float]
    angle: float
    opening: float
    jaw: float
    quality: float = 1.0
    force: tuple[float, float] | None = None

    @property
    def corners(self) -> np.ndarray:
        return corners_from_params(self.center, self.angle, self.opening, self.jaw)

    def as_rectangle(self) -> "GraspRectangle":
        return GraspRectangle(self.corners)


class GraspRectangle:
    """One rectangle given by its 4 corners (x, y)."""

    def __init__(self, corners):
        corners = np.asarray(corners, dtype=np.float64)
        if corners.shape != (4, 2):
            raise SettingsError(f"a grasp rectangle needs 4x2 corners, got shape {corners.shape}")
        self.corners = corners

    @property
    def center(self) -> np.ndarray:
        return self.corners.mean(axis=0)

    @property
    def angle(self) -> float:
        return float(_params_from_corners(self.corners)[1])

    @property
    def opening(self) -> float:
        return float(np.linalg.norm(self.corners[1] - self.corners[0]))

    @property
    def jaw(self) -> float:
        return float(np.linalg.norm(self.corners[2] - self.corners[1]))

    def as_grasp(self) -> Grasp:
        c, a, o, j = _params_from_corners(self.corners)
        return Grasp((float(c[0]), float(c[1])), float(a), float(o), float(j))

    def __repr__(self) -> str:
        g = self.as_grasp()
        return (f"GraspRectangle(center=({g.center[0]:.1f}, {g.center[1]:.1f}), "
                f"angle={np.degrees(g.angle):.1f}deg, opening={g.opening:.1f}, jaw={g.jaw:.1f})")


class GraspRectangles:
    """A set of rectangles held as one ``(N, 4, 2)`` array, with optional per-rectangle force labels.

    ``volts`` is ``(N, 2)``: the (left, right) fingertip sensor read-outs of a label file, as
    recorded (NaN where a rectangle has no force label). ``tvgd.tactile.FSRModel`` turns them
    into newtons.
    """

    def __init__(self, corners=None, volts=None):
        corners = np.zeros((0, 4, 2)) if corners is None else np.asarray(corners, dtype=np.float64)
        if corners.ndim != 3 or corners.shape[1:] != (4, 2):
            raise SettingsError(f"rectangles need shape (N, 4, 2), got {corners.shape}")
        if volts is None:
            volts = np.full((len(corners), 2), np.nan)
        volts = np.asarray(volts, dtype=np.float64)
        if volts.shape != (len(corners), 2):
            raise SettingsError(f"volts need shape ({len(corners)}, 2), got {volts.shape}")
        self.corners = corners
        self.volts = volts

    @classmethod
    def from_grasps(cls, grasps: list[Grasp]) -> "GraspRectangles":
        """The grasps' rectangles (geometry only: a grasp's force is newtons, not a label)."""
        if not grasps:
            return cls()
        return cls(np.stack([g.corners for g in grasps]))

    @classmethod
    def from_params(cls, center, angle, opening, jaw, volts=None) -> "GraspRectangles":
        return cls(corners_from_params(center, angle, opening, jaw), volts)

    def __len__(self) -> int:
        return len(self.corners)

    def __iter__(self) -> Iterator[GraspRectangle]:
        return (GraspRectangle(c) for c in self.corners)

    def __getitem__(self, item) -> "GraspRectangles | GraspRectangle":
        if isinstance(item, (int, np.integer)):
            return GraspRectangle(self.corners[item])
        return GraspRectangles(self.corners[item], self.volts[item])

    def __repr__(self) -> str:
        return f"GraspRectangles(n={len(self)}, with_force={int(self.has_force.sum())})"

    @property
    def centers(self) -> np.ndarray:
        return self.corners.mean(axis=1)

    @property
    def angles(self) -> np.ndarray:
        return _params_from_corners(self.corners)[1]

    @property
    def openings(self) -> np.ndarray:
        return _params_from_corners(self.corners)[2]

    @property
    def jaws(self) -> np.ndarray:
        return _params_from_corners(self.corners)[3]

    @property
    def has_force(self) -> np.ndarray:
        return np.isfinite(self.volts).all(axis=1)

    def as_grasps(self, fsr=None) -> list[Grasp]:
        """One ``Grasp`` per rectangle; with an ``FSRModel``, labelled ones carry their force in newtons."""
        c, a, o, j = _params_from_corners(self.corners)
        forces = [None if fsr is None or not np.isfinite(u).all() else tuple(float(f) for f in fsr.volts_to_newtons(u))
                  for u in self.volts]
        return [Grasp((float(ci[0]), float(ci[1])), float(ai), float(oi), float(ji), force=f)
                for ci, ai, oi, ji, f in zip(c, a, o, j, forces)]

    def transformed(self, matrix: np.ndarray) -> "GraspRectangles":
        """Apply a 2x3 affine pixel transform (the one given to ``cv2.warpAffine``)."""
        m = np.asarray(matrix, dtype=np.float64)
        return GraspRectangles(self.corners @ m[:, :2].T + m[:, 2], self.volts.copy())

    def scaled_opening(self, factor: float) -> "GraspRectangles":
        """Same grasps with the opening scaled (``1/3`` gives the centre third drawn in maps)."""
        c, a, o, j = _params_from_corners(self.corners)
        return GraspRectangles(corners_from_params(c, a, o * factor, j), self.volts.copy())
