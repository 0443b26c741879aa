"""Random scenes: 1-4 objects on the table in resting poses, with randomised look."""

from __future__ import annotations

import numpy as np

from .bench import PlacedObject, Scene, quat_to_matrix, yaw_quat
from .objects import SimObject, random_object
from ..errors import SettingsError

WORKSPACE = 0.11     # object centres within +-WORKSPACE m of the table centre (the camera sees +-0.2 m)


def resting_quat(obj: SimObject, yaw: float) -> np.ndarray:
    """An orientation the object rests in: capsules lie on their side, everything else stands on
    its own frame's -z face, turned by ``yaw``."""
    if obj.shape == "capsule":
        return yaw_quat(yaw, roll=np.pi / 2)
    return yaw_quat(yaw)


def footprint_radius(obj: SimObject, quat) -> float:
    """Radius of the circle around the object's rotated bounding box, seen from above."""
    ext = np.abs(quat_to_matrix(quat)) @ obj.half_extents
    return float(np.hypot(ext[0], ext[1]))


def place_objects(rng: np.random.Generator, objects, layouts: int = 50, tries: int = 100) -> tuple[PlacedObject, ...]:
    """Non-overlapping resting poses for all ``objects`` (their footprint circles keep 1.5 cm
    apart). A crowded layout is started again; every object is placed, or a ValueError says why."""
    for _ in range(layouts):
        placed, circles = [], []
        for obj in objects:
            for _ in range(tries):
                quat = resting_quat(obj, rng.uniform(-np.pi, np.pi))
                r = footprint_radius(obj, quat)
                xy = rng.uniform(-WORKSPACE, WORKSPACE, size=2)
                if all(np.linalg.norm(xy - c) > r + rc + 0.015 for c, rc in circles):
                    placed.append(PlacedObject(obj, tuple(float(v) for v in xy), tuple(float(v) for v in quat)))
                    circles.append((xy, r))
                    break
            else:
                break                   # this object found no room: lay the whole table out again
        if len(placed) == len(objects):
            return tuple(placed)
    radii = [round(footprint_radius(o, resting_quat(o, 0.0)), 3) for o in objects]
    raise SettingsError(f"could not place {len(objects)} objects with footprint radii {radii} m "
                        f"apart within +-{WORKSPACE} m of the table centre")


def random_scene(rng: np.random.Generator, objects=None, n_objects: tuple = (1, 4)) -> Scene:
    """A scene of ``objects`` (default: 1-4 random objects of the material presets) in random
    resting poses, under a random light, on a table of random colour."""
    if objects is None:
        objects = [random_object(rng) for _ in range(rng.integers(n_objects[0], n_objects[1] + 1))]
    tilt = rng.uniform(0, 0.5)
    azimuth = rng.uniform(-np.pi, np.pi)
    light = (np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt))
    grey = rng.uniform(0.3, 0.6)
    table = tuple(np.clip(grey + rng.normal(0, 0.05, 3), 0, 1)) + (1.0,)
    return Scene(place_objects(rng, objects), light_dir=tuple(float(v) for v in light),
                 light_diffuse=float(rng.uniform(0.45, 0.8)), table_rgba=tuple(float(v) for v in table))
