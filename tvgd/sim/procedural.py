"""Procedural objects: household-like shapes by the thousand, each a compound of convex parts.

A grasp network learns where a gripper fits from the variety of shapes it sees. The primitives
(``tvgd.sim.objects``) and a mesh library of a thousand pieces repeat a few silhouettes; the
Jacquard dataset's lesson is that thousands of distinct shapes are what make a simulated grasp
dataset generalise. This module draws them from a seed: extruded convex and non-convex outlines
(L, T, U, zig-zag), boxes, polygonal cylinders standing or lying, flat rings, bent bars, open
trays and cups, and unions of primitives (a handle on a body, a knob on a block).

Every shape is built the way the bench needs it: convex parts (MuJoCo collides each as its hull),
each passing the asset check ``part_problem``, at most 16 of them, z up with a flat bottom so it
rests without rolling, and its bounding box centred at the origin (``PlacedObject`` starts an
object at its z half-extent above the table). Sizes follow the objects of the Cornell grasp
dataset as photographed: mostly long and low, narrow enough across for a parallel gripper.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import SettingsError
from .objects import SimObject, compound_volume, convex_blob_vertices

PROCEDURAL_KINDS = ("convex_extrusion", "nonconvex_extrusion", "box", "cylinder", "torus", "bent", "hollow",
                    "composition")

# Cornell's household objects (pens, remotes, tools, cups, toys) as photographed, in metres:
LENGTH_M = (0.06, 0.20)          # long horizontal side: 6-20 cm
WIDTH_M = (0.015, 0.08)          # narrow horizontal side: 1.5-8 cm, within a 9 cm gripper opening
HEIGHT_M = (0.01, 0.10)          # 1-10 cm, mostly drawn log-uniform: most objects are low
ROUND_M = (0.04, 0.08)           # diameter of round standing things (cans, jars, cups, tape): 4-8 cm
WALL_M = (0.004, 0.007)          # walls of trays and cups: above part_problem's floor with room to spare
MAX_PARTS = 16                   # the mesh library's limit


def _height(rng, footprint: float, top: float = HEIGHT_M[1]) -> float:
    """A log-uniform height, at most 1.5 x the narrow footprint so a standing shape does not topple."""
    high = max(HEIGHT_M[0], min(top, 1.5 * footprint))
    return float(np.exp(rng.uniform(np.log(HEIGHT_M[0]), np.log(high))))


def _footprint(rng, narrow=WIDTH_M) -> tuple[float, float]:
    """(long, narrow) horizontal sides: the narrow one log-uniform, never longer than the long one."""
    width = float(np.exp(rng.uniform(*np.log(narrow))))
    return float(rng.uniform(max(LENGTH_M[0], width), LENGTH_M[1])), width


def _prism(outline, z0: float, z1: float) -> np.ndarray:
    """A convex (n, 2) outline extruded from z0 to z1: (2n, 3) vertices."""
    outline = np.asarray(outline, dtype=float)
    return np.vstack([np.column_stack([outline, np.full(len(outline), z)]) for z in (z0, z1)])


def _box(x0, x1, y0, y1, z0, z1) -> np.ndarray:
    return _prism([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z0, z1)


def _polygon(n: int, radius: float, phase: float = 0.0) -> np.ndarray:
    angles = phase + 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


def _ring(outer: np.ndarray, inner: np.ndarray, z0: float, z1: float) -> list[np.ndarray]:
    """Wall segments between two closed outlines with matching vertices: one quad prism per edge,
    touching but not overlapping."""
    nxt = np.roll(np.arange(len(outer)), -1)
    return [_prism([outer[k], outer[nxt[k]], inner[nxt[k]], inner[k]], z0, z1) for k in range(len(outer))]


def _fit(parts, dims) -> list[np.ndarray]:
    """Parts stretched per axis so their bounding box is ``dims``: an affine map keeps them convex,
    flat-bottomed and touching, so a shape can be built in convenient units and sized last."""
    every = np.concatenate(parts)
    scale = np.asarray(dims) / np.ptp(every, axis=0)
    return [(p - every.min(axis=0)) * scale for p in parts]


# ---- the kinds ---------------------------------------------------------------------------------
def _convex_extrusion(rng):
    length, width = _footprint(rng)
    n = int(rng.integers(5, 10))
    # points on a circle are always in convex position; jittered angles make the polygon irregular
    angles = rng.uniform() + 2 * np.pi * (np.arange(n) + rng.uniform(-0.35, 0.35, n)) / n
    outline = np.column_stack([np.cos(angles), np.sin(angles)])
    return _fit([_prism(outline, 0, 1)], (length, width, _height(rng, width)))


def _nonconvex_extrusion(rng):
    length, width = _footprint(rng, (0.03, WIDTH_M[1]))     # room for a notch across
    h = _height(rng, width, 0.05)
    t = [float(rng.uniform(0.012, 0.45 * width)) for _ in range(3)]    # arm widths
    shape = str(rng.choice(["L", "T", "U", "zigzag"]))
    # the boxes touch face to face and never overlap, so compound_volume is exact
    if shape == "L":
        return [_box(0, length, 0, t[0], 0, h), _box(0, t[1], t[0], width, 0, h)]
    if shape == "T":
        c = rng.uniform(0.3, 0.7) * length
        return [_box(0, length, width - t[0], width, 0, h), _box(c - t[1] / 2, c + t[1] / 2, 0, width - t[0], 0, h)]
    if shape == "U":
        return [_box(0, length, 0, t[0], 0, h), _box(0, t[1], t[0], width, 0, h),
                _box(length - t[2], length, t[0], width, 0, h)]
    # a zig-zag: 3-4 bars along x stepping up and down across, each overlapping its neighbours' y range
    k = int(rng.integers(3, 5))
    bar = width * rng.uniform(0.55, 0.75)
    return [_box(i * length / k, (i + 1) * length / k, *((0, bar) if i % 2 == 0 else (width - bar, width)), 0, h)
            for i in range(k)]


def _box_kind(rng):
    length, width = _footprint(rng)
    return [_box(0, length, 0, width, 0, _height(rng, width))]


def _cylinder(rng):
    n = int(rng.integers(12, 17))
    if rng.random() < 0.5:           # standing: a can, a jar, a roll of tape
        d = float(rng.uniform(*ROUND_M))
        return _fit([_prism(_polygon(n, 1.0), 0, 1)], (d, d, _height(rng, d)))
    # lying along x, an edge's midpoint straight down: a flat facet rests on the table
    d = float(np.exp(rng.uniform(*np.log(WIDTH_M))))
    section = _polygon(n, d / 2, np.pi / n - np.pi / 2)            # (y, z) of the cross-section
    length = float(rng.uniform(max(LENGTH_M[0], d), LENGTH_M[1]))
    part = np.vstack([np.column_stack([np.full(n, x), section]) for x in (0.0, length)])
    return _fit([part], (length, d, d))


def _torus(rng):
    """A flat ring (a bracelet, a roll of tape on its side, a handle loop), round or oval."""
    width = float(rng.uniform(0.045, WIDTH_M[1]))
    length = float(rng.uniform(max(LENGTH_M[0], width), min(1.6 * width, LENGTH_M[1])))
    n = int(rng.integers(8, 13))
    t = float(rng.uniform(0.008, width / 4))                       # radial thickness
    angles = 2 * np.pi * np.arange(n) / n
    ellipse = np.column_stack([np.cos(angles), np.sin(angles)])
    outer, inner = ellipse * (length / 2, width / 2), ellipse * (length / 2 - t, width / 2 - t)
    return _fit(_ring(outer, inner, 0, 1), (length, width, _height(rng, t, 0.03)))


def _bent(rng):
    """A bar bent along an arc (a banana) or at one angle (an elbow, a boomerang), lying flat: one
    quad prism per straight segment, cut square to the bisector at each joint (mitred)."""
    # built with a centreline about 1 long, then scaled: the bar's width is drawn relative to the length
    length, k = float(rng.uniform(*LENGTH_M)), int(rng.integers(3, 7))
    w = float(rng.uniform(max(0.12, 0.012 / length), min(0.25, 0.04 / length)))
    total = np.radians(rng.uniform(40, 120))
    turns = np.full(k - 1, total / (k - 1)) if rng.random() < 0.5 else np.eye(k - 1)[(k - 1) // 2] * total
    heading = np.concatenate([[0.0], np.cumsum(turns)])
    # each segment at least twice what its mitres cut off its inner side, so every quad stays convex
    cut = w / 2 * (np.tan(np.concatenate([[0], turns / 2])) + np.tan(np.concatenate([turns / 2, [0]])))
    seg = np.maximum(rng.uniform(0.7, 1.3, k) / k, 2 * cut)
    points = np.vstack([[0, 0], np.cumsum(seg[:, None] * np.column_stack([np.cos(heading), np.sin(heading)]), 0)])
    normals = np.column_stack([-np.sin(heading), np.cos(heading)])
    # at each point, the half-width along the bisector of the normals of the segments meeting there
    mitre = np.vstack([normals[0], normals[:-1] + normals[1:], normals[-1]])
    mitre *= (w / 2) / np.einsum("ij,ij->i", mitre, np.vstack([normals, normals[-1]]))[:, None]
    chord = points[-1] - points[0]                                  # turn the chord onto x
    c, s = chord / np.linalg.norm(chord)
    rot = np.array([[c, s], [-s, c]])
    left, right = (points + mitre) @ rot.T, (points - mitre) @ rot.T
    parts = [_prism([left[i], left[i + 1], right[i + 1], right[i]], 0, 1) for i in range(k)]
    span = np.ptp(np.concatenate(parts)[:, :2], axis=0)
    scale = min(length / span[0], WIDTH_M[1] / span[1])            # less where the bend is too wide across
    return _fit(parts, (*(span * scale), _height(rng, w * scale, 0.04)))


def _hollow(rng):
    wall, floor = float(rng.uniform(*WALL_M)), float(rng.uniform(*WALL_M))
    if rng.random() < 0.5:           # an open tray: a floor inside four walls, none overlapping
        length, width = _footprint(rng, (0.04, WIDTH_M[1]))
        h = float(rng.uniform(0.015, 0.05))
        x, y = length / 2, width / 2
        return [_box(-x, x, -y, -y + wall, 0, h), _box(-x, x, y - wall, y, 0, h),
                _box(-x, -x + wall, -y + wall, y - wall, 0, h), _box(x - wall, x, -y + wall, y - wall, 0, h),
                _box(-x + wall, x - wall, -y + wall, y - wall, 0, floor)]
    # a cup: a polygonal tube of wall segments around a polygonal floor that fills it
    n = int(rng.integers(8, 13))
    d = float(rng.uniform(0.05, ROUND_M[1]))
    h = float(rng.uniform(0.04, min(HEIGHT_M[1], 1.5 * d)))
    outer = _polygon(n, d / 2)
    inner = outer * (1 - wall / (d / 2 * np.cos(np.pi / n)))      # the wall `wall` thick across its flat
    return _ring(outer, inner, 0, h) + [_prism(inner, 0, floor)]


def _composition(rng):
    """A body on the table with 1-3 primitives on it: a handle out along x on the table (a hammer,
    a pan), a lug out of a side (a mug), a knob or a block on top. Parts overlap a little to join,
    so ``compound_volume`` (hulls added up) overestimates the volume, by 3% typically, under 10%; every
    other kind's parts touch without overlapping."""
    if rng.random() < 0.5:
        lb, wb = float(rng.uniform(0.04, 0.12)), float(rng.uniform(0.02, 0.06))
        body = _box(-lb / 2, lb / 2, -wb / 2, wb / 2, 0, 1)
    else:
        lb = wb = float(rng.uniform(*ROUND_M)) * 0.75
        body = _prism(_polygon(int(rng.integers(12, 17)), lb / 2), 0, 1)
    hb = _height(rng, wb, 0.05)
    body[:, 2] *= hb
    parts = [body]
    for extra in rng.choice(["handle", "side", "knob", "block"], size=int(rng.integers(1, 4)), replace=False):
        span = np.ptp(np.concatenate(parts), axis=0)
        sign = 1 if rng.random() < 0.5 else -1
        if extra == "handle" and span[0] < LENGTH_M[1] - 0.03:     # a bar or a tapering bar, on the table
            reach = rng.uniform(0.03, LENGTH_M[1] - span[0])
            w0, w1 = rng.uniform(0.3, 0.8) * wb, rng.uniform(0.15, 0.8) * wb
            x0 = 0.85 * lb / 2
            outline = [(x0, -w0 / 2), (x0 + reach, -w1 / 2), (x0 + reach, w1 / 2), (x0, w0 / 2)]
            parts.append(_prism(np.multiply(outline, (sign, 1)), 0, rng.uniform(0.3, 1.0) * hb))
        elif extra == "side" and span[1] < WIDTH_M[1] - 0.005:     # a lug out of a side, off the table
            # short enough that the bounding box's centre (where the centre of mass is drawn) stays
            # well over the body: a longer lug would tip the object over
            reach = min(rng.uniform(0.2, 0.5) * wb, WIDTH_M[1] - span[1])
            along, h = rng.uniform(0.2, 0.6) * lb, rng.uniform(0.3, 0.8) * hb
            z0, y0 = rng.uniform(0, hb - h), 0.85 * wb / 2
            parts.append(_box(-along / 2, along / 2, *sorted((sign * y0, sign * (y0 + reach))), z0, z0 + h))
        elif extra == "knob":        # a random convex blob on top, over the body's middle
            blob = convex_blob_vertices(rng, rng.uniform(0.25, 0.4) * min(lb, wb))
            parts.append(blob + (0, 0, hb - blob[:, 2].min() - 0.25 * np.ptp(blob[:, 2])))   # sunk a quarter in
        else:                        # a block on top, within the body's footprint
            a, b = rng.uniform(0.3, 0.7) * lb, rng.uniform(0.3, 0.7) * wb
            parts.append(_box(-a / 2, a / 2, -b / 2, b / 2, hb - 0.002, hb + rng.uniform(0.005, 0.02)))
    return parts


_BUILDERS = {"convex_extrusion": _convex_extrusion, "nonconvex_extrusion": _nonconvex_extrusion, "box": _box_kind,
             "cylinder": _cylinder, "torus": _torus, "bent": _bent, "hollow": _hollow, "composition": _composition}


def _random_kind(rng) -> str:
    return PROCEDURAL_KINDS[int(rng.integers(len(PROCEDURAL_KINDS)))]


def procedural_parts(rng: np.random.Generator, kind: str | None = None) -> list[np.ndarray]:
    """The convex parts, (n, 3) arrays in metres, of a new shape of ``kind`` (None: a random kind):
    z up, the bottom flat at the lowest z, the bounding box centred at the origin."""
    kind = kind or _random_kind(rng)
    if kind not in _BUILDERS:
        raise SettingsError(f"procedural kind must be one of {PROCEDURAL_KINDS}, got {kind!r}")
    parts = [np.asarray(p, dtype=float) for p in _BUILDERS[kind](rng)]
    every = np.concatenate(parts)
    centre = (every.min(axis=0) + every.max(axis=0)) / 2
    return [p - centre for p in parts]


def procedural_family_object(rng: np.random.Generator, family: str, kind: str | None = None,
                             max_width: float = 0.09) -> SimObject:
    """A procedural shape of ``kind`` (None: random) with the look and physics of material
    ``family`` (``tvgd.sim.families``), scaled down where its narrow horizontal side would not fit
    ``max_width``; its ``asset`` is ``procedural:<kind>``."""
    from .families import family_object
    kind = kind or _random_kind(rng)
    parts = procedural_parts(rng, kind)
    every = np.concatenate(parts)
    narrow = float(np.ptp(every[:, :2], axis=0).min())
    if narrow > max_width:
        parts = [p * (max_width / narrow) for p in parts]
        every = np.concatenate(parts)
    size = tuple(float(v) for v in np.abs(every).max(axis=0))
    obj = family_object(rng, family, geometry=("mesh", size, every, parts, compound_volume(parts)))
    return dataclasses.replace(obj, asset=f"procedural:{kind}")
