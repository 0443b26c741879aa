"""The object library: shapes with physical parameters, and material presets.

An object is a primitive (box, cylinder, sphere, capsule, ellipsoid), a convex mesh or a
compound of convex mesh parts (a mesh from an asset library, ``tvgd.sim.assets``), with a mass, a centre-of-mass offset, friction, contact stiffness and a colour. Sizes follow MuJoCo's
``geom size`` convention (half-sizes, radii).

Friction and stiffness are the object's side of its contact with the gripper pads: the bench
uses the object's friction for pad contacts and puts the pad's own stiffness in series with the
object's (see ``tvgd.sim.bench``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ..errors import SettingsError

SHAPES = ("box", "cylinder", "sphere", "capsule", "ellipsoid", "mesh")


@dataclass(frozen=True)
class Material:
    """Physical parameters shared by the objects of one kind.

    ``stiffness`` is the contact stiffness of the material in N/m: the force per metre of
    indentation at one contact point. It is a property of the material alone, the same for a
    light and a heavy object (soft fruit, 25 kN/m, gives 0.8 mm under 20 N; metal is rigid next
    to the pads).
    """

    name: str
    density: float                  # kg / m^3 of the shape, contents included (full can, milk carton)
    friction: float                 # sliding friction coefficient against the gripper pads
    stiffness: float = 1e6
    rgba: tuple = (0.6, 0.6, 0.6, 1.0)
    shapes: tuple = ("box",)        # shapes this material usually comes in
    size_range: tuple = (0.02, 0.04)  # half-extent range (m) for random objects


# Presets that mirror the objects of the source papers' stability, height and contact experiments.
# The simulated grasp + force dataset and the force-control test draw material families instead
# (``tvgd.sim.families``), whose look shows what they are made of.
MATERIALS: dict[str, Material] = {m.name: m for m in [
    Material("soft_fruit", 850, 0.8, 2.5e4, (0.85, 0.35, 0.15, 1), ("sphere", "ellipsoid"), (0.025, 0.04)),
    Material("egg", 1050, 0.45, 3e5, (0.95, 0.9, 0.8, 1), ("ellipsoid",), (0.02, 0.03)),
    Material("plastic_bottle", 500, 0.4, 6e4, (0.3, 0.6, 0.9, 1), ("cylinder", "capsule"), (0.025, 0.04)),
    Material("pop_top_can", 750, 0.35, 2e5, (0.8, 0.1, 0.1, 1), ("cylinder",), (0.025, 0.035)),
    Material("tennis_ball", 400, 0.9, 3e4, (0.8, 0.9, 0.2, 1), ("sphere",), (0.03, 0.034)),
    Material("rubber_toy", 600, 1.0, 3e4, (0.95, 0.8, 0.1, 1), ("ellipsoid", "capsule", "mesh"), (0.02, 0.035)),
    Material("tetra_pak", 900, 0.5, 1.5e5, (0.9, 0.9, 0.95, 1), ("box",), (0.025, 0.045)),
    Material("metal_part", 2700, 0.3, 1e6, (0.7, 0.72, 0.75, 1), ("box", "cylinder", "mesh"), (0.015, 0.03)),
    Material("printed_part", 600, 0.5, 5e5, (0.2, 0.8, 0.4, 1), ("box", "mesh", "capsule"), (0.02, 0.035)),
    Material("lego_brick", 550, 0.45, 5e5, (0.1, 0.3, 0.85, 1), ("box",), (0.016, 0.032)),
    Material("long_block", 700, 0.5, 3e5, (0.65, 0.45, 0.25, 1), ("box",), (0.02, 0.06)),
]}


@dataclass(frozen=True)
class SimObject:
    """One object: its shape, size and physics."""

    shape: str
    size: tuple                     # MuJoCo geom size (half-sizes / radius, half-length)
    mass: float
    friction: float
    stiffness: float = 1e6          # contact stiffness, N/m (see Material)
    com_offset: tuple = (0.0, 0.0, 0.0)
    rgba: tuple = (0.6, 0.6, 0.6, 1.0)
    material: str = "custom"
    vertices: tuple | None = field(default=None, repr=False)  # convex mesh vertices (N, 3), for shape "mesh"
    transparent: bool = False       # clear plastic or glass: depth cameras see the table through it
    # a non-convex mesh as convex parts (each a tuple of vertices); ``vertices`` then holds them all
    parts: tuple | None = field(default=None, repr=False)
    asset: str = ""                 # the asset library's name of a mesh object

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise SettingsError(f"object shape must be one of {SHAPES}, got {self.shape!r}")
        if self.shape == "mesh" and (self.vertices is None or len(self.vertices) < 4):
            raise SettingsError("a mesh object needs at least 4 vertices")
        if self.parts is not None and (self.shape != "mesh" or any(len(p) < 4 for p in self.parts)):
            raise SettingsError("a compound object is a mesh whose every part has at least 4 vertices")
        if self.mass <= 0 or self.friction <= 0 or self.stiffness <= 0:
            raise SettingsError(f"object mass, friction and stiffness must be positive, got {self.mass}, "
                                f"{self.friction} and {self.stiffness}")

    @property
    def convex_parts(self) -> tuple:
        """The vertex sets of the object's convex collision geoms (one for a convex mesh)."""
        return self.parts if self.parts is not None else (self.vertices,)

    @property
    def half_extents(self) -> np.ndarray:
        """Half-extents of the object's bounding box in its own frame (x, y, z)."""
        return shape_half_extents(self.shape, self.size, self.vertices)


def shape_half_extents(shape: str, size, vertices=None) -> np.ndarray:
    s = np.asarray(size, dtype=float)
    if shape == "box" or shape == "ellipsoid":
        return s[:3]
    if shape == "sphere":
        return np.repeat(s[0], 3)
    if shape == "cylinder":
        return np.array([s[0], s[0], s[1]])
    if shape == "capsule":
        return np.array([s[0], s[0], s[1] + s[0]])
    return np.abs(np.asarray(vertices)).max(axis=0)


def convex_blob_vertices(rng: np.random.Generator, half_extent: float, n: int = 14) -> np.ndarray:
    """Vertices of a random convex shape (MuJoCo keeps their convex hull): an irregular rock or part."""
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = rng.uniform(0.7, 1.0, size=(n, 1)) * half_extent * rng.uniform(0.6, 1.0, size=3)
    v = directions * radii
    return v - v.mean(axis=0)


def _volume(shape: str, size: np.ndarray, vertices=None) -> float:
    if shape == "box":
        return 8 * size[0] * size[1] * size[2]
    if shape == "sphere":
        return 4 / 3 * np.pi * size[0] ** 3
    if shape == "ellipsoid":
        return 4 / 3 * np.pi * size[0] * size[1] * size[2]
    if shape == "cylinder":
        return np.pi * size[0] ** 2 * 2 * size[1]
    if shape == "capsule":
        return np.pi * size[0] ** 2 * 2 * size[1] + 4 / 3 * np.pi * size[0] ** 3
    from scipy.spatial import ConvexHull
    return float(ConvexHull(np.asarray(vertices)).volume)


def compound_volume(parts) -> float:
    """Volume of an object made of convex parts (their hulls' volumes added up)."""
    return float(sum(_volume("mesh", None, p) for p in parts))


def material_named(rng: np.random.Generator, material: str | Material | None) -> Material:
    """A preset's ``Material`` by name, the given one, or (``None``) a random preset."""
    if isinstance(material, Material):
        return material
    if material:
        if material not in MATERIALS:
            raise SettingsError(f"unknown material {material!r}; the presets are {sorted(MATERIALS)}")
        return MATERIALS[material]
    return MATERIALS[rng.choice(sorted(MATERIALS))]


def random_object(rng: np.random.Generator, material: str | Material | None = None,
                  shape: str | None = None) -> SimObject:
    """An object of a random (or the given) material: a preset's name or a ``Material``, with
    randomised size, mass, centre of mass, friction and colour, so that labels do not follow from
    the material name alone."""
    mat = material_named(rng, material)
    shape = shape or str(rng.choice(mat.shapes))
    lo, hi = mat.size_range
    size, vertices = random_geometry(rng, shape, rng.uniform(lo, hi))
    return with_random_physics(rng, mat, shape, size, _volume(shape, np.asarray(size), vertices), vertices)


def random_geometry(rng: np.random.Generator, shape: str, r: float) -> tuple[tuple, np.ndarray | None]:
    """(size, vertices) of a random ``shape`` of half-extent about ``r`` m: its proportions drawn,
    vertices only for a mesh (None otherwise)."""
    vertices = None
    if shape == "box":
        size = (r, r * rng.uniform(0.4, 1.0), r * rng.uniform(0.5, 1.0))
    elif shape == "sphere":
        size = (r,)
    elif shape == "ellipsoid":   # smallest semi-axis vertical: it rests without rolling
        size = tuple(sorted((r, r * rng.uniform(0.6, 1.0), r * rng.uniform(0.5, 0.9)), reverse=True))
    elif shape == "cylinder":
        size = (r * rng.uniform(0.6, 1.0), r * rng.uniform(0.8, 1.6))
    elif shape == "capsule":
        size = (r * rng.uniform(0.4, 0.7), r * rng.uniform(0.6, 1.2))
    else:
        vertices = convex_blob_vertices(rng, r)
        size = tuple(np.abs(vertices).max(axis=0))
    return size, vertices


def with_random_physics(rng: np.random.Generator, mat: Material, shape: str, size, volume: float,
                        vertices=None, parts=None) -> SimObject:
    """An object of this geometry with the material's physics, randomised: mass (from the density
    and ``volume``), centre of mass, friction, stiffness and colour."""
    mass = float(np.clip(mat.density * volume * rng.uniform(0.7, 1.3), 0.01, 1.5))
    com = rng.uniform(-0.25, 0.25, size=3) * shape_half_extents(shape, size, vertices)
    if shape in ("sphere", "ellipsoid"):
        # a round object rolls until its centre of mass is lowest: put it there from the start
        com = np.array([0.0, 0.0, -abs(com[2])])
    com = tuple(float(c) for c in com)
    rgba = tuple(np.clip(np.asarray(mat.rgba[:3]) + rng.normal(0, 0.06, 3), 0, 1)) + (1.0,)
    return SimObject(shape=shape, size=tuple(float(s) for s in size), mass=mass,
                     friction=float(mat.friction * rng.uniform(0.8, 1.2)),
                     stiffness=float(mat.stiffness * rng.uniform(0.8, 1.2)), com_offset=com, rgba=rgba,
                     material=mat.name, vertices=None if vertices is None else tuple(map(tuple, vertices)),
                     parts=None if parts is None else tuple(tuple(map(tuple, p)) for p in parts))
