"""A cheap grasp label: is a top-down parallel-jaw grasp antipodal and clear of everything?

A grasp-only dataset (no force labels) does not need a physics episode per candidate. The rule
here casts rays in the settled scene, as grasp samplers do (antipodal sampling: Dex-Net, GPD):

1. contacts: each flat pad, closing from its start position (the grasp's opening apart), first
   touches the nearest surface within its face (found by rays from a lattice over the face);
   both must be the grasped object's, and leave something to squeeze;
2. antipodal: at both contacts the surface normal lies within the friction cone of the closing
   direction (the angle between them at most atan(friction) x ``cone_share``);
3. clear approach: the fingers come straight down to the grasp's height, so nothing under
   either finger's footprint may stand above the pad's lower edge, and nothing between them above
   the palm.

It knows nothing of mass, torque about the contacts or the shake; ``GraspLabelRule`` runs the
physics lift on a share of the candidates and the dataset summary says how often the two agree.
"""

from __future__ import annotations

import numpy as np

from . import mujoco
from .bench import Bench
from .episodes import WorldGrasp
from .mjcf import TRANSPARENT_GROUP

# ray casts see the colliding geoms only: objects (group 0, clear ones group 3) and the table;
# the looks' visual geoms (group 1) are not there for the gripper
_COLLIDING_GROUPS = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
_COLLIDING_GROUPS[TRANSPARENT_GROUP] = 1
CLEARANCE = 0.002          # m kept between a finger's lower edge and what is under it on the way down


def _ray(bench: Bench, start, direction):
    """(distance or -1, geom id, normal) of the first colliding surface along a ray."""
    geom = np.zeros(1, dtype=np.int32)
    normal = np.zeros(3)
    d = mujoco.mj_ray(bench.model, bench.data, np.asarray(start, float), np.asarray(direction, float),
                      _COLLIDING_GROUPS, 1, -1, geom, normal)
    return d, int(geom[0]), normal


def antipodal_check(bench: Bench, grasp: WorldGrasp, object_index: int, cone_share: float = 1.0,
                    grid: int = 5) -> str:
    """Why the grasp fails the rule (``"miss"``, ``"other_object"``, ``"too_wide"``, ``"slides"``,
    ``"finger_blocked"`` or ``"palm_blocked"``), or ``"antipodal"`` when it passes. The bench
    must be in its settled state (``bench.reset()``).

    Each pad is flat: closing, it first touches what lies nearest to it within its face. So rays
    from a ``grid`` x ``grid`` lattice over each pad's face (its height along the finger and its
    width) go towards the other pad; the nearest hit is that pad's contact, and its surface normal
    is the one the friction cone is tested on."""
    g = bench.config.gripper
    body = bench.object_body[object_index]
    closing = np.array([np.cos(grasp.yaw), np.sin(grasp.yaw), 0.0])
    jaw = np.array([-closing[1], closing[0], 0.0])
    centre = grasp.position
    half = grasp.opening / 2
    if half * 2 > g.widest_grasp_opening + 1e-9:
        return "too_wide"
    lattice = [(0.45 * a * g.pad_size[0], 0.45 * b * g.pad_size[1])
               for a in np.linspace(-1, 1, grid) for b in np.linspace(-1, 1, grid)]
    contacts = []
    for side in (-1, 1):                                 # the left pad closes along +closing, the right along -closing
        nearest = (np.inf, None, None)
        for up, across in lattice:
            start = centre + side * half * closing + up * np.array([0, 0, 1.0]) + across * jaw
            d, geom, normal = _ray(bench, start, -side * closing)
            if 0 <= d < nearest[0] and d <= grasp.opening:
                nearest = (d, geom, normal)
        if nearest[1] is None:
            return "miss"
        if bench.model.geom_bodyid[nearest[1]] != body:
            return "other_object"                        # the pad would close on something else first
        contacts.append(nearest)
    if contacts[0][0] + contacts[1][0] >= grasp.opening:  # the pads would pass each other
        return "miss"
    normals = (contacts[0][2], contacts[1][2])
    friction = bench.scene.objects[object_index].obj.friction
    cone = np.arctan(friction) * cone_share
    # the surface facing the left finger points back at it (-closing), the right one's along +closing
    for normal, facing in ((normals[0], -closing), (normals[1], closing)):
        if np.arccos(np.clip(normal @ facing, -1, 1)) > cone:
            return "slides"
    pad_bottom = grasp.z - g.pad_size[0] / 2
    for side in (-1, 1):                                  # each finger's footprint, outside its pad
        for along in (-0.45, 0.0, 0.45):
            for out in (0.0, g.pad_thickness):
                xy = centre + side * (half + out) * closing + along * g.pad_size[1] * jaw
                if _height_below(bench, xy) > pad_bottom - CLEARANCE:
                    return "finger_blocked"
    palm_bottom = grasp.z + g.finger_length - 0.01
    for t in np.linspace(-0.9, 0.9, 7):
        if _height_below(bench, centre + t * half * closing) > palm_bottom:
            return "palm_blocked"
    return "antipodal"


def _height_below(bench: Bench, xy) -> float:
    """Height of the highest colliding surface under (x, y) (the table top when nothing is there)."""
    top = 1.0
    d, _, _ = _ray(bench, (xy[0], xy[1], top), (0.0, 0.0, -1.0))
    return top - d if d >= 0 else -np.inf
