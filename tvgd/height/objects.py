"""The objects of the grasp-height experiments.

The training objects are everyday shapes, several of them round (fruit, lying bottles), where a
grasp near the top squeezes the object out of the fingers. The difficult test objects are kept
out of training, as in the source paper: a flat plate a few millimetres high (the fingertips must
nearly touch the table), a ball (curved all round), and clear plastic objects, which a depth
camera does not see (it reads the table behind them).
"""

from __future__ import annotations

from dataclasses import replace

from ..sim.objects import MATERIALS, Material, SimObject, random_object
from ..errors import SettingsError

# name -> (material, shape, transparent)
TRAINING_OBJECTS: dict[str, tuple[Material, str, bool]] = {
    "carton": (MATERIALS["tetra_pak"], "box", False),
    "brick": (MATERIALS["lego_brick"], "box", False),
    "can": (MATERIALS["pop_top_can"], "cylinder", False),
    "bottle_lying": (MATERIALS["plastic_bottle"], "capsule", False),
    "fruit": (MATERIALS["soft_fruit"], "ellipsoid", False),
    "egg": (MATERIALS["egg"], "ellipsoid", False),
    "part": (MATERIALS["printed_part"], "mesh", False),
}
DIFFICULT_OBJECTS: dict[str, tuple[Material, str, bool]] = {
    "thin_plate": (Material("thin_plate", 2700, 0.5, 1e6, (0.7, 0.72, 0.75, 1), ("box",), (0.03, 0.045)), "box", False),
    "ball": (MATERIALS["tennis_ball"], "sphere", False),
    "clear_box": (Material("clear_box", 400, 0.45, 2e5, (0.8, 0.9, 0.95, 1), ("box",), (0.025, 0.04)), "box", True),
    "clear_bottle": (Material("clear_bottle", 400, 0.4, 6e4, (0.8, 0.9, 0.95, 1), ("cylinder",), (0.025, 0.035)),
                     "cylinder", True),
}
HEIGHT_OBJECTS = {**TRAINING_OBJECTS, **DIFFICULT_OBJECTS}
PLATE_THICKNESS = (0.003, 0.005)    # half-heights of the thin plate (m): 6-10 mm high


def height_object(rng, name: str) -> SimObject:
    """A random instance of one of ``HEIGHT_OBJECTS``."""
    if name not in HEIGHT_OBJECTS:
        raise SettingsError(f"unknown object {name!r}; the height objects are {sorted(HEIGHT_OBJECTS)}")
    material, shape, transparent = HEIGHT_OBJECTS[name]
    obj = random_object(rng, material, shape)
    changes = {"material": name, "transparent": transparent}
    if name == "thin_plate":
        half_height = float(rng.uniform(*PLATE_THICKNESS))
        size = (obj.size[0], obj.size[1], half_height)
        changes.update(size=size, com_offset=(0.0, 0.0, 0.0),
                       mass=float(material.density * 8 * size[0] * size[1] * size[2]))
    return replace(obj, **changes)
