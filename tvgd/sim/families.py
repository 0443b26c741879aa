"""Material families: what an object is made of, as the camera sees it and as physics feels it.

A grasp-from-vision dataset can only teach a force where the force follows from what the image
shows. In the world it partly does: a metal part looks metallic, a carton looks like carton, and
a larger object of the same material is heavier. A family ties the two together:

- **a look** that survives look randomisation: a base-colour palette, a texture class (matte,
  speckled, felt, printed, brushed metal, glossy, wood grain) and a specularity, each drawn
  within the family and never across (``FamilyLook.texture``);
- **physics** drawn within ranges taken from handbook values: density (kg/m^3 of the closed
  shape, contents and cavities included), friction against the gripper's rubber pads and
  contact stiffness. Mass = volume x density, so the object's size in the depth image carries
  its mass.

The ranges come from published tables (sources in the README's credits): solid densities of
aluminium 2,700, PLA 1,240, ABS 1,040-1,060, natural rubber 920-1,000 and liquids 1,000-1,040
kg/m^3, scaled by how full a closed object is (a printed part's infill, a brick's hollow, a toy's
foam); the ITF's tennis-ball rules (56.0-59.4 g, 6.54-6.86 cm); friction coefficients of rubber
on metal (0.3-0.5), plastics (0.4-0.6), wood (0.5-0.6), rubber (0.8-1.1) and felt (0.7-1.0).

``FORCE_TEST_OBJECTS`` are the TVGD paper's eight force-control objects, each a family and a
shape; the force experiment draws new instances of them from a seed stream of its own
(``SEED_STREAMS``), which no training scene uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError
from .appearance import Texture
from .objects import SHAPES, SimObject, _volume, compound_volume, random_geometry, shape_half_extents

TEXTURE_CLASSES = ("matte", "speckled", "felt", "printed", "brushed_metal", "glossy", "wood")

# Each simulated grasp dataset and the force-control test draw from their own seed stream (the
# first word of every generator's seed), so a test object is never a training object.
SEED_STREAMS = {"train": 0, "force_test": 1}


@dataclass(frozen=True)
class FamilyLook:
    """How a family looks: base colours (one is drawn per object, then varied by ``spread``), a
    texture class and ranges of MuJoCo's ``specular`` and ``shininess``."""

    palette: tuple                      # base colours (r, g, b) in [0, 1]
    texture: str = "matte"
    specular: tuple = (0.05, 0.15)
    shininess: tuple = (0.1, 0.3)
    spread: float = 0.04                # std of the per-object colour variation
    accents: tuple = ()                 # label colours of a printed surface (a carton's print, a can's metal)

    def __post_init__(self):
        if self.texture not in TEXTURE_CLASSES:
            raise SettingsError(f"texture must be one of {TEXTURE_CLASSES}, got {self.texture!r}")

    def colour(self, rng: np.random.Generator) -> tuple:
        base = np.asarray(self.palette[int(rng.integers(len(self.palette)))], dtype=float)
        return tuple(float(v) for v in np.clip(base + rng.normal(0, self.spread, 3), 0, 1))

    def texture_for(self, rng: np.random.Generator, rgb) -> Texture:
        """A procedural texture of this class around the object's colour ``rgb``."""
        rgb = tuple(float(v) for v in rgb[:3])

        def shade(factor, jitter=0.03):
            return tuple(float(v) for v in np.clip(np.asarray(rgb) * factor + rng.normal(0, jitter, 3), 0, 1))

        spec = dict(specular=float(rng.uniform(*self.specular)), shininess=float(rng.uniform(*self.shininess)))
        kind = self.texture
        if kind == "matte":
            return Texture("flat", rgb, rgb, **spec)
        if kind == "speckled":           # fruit skin, bubble rubber: sparse darker or lighter dots
            return Texture("flat", rgb, rgb, mark="random", random=float(rng.uniform(0.08, 0.2)),
                           markrgb=shade(rng.choice([0.6, 1.3])), **spec)
        if kind == "felt":               # dense fibres a little lighter than the cloth
            return Texture("flat", rgb, rgb, mark="random", random=float(rng.uniform(0.35, 0.5)),
                           markrgb=shade(1.2, 0.02), **spec)
        if kind == "printed":            # a label of an accent colour over part of the surface
            accent = np.asarray(self.accents[int(rng.integers(len(self.accents)))]) if self.accents else rng.uniform(0, 1, 3)
            label = tuple(float(v) for v in np.clip(accent + rng.normal(0, self.spread, 3), 0, 1))
            return Texture("checker", rgb, label, **spec)
        if kind == "brushed_metal":      # a grey gradient with fine streaks
            return Texture("gradient", shade(1.15, 0.02), shade(0.75, 0.02), mark="random",
                           random=float(rng.uniform(0.02, 0.06)), markrgb=shade(1.3, 0.02), **spec)
        if kind == "glossy":
            return Texture("flat", rgb, rgb, **spec)
        return Texture("gradient", rgb, shade(0.7), mark="random", random=float(rng.uniform(0.05, 0.12)),  # wood
                       markrgb=shade(0.55), **spec)


@dataclass(frozen=True)
class MaterialFamily:
    """One material family: its look and the ranges its physics is drawn from."""

    name: str
    density: tuple                      # kg/m^3 of the closed shape, [lo, hi]
    friction: tuple                     # against the gripper pads, [lo, hi]
    stiffness: tuple                    # contact stiffness, N/m, [lo, hi]
    look: FamilyLook
    shapes: tuple = ("box",)
    size_range: tuple = (0.02, 0.04)    # half-extent, m
    elasticity: str = "inelastic"       # elastic, weak elastic or inelastic (the TVGD paper's classes)

    def __post_init__(self):
        ranges = {"density": self.density, "friction": self.friction, "stiffness": self.stiffness,
                  "size_range": self.size_range}
        for key, (lo, hi) in ranges.items():
            if not 0 < lo <= hi:
                raise SettingsError(f"family {self.name}: {key} must be [lo, hi] with 0 < lo <= hi, got {[lo, hi]}")
        if not set(self.shapes) <= set(SHAPES):
            raise SettingsError(f"family {self.name}: shapes must be among {SHAPES}, got {list(self.shapes)}")


FAMILIES: dict[str, MaterialFamily] = {f.name: f for f in [
    # tennis ball: 56-59.4 g in 6.54-6.86 cm (ITF) -> 340-400 kg/m^3; wool felt over rubber
    MaterialFamily("felt", (340, 400), (0.7, 1.0), (2.5e4, 4e4),
                   FamilyLook(((0.80, 0.90, 0.20),), "felt", (0.0, 0.05), (0.05, 0.15), 0.03),
                   ("sphere",), (0.0325, 0.0345), "elastic"),
    # stress toys: a rubber skin over foam
    MaterialFamily("rubber", (200, 400), (0.8, 1.1), (1e4, 2e4),
                   FamilyLook(((0.95, 0.50, 0.65), (0.75, 0.35, 0.80)), "matte", (0.1, 0.25), (0.2, 0.4)),
                   ("ellipsoid", "capsule", "sphere"), (0.025, 0.04), "weak elastic"),
    # bubble rubber: a foamed skin with visible cells
    MaterialFamily("bubble_rubber", (200, 350), (0.8, 1.0), (1e4, 2e4),
                   FamilyLook(((0.98, 0.80, 0.15),), "speckled", (0.05, 0.15), (0.1, 0.3)),
                   ("capsule", "ellipsoid"), (0.02, 0.035), "weak elastic"),
    # PET bottles, part-filled: 0.3-0.7 of the volume of water
    MaterialFamily("thin_plastic", (300, 700), (0.35, 0.45), (5e4, 8e4),
                   FamilyLook(((0.35, 0.65, 0.95), (0.45, 0.85, 0.85)), "glossy", (0.7, 0.9), (0.8, 1.0)),
                   ("cylinder", "capsule"), (0.025, 0.04), "weak elastic"),
    # liquid cartons, full: 1,000-1,040 kg/m^3 of contents, a little head space
    MaterialFamily("carton", (900, 1030), (0.45, 0.55), (1.2e5, 2e5),
                   FamilyLook(((0.93, 0.93, 0.95),), "printed", (0.2, 0.35), (0.3, 0.5), 0.02,
                              ((0.95, 0.55, 0.05), (0.10, 0.45, 0.85), (0.20, 0.65, 0.20))),
                   ("box",), (0.025, 0.045), "inelastic"),
    # machined aluminium (2,700) with holes and pockets
    MaterialFamily("metal", (2200, 2700), (0.3, 0.4), (8e5, 1.2e6),
                   FamilyLook(((0.48, 0.52, 0.58),), "brushed_metal", (0.8, 1.0), (0.8, 1.0), 0.03),
                   ("box", "cylinder", "mesh"), (0.015, 0.03), "inelastic"),
    # FDM-printed PLA (1,240) at 30-55% infill
    MaterialFamily("printed_plastic", (400, 700), (0.45, 0.55), (4e5, 6e5),
                   FamilyLook(((0.15, 0.70, 0.35), (0.10, 0.55, 0.55)), "speckled", (0.15, 0.3), (0.2, 0.4)),
                   ("box", "mesh", "capsule"), (0.02, 0.035), "inelastic"),
    # ABS (1,040-1,060) bricks, hollow underneath: about half full
    MaterialFamily("abs_plastic", (480, 600), (0.4, 0.5), (4e5, 6e5),
                   FamilyLook(((0.08, 0.20, 0.80), (0.05, 0.35, 0.75)), "glossy", (0.6, 0.8), (0.7, 0.9)),
                   ("box",), (0.016, 0.032), "inelastic"),
    # apples, oranges, peaches (they float: 800-950)
    MaterialFamily("fruit", (800, 950), (0.7, 0.9), (2e4, 3e4),
                   FamilyLook(((0.90, 0.45, 0.10), (0.50, 0.75, 0.20)), "speckled", (0.2, 0.4), (0.3, 0.5)),
                   ("sphere", "ellipsoid"), (0.025, 0.04), "elastic"),
    # hens' eggs: 1,030-1,090
    MaterialFamily("eggshell", (1030, 1090), (0.4, 0.5), (2.5e5, 3.5e5),
                   FamilyLook(((0.95, 0.88, 0.70),), "matte", (0.05, 0.15), (0.1, 0.3), 0.02),
                   ("ellipsoid",), (0.02, 0.03), "inelastic"),
    # full drink cans: 370 g in about 390 cm^3
    MaterialFamily("drink_can", (850, 1000), (0.3, 0.4), (1.5e5, 2.5e5),
                   FamilyLook(((0.75, 0.10, 0.20),), "printed", (0.7, 0.9), (0.8, 1.0), 0.03, ((0.82, 0.82, 0.86),)),
                   ("cylinder",), (0.025, 0.035), "inelastic"),
    # pine to oak: 450-750
    MaterialFamily("wood", (450, 750), (0.5, 0.6), (3e5, 4e5),
                   FamilyLook(((0.58, 0.40, 0.22), (0.50, 0.33, 0.18)), "wood", (0.05, 0.15), (0.1, 0.3), 0.03),
                   ("box",), (0.02, 0.06), "inelastic"),
]}

# The TVGD paper's eight force-control objects (its Table 3): family, shape and the property the
# paper gives. The T-shaped metal part is a bar here, since an object is one convex shape.
FORCE_TEST_OBJECTS: dict[str, tuple[str, str, str]] = {
    "tennis_ball": ("felt", "sphere", "wool, elastic"),
    "brain_toy": ("rubber", "ellipsoid", "rubber, weak elastic"),
    "banana_toy": ("bubble_rubber", "capsule", "bubble rubber, weak elastic"),
    "plastic_bottle": ("thin_plastic", "cylinder", "plastic, weak elastic"),
    "tetra_pak": ("carton", "box", "carton, inelastic"),
    "metal_t_part": ("metal", "box", "metal, inelastic"),
    "printed_part": ("printed_plastic", "mesh", "3D-printed plastic"),
    "lego_brick": ("abs_plastic", "box", "ABS plastic"),
}
FORCE_TEST_FAMILIES = tuple(sorted({family for family, _, _ in FORCE_TEST_OBJECTS.values()}))


def family_named(name: str) -> MaterialFamily:
    if name not in FAMILIES:
        raise SettingsError(f"unknown material family {name!r}; the families are {sorted(FAMILIES)}")
    return FAMILIES[name]


def family_object(rng: np.random.Generator, family: str | MaterialFamily, shape: str | None = None,
                  geometry=None) -> SimObject:
    """A new object of ``family``: geometry (random, or ``geometry`` = (shape, size, vertices,
    parts, volume) of a library mesh), density, friction, stiffness and colour drawn within the
    family; mass = volume x density."""
    fam = family if isinstance(family, MaterialFamily) else family_named(family)
    if geometry is None:
        shape = shape or str(rng.choice(fam.shapes))
        size, vertices = random_geometry(rng, shape, rng.uniform(*fam.size_range))
        size = tuple(float(v) for v in size)
        parts, volume = None, _volume(shape, np.asarray(size), vertices)
    else:
        shape, size, vertices, parts, volume = geometry
    density = rng.uniform(*fam.density)
    mass = float(density * volume)
    com = rng.uniform(-0.15, 0.15, size=3) * shape_half_extents(shape, size, vertices)
    if shape in ("sphere", "ellipsoid"):
        # a round object rolls until its centre of mass is lowest: put it there from the start
        com = np.array([0.0, 0.0, -abs(com[2])])
    return SimObject(shape=shape, size=size, mass=mass, friction=float(rng.uniform(*fam.friction)),
                     stiffness=float(rng.uniform(*fam.stiffness)), com_offset=tuple(float(c) for c in com),
                     rgba=(*fam.look.colour(rng), 1.0), material=fam.name,
                     vertices=None if vertices is None else tuple(map(tuple, vertices)),
                     parts=None if parts is None else tuple(tuple(map(tuple, p)) for p in parts))


def long_family_object(rng: np.random.Generator, family: str | MaterialFamily) -> SimObject:
    """A long, low object of ``family`` lying on the table, as most of Cornell's objects are (pens,
    remote controls, tools, bars, a bottle on its side): a box 10-18 cm long, 2.4-6 cm across and
    1.4-4 cm tall, or a capsule 10-19 cm long and 1.6-4 cm thick. A family made of neither shape
    (a tennis ball, a can) keeps its own."""
    fam = family if isinstance(family, MaterialFamily) else family_named(family)
    shapes = [shape for shape in fam.shapes if shape in ("box", "capsule")]
    if not shapes:
        return family_object(rng, fam)
    shape = str(rng.choice(shapes))
    if shape == "box":            # half-extents: length, width, height
        size = (rng.uniform(0.05, 0.09), rng.uniform(0.012, 0.03), rng.uniform(0.007, 0.02))
    else:                         # radius and half-length of the cylinder part; capsules rest on their side
        size = (rng.uniform(0.008, 0.02), rng.uniform(0.04, 0.075))
    size = tuple(float(v) for v in size)
    return family_object(rng, fam, geometry=(shape, size, None, None, float(_volume(shape, np.asarray(size)))))


def object_volume(obj: SimObject) -> float:
    """The closed volume of an object (m^3): its mass comes from it."""
    if obj.parts is not None:
        return compound_volume(obj.parts)
    return float(_volume(obj.shape, np.asarray(obj.size), obj.vertices))


def check_record_names(path, record: dict, field: str = "training_data") -> None:
    """A training record's seed stream and family names are the bench's: its schema
    (``tvgd.io.records``) checks only their form, since these names live here, a layer above the
    file readers. A ``DataFormatError`` naming the file and the field otherwise."""
    from ..io.errors import DataFormatError
    sim = record.get("simulation") or {}
    prefix = f"{field}." if field else ""
    names = [(f"{prefix}simulation.stream", [sim["stream"]], SEED_STREAMS)] if "stream" in sim else []
    names += [(f"{prefix}simulation.{key}", sim.get(key) or [], FAMILIES) for key in ("families", "exclude_families")]
    names.append((f"{prefix}label_force_n.median_by_family",
                  list((record.get("label_force_n") or {}).get("median_by_family") or {}), FAMILIES))
    for where, values, known in names:
        unknown = [v for v in values if v not in known]
        if unknown:
            raise DataFormatError(path, f"{where}: unknown name(s) {unknown[:3]}; the bench knows {sorted(known)}")
