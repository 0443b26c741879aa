"""Procedural objects (tvgd.sim.procedural): seeded, simulable, Cornell-sized, and resting flat."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from tvgd.sim.assets import part_problem
from tvgd.sim.bench import Bench, BenchConfig, quat_to_matrix
from tvgd.sim.procedural import (HEIGHT_M, LENGTH_M, MAX_PARTS, PROCEDURAL_KINDS, ROUND_M, WIDTH_M,
                                 procedural_family_object, procedural_parts)
from tvgd.sim.scenes import random_scene

# kinds whose long side may be shorter than LENGTH_M: standing cans and cups, a knob on a small body
SHORT_LONG_SIDE = {"cylinder": ROUND_M[0], "hollow": ROUND_M[0], "composition": 0.03}


def test_parts_follow_from_the_seed():
    for kind in PROCEDURAL_KINDS:
        first, again = (procedural_parts(np.random.default_rng(7), kind) for _ in range(2))
        assert len(first) == len(again) and all(np.array_equal(a, b) for a, b in zip(first, again))
        other = procedural_parts(np.random.default_rng(8), kind)
        assert len(other) != len(first) or not all(np.array_equal(a, b) for a, b in zip(first, other))
    kinds = {procedural_family_object(np.random.default_rng(s), "wood").asset for s in range(40)}
    assert kinds == {f"procedural:{kind}" for kind in PROCEDURAL_KINDS}          # None draws every kind
    with pytest.raises(ValueError, match="procedural kind"):
        procedural_parts(np.random.default_rng(0), "teapot")


@pytest.mark.parametrize("kind", PROCEDURAL_KINDS)
def test_every_part_is_simulable_and_the_object_cornell_sized(kind):
    for seed in range(20):
        parts = procedural_parts(np.random.default_rng(seed), kind)
        assert 1 <= len(parts) <= MAX_PARTS
        assert all(part_problem(p) is None for p in parts)
        if kind != "composition":     # built convex: every vertex on its hull, so hull volumes add up right
            assert all(len(ConvexHull(p).vertices) == len(p) for p in parts)
        every = np.concatenate(parts)
        assert np.allclose(every.min(axis=0), -every.max(axis=0))               # bounding box centred
        bottom = [p for p in parts if np.isclose(p[:, 2].min(), every[:, 2].min())]
        assert all(np.isclose(p[:, 2], every[:, 2].min()).sum() >= 3 for p in bottom)   # a flat face down
        (long, narrow), height = sorted(np.ptp(every[:, :2], axis=0))[::-1], np.ptp(every[:, 2])
        assert SHORT_LONG_SIDE.get(kind, LENGTH_M[0]) - 1e-9 <= long <= LENGTH_M[1] + 1e-9
        assert WIDTH_M[0] - 1e-9 <= narrow <= WIDTH_M[1] + 1e-9
        assert HEIGHT_M[0] - 1e-9 <= height <= HEIGHT_M[1] + 1e-9
        obj = procedural_family_object(np.random.default_rng(seed), "printed_plastic", kind, max_width=0.03)
        assert obj.asset == f"procedural:{kind}" and obj.shape == "mesh" and len(obj.parts) == len(parts)
        assert np.ptp(np.asarray(obj.vertices)[:, :2], axis=0).min() <= 0.03 + 1e-9    # scaled down to fit


@pytest.mark.parametrize("kind", PROCEDURAL_KINDS)
def test_an_object_of_each_kind_rests_flat_where_it_was_put(kind):
    obj = procedural_family_object(np.random.default_rng(3), "wood", kind)
    scene = random_scene(np.random.default_rng(0), objects=[obj])
    bench = Bench(scene, BenchConfig(mesh_sdf=False))
    pos, quat = bench.object_pose(0)
    height = 2 * obj.half_extents[2]
    assert pos[2] > 0 and bench.object_top(0) == pytest.approx(height, abs=0.003)
    assert quat_to_matrix(quat)[2, 2] > 0.995                                   # still upright
    assert np.linalg.norm(pos[:2] - scene.objects[0].xy) < 0.02
