"""The objects of the grasp-height experiments.

The ordinary objects are everyday shapes, several of them round (fruit, lying bottles), where a
grasp near the top squeezes the object out of the fingers. The difficult objects each defeat the
depth heuristic in their own way, so that no one constant correction fixes them all:

- ``thin_plate``, 6-10 mm high: the fingertips must nearly touch the table, below the heuristic's
  safety clearance (it grasps too high);
- ``ball``, a smooth hollow plastic ball 7.6-9 cm across: curved all round, its top is the wrong
  place to grasp; above the equator the pads' edges squeeze it out of the hand (it needs lower, by
  its radius less the grasp depth);
- ``clear_box`` and ``clear_bottle``: clear plastic, which the depth camera reads only in patches
  (``HeightDatasetSettings.transparent_seen``), the rest of their pixels seeing the table;
- ``capped_tin``, a tin under a thin lid that overhangs it: the strip's top is the lid;
- ``bowl``, open, its wall flaring from a flat base to the rim: its top is a thin rim, and the
  flared wall below it slopes away from the pads.

``VAE_OBJECTS`` are other objects again, for the patch VAE, which is trained on scenes of objects
that the height study never uses.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..sim.objects import MATERIALS, Material, SimObject, compound_volume, random_object, with_random_physics
from ..errors import SettingsError

# bumped when a preset changes (2: the ball hollow and 7.6-9 cm across), so that datasets of the
# earlier presets are rebuilt rather than reused or resumed
OBJECTS_VERSION = 2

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
    # hollow (the density of its shell spread over the ball), 7.6-9 cm across: wider than twice the
    # grasp depth, so the heuristic's z_i lies 5-13 mm above the equator
    "ball": (Material("smooth_ball", 350, 0.3, 2e5, (0.85, 0.2, 0.6, 1), ("sphere",), (0.038, 0.045)), "sphere", False),
    "clear_box": (Material("clear_box", 400, 0.45, 2e5, (0.8, 0.9, 0.95, 1), ("box",), (0.025, 0.04)), "box", True),
    "clear_bottle": (Material("clear_bottle", 400, 0.4, 6e4, (0.8, 0.9, 0.95, 1), ("cylinder",), (0.025, 0.035)),
                     "cylinder", True),
    "capped_tin": (Material("capped_tin", 1200, 0.4, 5e5, (0.75, 0.6, 0.3, 1), ("mesh",), (0.02, 0.03)), "mesh", False),
    "bowl": (Material("bowl", 1100, 0.45, 5e5, (0.9, 0.85, 0.8, 1), ("mesh",), (0.035, 0.045)), "mesh", False),
}
# the patch VAE's objects: none of them is in the height study
VAE_OBJECTS: dict[str, tuple[Material, str, bool]] = {
    "toy": (MATERIALS["rubber_toy"], "mesh", False),
    "metal_part": (MATERIALS["metal_part"], "box", False),
    "long_block": (MATERIALS["long_block"], "box", False),
    "tennis_ball": (MATERIALS["tennis_ball"], "sphere", False),
    "standing_bottle": (MATERIALS["plastic_bottle"], "cylinder", False),
    "card": (Material("card", 1200, 0.5, 1e6, (0.9, 0.85, 0.7, 1), ("box",), (0.035, 0.05)), "box", False),
    "clear_cup": (Material("clear_cup", 300, 0.4, 1e5, (0.85, 0.9, 0.95, 1), ("cylinder",), (0.03, 0.04)),
                  "cylinder", True),
    "lidded_box": (Material("lidded_box", 500, 0.5, 2e5, (0.4, 0.3, 0.7, 1), ("mesh",), (0.025, 0.035)), "mesh", False),
}
HEIGHT_OBJECTS = {**TRAINING_OBJECTS, **DIFFICULT_OBJECTS}
ALL_OBJECTS = {**HEIGHT_OBJECTS, **VAE_OBJECTS}
PLATE_THICKNESS = (0.003, 0.005)    # half-heights of the thin plate (m): 6-10 mm high
CARD_THICKNESS = (0.002, 0.004)     # the VAE's thin card
LID = {"half_thickness": (0.002, 0.0035), "overhang": (0.008, 0.012)}   # a capped object's lid (m)


def _box_vertices(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def capped(rng, material: Material) -> SimObject:
    """A box-shaped body under a thin lid that overhangs it on every side, as two convex parts;
    the bounding box is centred on the origin (it rests on its -z face)."""
    r = rng.uniform(*material.size_range)
    body = np.array([r, r * rng.uniform(0.6, 1.0), r * rng.uniform(0.8, 1.3)])      # half-sizes
    lid_half, over = rng.uniform(*LID["half_thickness"]), rng.uniform(*LID["overhang"])
    top = body[2] + lid_half                   # half the object's height
    parts = (_box_vertices([-body[0], -body[1], -top], [body[0], body[1], top - 2 * lid_half]),
             _box_vertices([-body[0] - over, -body[1] - over, top - 2 * lid_half], [body[0] + over, body[1] + over, top]))
    vertices = np.concatenate(parts)
    return with_random_physics(rng, material, "mesh", tuple(np.abs(vertices).max(axis=0)), compound_volume(parts),
                               vertices, parts)


BOWL = {"height": (0.03, 0.045), "base": (0.5, 0.6), "wall": 0.003, "segments": 12}   # a bowl's proportions


def bowl(rng, material: Material) -> SimObject:
    """An open bowl whose wall flares from a flat base to the rim: the base and ``segments``
    wall pieces, each a convex part; the bounding box is centred on the origin."""
    rim = rng.uniform(*material.size_range)
    height, base, wall, n = rng.uniform(*BOWL["height"]), rim * rng.uniform(*BOWL["base"]), BOWL["wall"], BOWL["segments"]
    low, high = -height / 2, height / 2
    angles = np.linspace(0, 2 * np.pi, n + 1)
    ring = lambda r, a, z: [r * np.cos(a), r * np.sin(a), z]                       # noqa: E731
    parts = [np.array([ring(base, a, z) for a in angles[:-1] for z in (low, low + wall)])]
    for a0, a1 in zip(angles[:-1], angles[1:] + 1e-3):     # neighbouring pieces overlap a little: no gaps
        parts.append(np.array([ring(r, a, z) for a in (a0, a1) for r, z in
                               ((base, low), (base - wall, low + wall), (rim, high), (rim - wall, high))]))
    vertices = np.concatenate(parts)
    return with_random_physics(rng, material, "mesh", tuple(np.abs(vertices).max(axis=0)), compound_volume(parts),
                               vertices, parts)


def height_object(rng, name: str) -> SimObject:
    """A random instance of one of ``HEIGHT_OBJECTS`` or ``VAE_OBJECTS``."""
    if name not in ALL_OBJECTS:
        raise SettingsError(f"unknown object {name!r}; the height objects are {sorted(HEIGHT_OBJECTS)} and the "
                            f"VAE's {sorted(VAE_OBJECTS)}")
    material, shape, transparent = ALL_OBJECTS[name]
    if name in ("capped_tin", "lidded_box"):
        obj = capped(rng, material)
    elif name == "bowl":
        obj = bowl(rng, material)
    else:
        obj = random_object(rng, material, shape)
    changes = {"material": name, "transparent": transparent}
    thin = {"thin_plate": PLATE_THICKNESS, "card": CARD_THICKNESS}.get(name)
    if thin:
        half_height = float(rng.uniform(*thin))
        size = (obj.size[0], obj.size[1], half_height)
        changes.update(size=size, com_offset=(0.0, 0.0, 0.0),
                       mass=float(material.density * 8 * size[0] * size[1] * size[2]))
    return replace(obj, **changes)
