"""Mesh objects from an asset library, converted once into convex parts the bench can simulate.

MuJoCo collides a mesh geom as its convex hull, so a non-convex mesh must be split into convex
parts, one geom each. The default source, ``pybullet_data/random_urdfs`` in the ``pybullet``
wheel (``pip install tvgd[assets]``; 1,000 procedurally generated objects, zlib licence like the
rest of Bullet), is already built of convex pieces: the conversion separates the mesh's connected
components and keeps each one as a part. A component that is not convex (other sources) is
replaced by its hull, and the object is marked ``hull_approximated``; objects with more than
``max_parts`` parts are left out, as too costly to simulate.

    python data_tools/convert_mesh_assets.py out=data/meshes.json            # random_urdfs
    python data_tools/convert_mesh_assets.py source=DIR out=data/meshes.json # any folder of .obj files

The library is one JSON file: each object's parts (vertices in metres, centred on the object's
bounding box), its source file and its licence.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..io.atomic import write_text_atomic
from ..io.errors import DataFormatError
from .objects import Material, SimObject, compound_volume, material_named, with_random_physics

RANDOM_URDFS_LICENCE = "zlib (Bullet Physics SDK, pybullet_data)"


def random_urdfs_folder() -> Path:
    """``pybullet_data/random_urdfs`` of the installed ``pybullet`` wheel."""
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("pybullet_data is not installed: pip install 'tvgd[assets]' (the pybullet wheel ships "
                                "random_urdfs), or give source=DIR, a folder of .obj meshes")
    folder = Path(list(spec.submodule_search_locations)[0]) / "random_urdfs"
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no random_urdfs folder in this pybullet_data")
    return folder


def _urdf_scale(obj_path: Path) -> float | None:
    """The mesh scale of the URDF beside ``obj_path`` that uses it, if there is one."""
    for urdf in obj_path.parent.glob("*.urdf"):
        try:
            for mesh in ET.parse(urdf).iter("mesh"):
                if Path(mesh.get("filename", "")).name == obj_path.name and mesh.get("scale"):
                    return float(mesh.get("scale").split()[0])
        except (ET.ParseError, ValueError) as e:
            raise DataFormatError(urdf, f"cannot read its mesh scale ({e})") from None
    return None


def convert_mesh(path, scale: float | None = None, max_parts: int = 16) -> dict:
    """One mesh file as convex parts: ``{"parts": [vertices, ...], "hull_approximated": bool}``,
    or ``{"skipped": reason}``. ``scale`` (metres per mesh unit) defaults to the scale of a URDF
    beside the file, else 1."""
    import trimesh

    path = Path(path)
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as e:           # trimesh raises many kinds on a bad file
        raise DataFormatError(path, f"not a mesh trimesh can read ({e})") from None
    if len(getattr(mesh, "faces", ())) == 0:
        return {"skipped": "the mesh has no faces"}
    scale = scale if scale is not None else (_urdf_scale(path) or 1.0)
    mesh.apply_scale(scale)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    pieces = [p for p in mesh.split(only_watertight=False) if _hull_volume(p) > 1e-9]
    if not pieces:
        return {"skipped": "no part with a volume"}
    if len(pieces) > max_parts:
        return {"skipped": f"{len(pieces)} parts, more than max_parts={max_parts}"}
    approximated = any(abs(p.volume) < 0.95 * p.convex_hull.volume for p in pieces)
    parts = [np.round(p.convex_hull.vertices, 6).tolist() for p in pieces]
    for k, part in enumerate(parts):          # what the loader would refuse is never written
        why = part_problem(np.asarray(part))
        if why:
            return {"skipped": f"part {k}: {why}"}
    return {"parts": parts, "hull_approximated": bool(approximated), "scale": scale}


def _hull_volume(piece) -> float:
    """Volume of a piece's hull; 0 for a flat or degenerate piece (a stray face or edge)."""
    from scipy.spatial import QhullError
    if len(piece.vertices) < 4:
        return 0.0
    try:
        return float(piece.convex_hull.volume)
    except QhullError:
        return 0.0


def _convert_task(task):
    path, scale, max_parts = task
    return convert_mesh(path, scale, max_parts)


def build_mesh_library(out, source=None, scale: float | None = None, max_parts: int = 16,
                       workers: int | None = None, progress: bool = True) -> Path:
    """Convert every ``.obj`` under ``source`` (default: pybullet's random_urdfs) into the JSON
    library ``out`` (written atomically)."""
    from ..parallel import ordered_map

    source = Path(source) if source else random_urdfs_folder()
    files = sorted(source.rglob("*.obj"))
    if not files:
        raise FileNotFoundError(f"{source}: no .obj meshes under it")
    licence = RANDOM_URDFS_LICENCE if source.name == "random_urdfs" else "as the source's"
    objects, skipped = {}, {}
    results = ordered_map(_convert_task, [(str(f), scale, max_parts) for f in files], workers, desc="convert meshes",
                          unit="mesh", progress=progress)
    for f, r in zip(files, results):
        name = str(f.relative_to(source).with_suffix(""))
        if "skipped" in r:
            skipped[name] = r["skipped"]
        else:
            objects[name] = {**r, "file": str(f.relative_to(source))}
    library = {"format": "tvgd mesh library 1", "source": str(source), "licence": licence, "max_parts": max_parts,
               "objects": objects, "skipped": skipped}
    write_text_atomic(out, json.dumps(library))
    return Path(out)


# what a library part may be before MuJoCo sees it: a part below the floor is flat or a speck
# (Qhull fails on it, MuJoCo crashes on a 1e-30 scale); more parts or vertices than this exhaust
# a scene's arena memory, and MuJoCo then skips the scene
MIN_PART_EXTENT_M = 1e-4          # 0.1 mm: on each axis, and across the part's thinnest direction
MAX_OBJECT_EXTENT_M = 10.0
MAX_PARTS_LIMIT = 64              # the most a library's max_parts may say
MAX_PART_VERTICES = 1024          # a converted part is a hull of tens of vertices; far more costs arena memory


class MeshLibrary(dict):
    """``name -> parts`` (tuples of (n, 3) vertex arrays, metres) of a library's valid objects;
    ``skipped``: ``name -> why`` for each object refused on load."""

    def __init__(self, objects: dict, skipped: dict):
        super().__init__(objects)
        self.skipped = skipped


def _as_vertices(part) -> tuple[np.ndarray | None, str]:
    try:
        v = np.asarray(part, dtype=float)
    except (TypeError, ValueError):
        return None, "not a list of [x, y, z] vertices"
    if v.ndim != 2 or v.shape[1:] != (3,):
        return None, f"not a list of [x, y, z] vertices (shape {v.shape})"
    return v, ""


def part_problem(v: np.ndarray, max_vertices: int = MAX_PART_VERTICES) -> str | None:
    """Why a part's (n, 3) vertices cannot be simulated, or None: finite, 4 to ``max_vertices``
    vertices, an extent above the floor on each axis and across its thinnest direction (twice the
    RMS distance of its vertices from their best plane: 0 for a flat part, however it is tilted)."""
    if not 4 <= len(v) <= max_vertices:
        return f"{len(v)} vertices, expected 4 to {max_vertices}"
    if not np.isfinite(v).all():
        return "a vertex is not finite"
    with np.errstate(over="ignore"):                           # +-1e308: an infinite extent, refused
        extent = np.ptp(v, axis=0)
    if extent.min() < MIN_PART_EXTENT_M or extent.max() > MAX_OBJECT_EXTENT_M:
        return (f"extent {np.round(extent, 6).tolist()} m, expected {MIN_PART_EXTENT_M:g} to "
                f"{MAX_OBJECT_EXTENT_M:g} m on each axis")
    centred = v - v.mean(axis=0)
    thickness = 2.0 * float(np.sqrt(max(np.linalg.eigvalsh(centred.T @ centred / len(v))[0], 0.0)))
    if thickness < MIN_PART_EXTENT_M:
        return f"{thickness:.3g} m thick across its thinnest direction, below {MIN_PART_EXTENT_M:g} (flat)"
    return None


def _clearly_fine(arrays: list[np.ndarray]) -> np.ndarray:
    """Which parts pass ``part_problem``'s geometric tests with a 10% margin, all at once (a
    library holds thousands of parts: one at a time, the checks would cost more than the JSON).
    A part not clearly fine is judged by ``part_problem`` itself."""
    if not arrays:
        return np.zeros(0, bool)
    n = np.array([len(a) for a in arrays])
    start = np.concatenate([[0], np.cumsum(n)[:-1]])
    every = np.concatenate(arrays)
    finite = np.logical_and.reduceat(np.isfinite(every).all(axis=1), start)
    every = np.where(np.isfinite(every), every, 0.0)
    with np.errstate(over="ignore", invalid="ignore"):       # a 1e300 vertex: not fine, judged below
        extent = np.maximum.reduceat(every, start) - np.minimum.reduceat(every, start)
        centred = every - np.repeat(np.add.reduceat(every, start) / n[:, None], n, axis=0)
        scatter = np.add.reduceat(centred[:, :, None] * centred[:, None, :], start) / n[:, None, None]
        scatter = np.where(np.isfinite(scatter), scatter, 0.0)
        thickness = 2.0 * np.sqrt(np.clip(np.linalg.eigvalsh(scatter)[:, 0], 0.0, None))
    floor, ceiling = 1.1 * MIN_PART_EXTENT_M, MAX_OBJECT_EXTENT_M / 1.1
    return (finite & (n >= 4) & (n <= MAX_PART_VERTICES) & (extent.min(axis=1) >= floor)
            & (extent.max(axis=1) <= ceiling) & (thickness >= floor))


def _checked_objects(objects: dict, max_parts: int) -> tuple[dict, dict]:
    """(name -> parts as arrays, name -> why not) over a library's objects."""
    good, skipped, candidates = {}, {}, {}
    for name, entry in objects.items():
        parts = entry.get("parts") if isinstance(entry, dict) else None
        if not isinstance(parts, list) or not parts:
            skipped[name] = "'parts' must be a non-empty list of parts"
        elif len(parts) > max_parts:
            skipped[name] = f"{len(parts)} parts, more than the library's max_parts={max_parts}"
        else:
            arrays = []
            for k, part in enumerate(parts):
                v, why = _as_vertices(part)
                if why:
                    skipped[name] = f"part {k}: {why}"
                    break
                arrays.append(v)
            else:
                candidates[name] = arrays
    flat = [a for arrays in candidates.values() for a in arrays]
    fine = iter(_clearly_fine(flat))
    for name, arrays in candidates.items():
        clear = [next(fine) for _ in arrays]
        whys = [None if ok else part_problem(v) for ok, v in zip(clear, arrays)]
        bad = next(((k, why) for k, why in enumerate(whys) if why), None)
        if bad:
            skipped[name] = f"part {bad[0]}: {bad[1]}"
        elif np.ptp(np.concatenate(arrays), axis=0).max() > MAX_OBJECT_EXTENT_M:
            skipped[name] = f"larger than {MAX_OBJECT_EXTENT_M:g} m"
        else:
            good[name] = tuple(arrays)
    return good, {name: skipped[name] for name in objects if name in skipped}


@functools.lru_cache(maxsize=4)
def load_mesh_library(path) -> MeshLibrary:
    """The library's valid objects, ``name -> parts``, every part checked before MuJoCo sees it
    (``part_problem``); an invalid object is left out by name (``MeshLibrary.skipped``), never
    silently. Cached per process."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: mesh library not found (make it with data_tools/convert_mesh_assets.py)")
    try:
        library = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DataFormatError(path, f"not JSON ({e})") from None
    if not isinstance(library, dict) or library.get("format") != "tvgd mesh library 1":
        raise DataFormatError(path, "not a tvgd mesh library (format 'tvgd mesh library 1')")
    objects = library.get("objects")
    if not isinstance(objects, dict) or not objects:
        raise DataFormatError(path, "field 'objects' must map names to parts, and hold at least one object")
    max_parts = library.get("max_parts", 16)
    if isinstance(max_parts, bool) or not isinstance(max_parts, int) or not 1 <= max_parts <= MAX_PARTS_LIMIT:
        raise DataFormatError(path, f"field 'max_parts' must be an integer from 1 to {MAX_PARTS_LIMIT}, "
                                    f"got {max_parts!r}")
    good, skipped = _checked_objects(objects, max_parts)
    if not good:
        first = next(iter(skipped.items()))
        raise DataFormatError(path, f"none of its {len(skipped)} objects can be simulated (e.g. {first[0]!r}: "
                                    f"{first[1]})")
    return MeshLibrary(good, skipped)


def describe_skipped(path, library: MeshLibrary) -> str | None:
    """One line naming the objects a library load left out (the first few, and how many), or None."""
    if not library.skipped:
        return None
    shown = "; ".join(f"{name}: {why}" for name, why in list(library.skipped.items())[:3])
    more = f" (and {len(library.skipped) - 3} more)" if len(library.skipped) > 3 else ""
    return f"{path}: {len(library.skipped)} of {len(library) + len(library.skipped)} objects left out, " \
           f"not simulable: {shown}{more}"


def random_mesh_object(rng: np.random.Generator, library_path, material: str | Material | None = None,
                       max_width: float = 0.09) -> SimObject:
    """A random object of the library, turned to a random resting side up and scaled by 0.6-1.0
    (smaller if needed, so that its narrowest horizontal side fits the gripper: ``max_width``), with
    the physics of ``material`` (a random preset when None), randomised as for primitives."""
    library = load_mesh_library(str(library_path))
    names = sorted(library)
    name = names[int(rng.integers(len(names)))]
    mat = material_named(rng, material)
    parts, every, size = _resting_mesh(rng, library[name], max_width)
    obj = with_random_physics(rng, mat, "mesh", size, compound_volume(parts), vertices=every, parts=parts)
    return dataclasses.replace(obj, asset=name)


def random_family_mesh_object(rng: np.random.Generator, library_path, family: str, max_width: float = 0.09) -> SimObject:
    """A random object of the library, placed and scaled as ``random_mesh_object`` does, with the
    look and physics of material ``family`` (``tvgd.sim.families``): mass = volume x density."""
    from .families import family_object
    library = load_mesh_library(str(library_path))
    names = sorted(library)
    name = names[int(rng.integers(len(names)))]
    parts, every, size = _resting_mesh(rng, library[name], max_width)
    obj = family_object(rng, family, geometry=("mesh", size, every, parts, compound_volume(parts)))
    return dataclasses.replace(obj, asset=name)


def _resting_mesh(rng: np.random.Generator, mesh_parts, max_width: float):
    """(parts, all vertices, half-extents) of a library mesh turned to a random axis-aligned side
    down and scaled by 0.6-1.0, less where its narrowest horizontal side would not fit ``max_width``."""
    # a random one of the six axis-aligned sides down: the same mesh gives several silhouettes
    axes = [np.eye(3)[list(p)] for p in ((0, 1, 2), (1, 2, 0), (2, 0, 1))][int(rng.integers(3))]
    parts = [p @ axes.T * (1 if rng.random() < 0.5 else -1) for p in mesh_parts]
    every = np.concatenate(parts)
    narrow = float(np.min(np.ptp(every[:, :2], axis=0)))
    factor = min(rng.uniform(0.6, 1.0), max_width / max(narrow, 1e-6))
    parts = [p * factor for p in parts]
    every = np.concatenate(parts)
    return parts, every, tuple(np.abs(every).max(axis=0))
