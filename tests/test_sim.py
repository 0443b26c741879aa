"""Physics sanity checks of the MuJoCo bench, and the simulated Cornell-format dataset."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tvgd.sim.bench import Bench, BenchConfig, GripperConfig, PlacedObject, Scene, yaw_quat
from tvgd.sim.episodes import WorldGrasp, minimal_holding_force, run_grasp
from tvgd.sim.objects import MATERIALS, SimObject, random_object

G = 9.81
REPO = Path(__file__).resolve().parents[1]


def box_bench(mass=0.1, friction=0.6, size=(0.02, 0.03, 0.03), grid=(8, 8)):
    box = SimObject("box", size, mass, friction)
    return Bench(Scene((PlacedObject(box, (0.0, 0.0)),)), BenchConfig(gripper=GripperConfig(pad_grid=grid)))


def across_box(size=(0.02, 0.03, 0.03)):
    return WorldGrasp(0.0, 0.0, size[2], 0.0, 2 * size[0])


def squeezed(bench, grasp, force):
    """The recorded sample just before the lift: fingers closed and settled on the object."""
    rec = run_grasp(bench, grasp, force=force, object_index=0)
    k = int(np.argmax(rec.series["phase"] == 2)) - 1
    return rec, {name: v[k] for name, v in rec.series.items()}


def test_a_well_placed_grasp_on_a_light_rigid_box_holds():
    rec = run_grasp(box_bench(), across_box(), force=10.0, record=False)
    assert rec.outcome == "held" and rec.lifted
    np.testing.assert_allclose(rec.grip_force, [10.0, 10.0], rtol=0.02)


@pytest.mark.parametrize("friction,mass", [(0.3, 0.3), (0.6, 0.1)])
def test_a_grasp_drops_when_friction_cannot_carry_the_weight(friction, mass):
    bench = box_bench(mass=mass, friction=friction)
    weak = 0.7 * mass * G / (2 * friction)      # 2 mu F < m g
    strong = 3.0 * mass * G / (2 * friction)
    assert run_grasp(bench, across_box(), force=weak, record=False).outcome == "dropped"
    assert run_grasp(bench, across_box(), force=strong, record=False).outcome == "held"


def test_minimal_holding_force_follows_weight_over_friction():
    light = minimal_holding_force(box_bench(mass=0.1, friction=0.6), across_box(), tolerance=0.02)
    heavy = minimal_holding_force(box_bench(mass=0.3, friction=0.3), across_box(), tolerance=0.02)
    assert light is not None and heavy is not None
    # at least the static bound m g / (2 mu); the lift and the shake ask for more
    assert light >= 0.1 * G / (2 * 0.6) and heavy >= 0.3 * G / (2 * 0.3)
    # rigid boxes: the force scales with m / mu (x6 here), to within the two tolerances
    assert heavy / light == pytest.approx(6.0, rel=0.05)
    # a gripper whose maximum cannot carry it reports None
    assert minimal_holding_force(box_bench(mass=0.5, friction=0.05), across_box()) is None


def test_minimal_holding_force_is_a_bracket_to_the_stated_tolerance_with_no_floor():
    from tvgd.sim.episodes import holding_force_bracket
    bench = box_bench(mass=0.02, friction=1.0)      # needs ~0.15 N, far below any fixed floor
    lo, hi = holding_force_bracket(bench, across_box(), tolerance=0.02)
    assert 1.0 < hi / lo <= 1.02
    assert 0.02 * G / 2 < lo < 0.3
    assert run_grasp(bench, across_box(), force=hi, record=False).outcome == "held"
    assert run_grasp(bench, across_box(), force=lo, record=False).outcome != "held"
    assert minimal_holding_force(bench, across_box(), tolerance=0.02) == hi
    with pytest.raises(ValueError, match="tolerance"):
        holding_force_bracket(bench, across_box(), tolerance=2.0)


def test_a_try_resumed_at_contact_is_the_same_episode_and_one_ended_at_slip_gives_the_same_answer():
    bench, grasp = box_bench(mass=0.1, friction=0.6), across_box()
    first = run_grasp(bench, grasp, force=20.0, record=False, keep_contact_state=True)
    assert first.contact_state is not None
    for force in (0.8, 1.2, 3.0):                   # slips, holds, holds
        fresh = run_grasp(bench, grasp, force=force, record=False)
        end_fresh = bench.data.time
        resumed = run_grasp(bench, grasp, force=force, record=False, resume=first.contact_state)
        assert (resumed.outcome, resumed.slip_distance, resumed.slip_angle) == \
            (fresh.outcome, fresh.slip_distance, fresh.slip_angle)
        assert np.array_equal(resumed.grip_force, fresh.grip_force)
        quick = run_grasp(bench, grasp, force=force, record=False, resume=first.contact_state, until_slip=True)
        assert (quick.outcome == "held") == (fresh.outcome == "held")
        if fresh.outcome != "held":                 # it stopped at the slip, well before the end
            assert quick.outcome == "slipped" and bench.data.time < end_fresh - 0.3
    with pytest.raises(ValueError, match="force-limited"):
        run_grasp(bench, grasp, close_to=0.01, keep_contact_state=True)
    with pytest.raises(ValueError, match="kept for a grasp at"):       # another grasp's state
        run_grasp(bench, WorldGrasp(0.0, 0.005, 0.03, 0.0, 0.04), force=2.0, resume=first.contact_state)
    with pytest.raises(ValueError, match="contact_state of this bench"):
        run_grasp(bench, grasp, force=2.0, resume=first.contact_state[:-1])



def test_bench_roll_makes_the_steps_mj_step_makes_bitwise():
    import mujoco
    bench, grasp = box_bench(mass=0.1, friction=0.6), across_box()
    first = run_grasp(bench, grasp, force=5.0, record=False, keep_contact_state=True)
    m, d = bench.model, bench.data
    n = 70                                                   # steps, in one call
    pos = grasp.position + np.outer(np.linspace(0, 0.03, n), [0, 0, 1])
    quat = np.repeat(yaw_quat(0.2)[None], n, 0)
    ctrl = -5.0 / bench.config.gripper.finger_kp

    def stepped():
        bench.restore_state(first.contact_state)
        rows = []
        for k in range(n):
            d.mocap_pos[bench.mocap], d.mocap_quat[bench.mocap], d.ctrl[:2] = pos[k], quat[k], ctrl
            mujoco.mj_step(m, d)
            rows.append(d.qpos.copy())
        return np.array(rows), [d.qvel.copy(), d.qacc_warmstart.copy(), d.efc_force.copy(), d.time]

    by_step, after_steps = stepped()
    bench.restore_state(first.contact_state)
    by_roll = bench.roll(pos, quat, ctrl)
    after_roll = [d.qvel.copy(), d.qacc_warmstart.copy(), d.efc_force.copy(), d.time]
    assert by_roll.shape == (n, m.nq) and np.array_equal(by_roll, by_step)
    assert all(np.array_equal(a, b) for a, b in zip(after_roll, after_steps))     # and data is left as mj_step leaves it
    assert np.abs(by_roll[-1] - by_roll[0]).max() > 0.01     # it moved: the hand went up 3 cm


def test_an_episode_not_recorded_runs_its_lift_and_shake_in_a_rollout_to_the_same_result():
    bench, grasp = box_bench(mass=0.1, friction=0.6), across_box()
    outcomes = set()
    for force in (0.8, 1.0, 1.1, 1.2, 3.0):        # dropped in the lift, dropped, slipped, held, held
        recorded = run_grasp(bench, grasp, force=force, record=True)       # stepped from Python, every step
        rolled = run_grasp(bench, grasp, force=force, record=False)
        outcomes.add(rolled.outcome)
        assert rolled.outcome == recorded.outcome and np.array_equal(rolled.grip_force, recorded.grip_force)
        if rolled.lifted:                           # (one that drops in the lift skips the shake when not recorded)
            assert (rolled.slip_distance, rolled.slip_angle, rolled.slip_phase) == \
                (recorded.slip_distance, recorded.slip_angle, recorded.slip_phase)
    assert outcomes == {"held", "slipped", "dropped"}


def test_episodes_on_two_threads_give_what_each_gives_alone():
    from concurrent.futures import ThreadPoolExecutor
    benches = [box_bench(mass=0.1, friction=0.6), box_bench(mass=0.2, friction=0.5)]

    def episode(bench):
        r = run_grasp(bench, across_box(), force=1.5, record=False)
        return r.outcome, r.slip_distance, r.slip_angle, tuple(r.grip_force)

    alone = [episode(b) for b in benches]
    with ThreadPoolExecutor(2) as pool:
        for _ in range(3):
            assert list(pool.map(episode, benches)) == alone


def test_sensors_read_on_demand_equal_those_mj_step_computes_and_leave_the_motion_alone():
    import mujoco
    flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    bench, grasp = box_bench(mass=0.1, friction=0.6), across_box()
    assert bench.model.opt.disableflags & flag       # mj_step leaves the sensors out
    first = run_grasp(bench, grasp, force=5.0, record=False, keep_contact_state=True)
    m, d = bench.model, bench.data

    def squeeze(sensors_in_step: bool):
        bench.restore_state(first.contact_state)
        d.ctrl[:2] = -5.0 / bench.config.gripper.finger_kp
        if sensors_in_step:
            m.opt.disableflags &= ~flag
        reads = []
        for _ in range(60):
            mujoco.mj_step(m, d)
            reads.append(d.sensordata.copy() if sensors_in_step else bench._sensordata().copy())
        m.opt.disableflags |= flag
        return np.array(reads), d.qpos.copy()

    in_step, qpos_in_step = squeeze(True)
    on_demand, qpos_on_demand = squeeze(False)
    assert np.count_nonzero(in_step[-1]) > 10          # the pads are pressed: the plates read something
    assert np.array_equal(in_step, on_demand) and np.array_equal(qpos_in_step, qpos_on_demand)
    assert (bench.pad_normal_forces() > 4.0).all() and bench.taxel_depth().max() > 0
    # what a recorded sample reads from one computation of the sensors is what each read-out gives
    for together, alone in zip(bench.pad_readouts(), (bench.pad_normal_forces(), bench.taxel_depth(),
                                                       bench.slip_speeds())):
        assert np.array_equal(together, alone)

def test_the_force_ramp_and_a_search_started_from_its_guess_against_the_search():
    from tvgd.sim.episodes import holding_force_bracket, holding_force_ramp, static_holding_force

    def compare(bench, grasp):
        first = run_grasp(bench, grasp, force=20.0, record=False, keep_contact_state=True)
        lo, hi = holding_force_bracket(bench, grasp, tolerance=0.02, resume=first.contact_state)
        ramp = holding_force_ramp(bench, grasp, 8 * static_holding_force(bench, 0), rate=0.1,
                                  resume=first.contact_state)
        assert ramp is not None and ramp.onset_force < ramp.force < ramp.start_force and ramp.cycles > 1
        # the search from the ramp's guess: a bracket to the tolerance around the same threshold
        g_lo, g_hi = holding_force_bracket(bench, grasp, tolerance=0.02, resume=first.contact_state,
                                           guess=ramp.force)
        assert g_hi / g_lo <= 1.02 and max(lo, g_lo) < min(hi, g_hi)
        for wrong in (0.5 * hi, 2.0 * hi):          # a poor guess still ends in a right bracket
            w_lo, w_hi = holding_force_bracket(bench, grasp, tolerance=0.02, resume=first.contact_state, guess=wrong)
            assert w_hi / w_lo <= 1.02 and max(lo, w_lo) < min(hi, w_hi)
        return ramp.force / hi

    # a soft sphere (2e4 N/m): the ramp agrees with the search within 5%
    sphere = SimObject("sphere", (0.025,), 0.1, 0.8, stiffness=2e4)
    ratio = compare(Bench(Scene((PlacedObject(sphere, (0.0, 0.0)),))), WorldGrasp(0.0, 0.0, 0.025, 0.0, 0.05))
    assert ratio == pytest.approx(1.0, abs=0.05)
    # a rigid box reads 5-15% low: lifted at the secure force, it never has to survive the lift at
    # the low force the way each try of the search does (why the ramp does not make the labels)
    assert 0.85 < compare(box_bench(mass=0.1, friction=0.6), across_box()) < 0.95
    with pytest.raises(ValueError, match="rate"):
        holding_force_ramp(box_bench(), across_box(), 5.0, rate=1.5)


def test_the_close_reaches_the_object_at_any_force_so_the_opening_does_not_matter():
    # a force-limited close from the start would move at limit / damping and never arrive
    bench = box_bench(mass=0.02, friction=1.0)
    forces = [minimal_holding_force(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, opening), tolerance=0.02)
              for opening in (0.04, 0.06, 0.08, 0.10)]
    assert max(forces) / min(forces) < 1.05
    # the lightest grip still touches: the pads carry the commanded 0.1 N (the table's friction on
    # the box takes up a few hundredths of a newton of difference between the coupled fingers)
    light = Bench(Scene((PlacedObject(SimObject("box", (0.02, 0.03, 0.03), 0.01, 1.0), (0.0, 0.0)),)))
    _, s = squeezed(light, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.10), 0.1)
    assert s["pad_force"].mean() == pytest.approx(0.1, rel=0.02) and s["pad_force"].min() > 0.08


def sphere_squeeze(mass, force, stiffness=2e4, radius=0.025, grid=(9, 16)):
    sphere = SimObject("sphere", (radius,), mass, 0.8, stiffness=stiffness)
    bench = Bench(Scene((PlacedObject(sphere, (0.0, 0.0)),)), BenchConfig(gripper=GripperConfig(pad_grid=grid)))
    return squeezed(bench, WorldGrasp(0.0, 0.0, radius, 0.0, 2 * radius), force)[1]


def test_contact_stiffness_is_a_material_property_not_a_matter_of_mass():
    light, heavy = sphere_squeeze(0.02, 20.0), sphere_squeeze(0.4, 20.0)
    area = [(s["taxel_depth"] > 0).sum() for s in (light, heavy)]
    assert abs(area[0] - area[1]) <= 0.1 * max(area)
    # the indentation is the force over the pad and the material in series: 20 N / 14.3 kN/m
    expected = 20.0 * (1 / 2e4 + 1 / GripperConfig().pad_stiffness)
    for s in (light, heavy):
        assert s["taxel_depth"].max() == pytest.approx(expected, rel=0.03)
    # a softer material of the same mass gives a larger contact
    assert (sphere_squeeze(0.02, 20.0, stiffness=2e5)["taxel_depth"] > 0).sum() < area[0]


def test_no_object_sinks_through_the_pad_and_the_fsr_reads_the_whole_load():
    from tvgd.tactile import FSRModel
    soft = MATERIALS["soft_fruit"].stiffness * 0.8        # the softest object random_object makes
    g = GripperConfig()
    for mass in (0.02, 0.4):
        s = sphere_squeeze(mass, g.max_force, stiffness=soft)
        assert s["taxel_depth"].max() < g.pad_thickness
        np.testing.assert_allclose(s["pad_force"], g.max_force, rtol=0.01)   # nothing bypasses the pad
        s = sphere_squeeze(mass, 20.0, stiffness=soft)
        np.testing.assert_allclose(FSRModel().volts_to_newtons(FSRModel().newtons_to_volts(s["pad_force"])), 20.0,
                                   rtol=0.01)
        np.testing.assert_allclose(FSRModel().newtons_to_volts(s["pad_force"]), 5.084 - 0.126 * 20.0, atol=0.01)


@pytest.mark.parametrize("shape", ["box", "sphere"])
def test_every_grip_above_a_twentieth_of_a_newton_shows_on_the_pressure_map(shape):
    obj = (SimObject("box", (0.02, 0.03, 0.03), 0.005, 1.0) if shape == "box"
           else SimObject("sphere", (0.02,), 0.005, 1.0))
    bench = Bench(Scene((PlacedObject(obj, (0.0, 0.0)),)))
    grasp = WorldGrasp(0.0, 0.0, max(obj.half_extents[2], 0.016), 0.0, 2 * obj.half_extents[0])
    area = bench.config.gripper.taxel_area
    for force in (0.1, 0.3, 1.0, 3.0, 20.0):
        _, s = squeezed(bench, grasp, force)
        np.testing.assert_allclose(s["pad_force"], force, rtol=0.03)
        np.testing.assert_allclose(s["pressure"].reshape(2, -1).sum(axis=1) * area, s["pad_force"], rtol=1e-4)
        # the load sits near the pad's centre, where the object is
        for pad in s["pressure"]:
            rows, cols = np.nonzero(pad)
            assert abs(rows.mean() - 3.5) <= 1.0 and abs(cols.mean() - 3.5) <= 1.0


def test_pressure_maps_sum_to_the_measured_normal_force():
    bench = box_bench()
    _, s = squeezed(bench, across_box(), 8.0)
    area = bench.config.gripper.taxel_area
    total = s["pressure"].reshape(2, -1).sum(axis=1) * area
    # the fingers only move along the opening axis: at rest the motor effort is the squeeze
    np.testing.assert_allclose(total, s["finger_effort"], rtol=0.05)


def test_a_box_face_gives_a_uniform_patch_and_a_sphere_a_compact_blob():
    _, box = squeezed(box_bench(), across_box(), 8.0)
    patch = box["pressure"][0]
    assert (patch > 0).all() and patch.std() / patch.mean() < 0.05
    sphere = Bench(Scene((PlacedObject(SimObject("sphere", (0.02,), 0.1, 0.6), (0.0, 0.0)),)))
    _, s = squeezed(sphere, WorldGrasp(0.0, 0.0, 0.02, 0.0, 0.04), 8.0)
    blob = s["pressure"][0]
    touched = blob > 0.05 * blob.max()
    assert 1 <= touched.sum() <= 0.25 * blob.size
    rows, cols = np.nonzero(touched)
    assert abs(rows.mean() - 3.5) <= 1.5 and abs(cols.mean() - 3.5) <= 1.0   # near the pad centre


def test_position_controlled_close_and_fsr_read_out():
    bench = box_bench()
    rec = run_grasp(bench, across_box(), close_to=0.0185, object_index=0)   # 1.5 mm into the 20 mm half-width
    k = int(np.argmax(rec.series["phase"] == 2)) - 1
    effort = rec.series["finger_effort"][k]
    assert rec.outcome == "held" and 0.5 < effort.min() < bench.config.gripper.max_force
    np.testing.assert_allclose(rec.series["pad_force"][k], effort, rtol=0.05)
    from tvgd.tactile import FSRModel
    bench.reset()
    np.testing.assert_allclose(bench.fsr_voltages(), FSRModel().b)      # nothing touches the pads: U = b


def test_slip_counts_from_the_moment_the_grip_closes():
    # between the static estimate and the minimal holding force the box slides down the pads while
    # the hand lifts, and is caught: it was held through the shake, but it slipped
    from tvgd.sim.episodes import static_holding_force
    bench = box_bench(mass=0.1, friction=0.6)
    f_static = static_holding_force(bench, 0)
    caught = [rec for f in np.linspace(1.1, 1.6, 11) * f_static
              if (rec := run_grasp(bench, across_box(), force=float(f), record=False)).lifted]
    slid = [rec for rec in caught if rec.slip_distance > 0.005]
    assert slid, "no force between the static estimate and the holding force"
    assert all(rec.outcome == "slipped" and rec.slip_phase == "lift" for rec in slid if rec.kept)
    assert any(rec.kept for rec in slid)
    firm = run_grasp(bench, across_box(), force=3 * f_static, record=False)
    assert firm.outcome == "held" and firm.slip_phase is None and firm.slip_distance < 0.001


def test_coupled_fingers_keep_a_heavy_object_centred_during_the_shake():
    # independent fingers both saturate, so nothing holds the object on the hand's axis
    bench = box_bench(mass=1.5, friction=0.8)
    rec = run_grasp(bench, across_box(), force=35.0)
    assert rec.outcome == "held"
    fingers = rec.series["finger_pos"][rec.series["phase"] >= 2]
    assert np.abs(fingers[:, 0] - fingers[:, 1]).max() < 0.0005
    assert rec.slip_distance < 0.002


def test_grasps_that_hit_the_table_or_land_on_the_object_are_collisions():
    bench = box_bench()
    settled = bench.object_pose(0)[0]
    narrow = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.02), force=10.0)   # the box is 40 mm wide
    assert narrow.outcome == "collided" and narrow.collision == ("obj0",) and not narrow.kept
    # the episode stops at the touch: the box was neither lifted nor pushed into the table
    assert np.abs(bench.object_pose(0)[0] - settled).max() < 0.001
    low = run_grasp(bench, WorldGrasp(0.0, 0.0, 0.0, 0.0, 0.04), force=10.0)       # pads into the table
    assert low.outcome == "collided" and "table" in low.collision
    assert run_grasp(bench, across_box(), force=10.0, record=False).collision == ()


def test_height_sweep_finds_the_object_between_the_fingers():
    from tvgd.sim.episodes import height_sweep
    bench = box_bench()
    low, middle, above = height_sweep(bench, across_box(), [0.016, 0.03, 0.075], force=10.0, record=False)
    assert low.outcome == "held" and middle.outcome == "held"
    assert above.outcome == "dropped"                                   # the pads close over the box


def test_pad_grid_is_configurable_and_both_pads_read_alike():
    bench = box_bench(grid=(9, 16))
    _, s = squeezed(bench, across_box(), 8.0)
    assert s["pressure"].shape == (2, 9, 16) and s["slip"].shape == (2, 2, 9, 16)
    np.testing.assert_allclose(s["pressure"][0], s["pressure"][1], rtol=0.05)


def test_an_edge_contact_lights_the_matching_row_on_both_pads():
    # a grasp higher than a flat box's middle: only the pads' lower rows touch it
    bench = box_bench(size=(0.02, 0.03, 0.012))
    _, s = squeezed(bench, WorldGrasp(0.0, 0.0, 0.02, 0.0, 0.04), 8.0)
    for pad in s["pressure"]:
        rows = pad.sum(axis=1)
        assert rows[-1] > 0 and rows[0] == 0        # the lower rows touch, the upper rows do not


def test_episodes_are_deterministic_and_saved_as_plain_arrays(tmp_path):
    bench = box_bench()
    a = run_grasp(bench, across_box(), force=5.0)
    b = run_grasp(bench, across_box(), force=5.0)
    assert a.outcome == b.outcome
    for name in a.series:
        np.testing.assert_array_equal(a.series[name], b.series[name])
    a.save(tmp_path / "episode.npz")
    with np.load(tmp_path / "episode.npz", allow_pickle=False) as f:
        assert str(f["outcome"]) == a.outcome
        np.testing.assert_array_equal(f["pressure"], a.series["pressure"])
    from tvgd.sim.figures import episode_figure
    assert episode_figure(a, tmp_path / "episode.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="record=False"):
        episode_figure(run_grasp(bench, across_box(), force=5.0, record=False), tmp_path / "x.png")


def test_random_objects_are_deterministic_and_physical():
    a = [random_object(np.random.default_rng(4)) for _ in range(3)]
    b = [random_object(np.random.default_rng(4)) for _ in range(3)]
    assert a == b
    for material in MATERIALS:
        obj = random_object(np.random.default_rng(0), material=material)
        assert obj.material == material and 0.01 <= obj.mass <= 1.5 and obj.friction > 0


def test_bad_objects_are_rejected_with_a_clear_message():
    with pytest.raises(ValueError, match="shape must be one of"):
        SimObject("torus", (0.02,), 0.1, 0.5)
    with pytest.raises(ValueError, match="mass, friction and stiffness must be positive"):
        SimObject("box", (0.02, 0.02, 0.02), -1.0, 0.5)


def test_rearranging_the_same_objects_equals_a_fresh_scene():
    from tvgd.sim.grasp_dataset import make_scene
    from tvgd.sim.render import SceneRenderer
    settings = tiny_settings()
    first, second = make_scene(settings, 0)[0], make_scene(settings, 1)[0]     # two views of one set
    fresh = Bench(second)
    reused = Bench(first)
    reused.rearrange(second)
    np.testing.assert_allclose(reused.data.qpos, fresh.data.qpos, atol=1e-9)
    with SceneRenderer() as renderer:
        np.testing.assert_array_equal(renderer.render(reused)[0], renderer.render(fresh)[0])
    with pytest.raises(ValueError, match="other objects"):
        reused.rearrange(make_scene(settings, 2)[0])


def test_scenes_place_every_object_apart_or_say_why():
    from tvgd.sim.scenes import footprint_radius, place_objects, random_scene
    rng = np.random.default_rng(2)
    for _ in range(20):
        objects = [random_object(rng) for _ in range(4)]
        placed = random_scene(rng, objects=objects).objects
        assert [p.obj for p in placed] == objects
        for i, a in enumerate(placed):
            for b in placed[i + 1:]:
                gap = np.hypot(a.xy[0] - b.xy[0], a.xy[1] - b.xy[1])
                assert gap > footprint_radius(a.obj, a.quat) + footprint_radius(b.obj, b.quat)
    huge = SimObject("box", (0.09, 0.09, 0.02), 0.5, 0.5)
    with pytest.raises(ValueError, match="could not place 4 objects"):
        place_objects(rng, [huge] * 4, layouts=3)


def test_bad_grasps_and_grippers_are_rejected_with_a_clear_message():
    bench = box_bench()
    with pytest.raises(ValueError, match=r"force must be in \(0, 40\] N"):
        run_grasp(bench, across_box(), force=100.0)
    with pytest.raises(ValueError, match="opening must be in"):
        run_grasp(bench, WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.5))
    with pytest.raises(ValueError, match="object_index"):
        run_grasp(bench, across_box(), object_index=3)
    with pytest.raises(ValueError, match="pad_grid"):
        GripperConfig(pad_grid=(0, 8))


def test_mesh_objects_are_felt_by_the_tactile_pads():
    from tvgd.sim.objects import convex_blob_vertices
    v = convex_blob_vertices(np.random.default_rng(1), 0.025)
    obj = SimObject("mesh", tuple(np.abs(v).max(axis=0)), 0.1, 0.6, vertices=tuple(map(tuple, v)),
                    stiffness=MATERIALS["rubber_toy"].stiffness)
    scene = Scene((PlacedObject(obj, (0.0, 0.0)),))
    bench = Bench(scene)
    z = max(bench.object_pose(0)[0][2], 0.016)
    grasp = WorldGrasp(0.0, 0.0, z, 0.0, 0.055)
    _, s = squeezed(bench, grasp, 20.0)
    assert s["taxel_depth"].max() > 0 and s["pad_force"].min() > 1.0
    # without the SDF (cheaper to compile) the pads feel no depth, but the forces are the same and
    # the pressure maps still carry them
    _, no_sdf = squeezed(Bench(scene, BenchConfig(mesh_sdf=False)), grasp, 20.0)
    assert no_sdf["taxel_depth"].max() == 0
    np.testing.assert_allclose(no_sdf["pad_force"], s["pad_force"], rtol=1e-6)
    area = bench.config.gripper.taxel_area
    np.testing.assert_allclose(no_sdf["pressure"].reshape(2, -1).sum(axis=1) * area, s["pad_force"], rtol=1e-4)


def test_rendered_depth_matches_the_scene_geometry():
    from tvgd.sim.render import SceneRenderer
    bench = box_bench()
    cam = bench.config.camera
    with SceneRenderer(cam.image_size) as gl, SceneRenderer(cam.image_size, backend="raycast") as rays:
        for renderer in (gl, rays):
            rgb, depth = renderer.render(bench)
            assert rgb.shape == (*cam.image_size, 3) and rgb.dtype == np.uint8
            (u, v), = np.round(cam.project([[0.0, 0.0, 0.06]])).astype(int)
            assert depth[v, u] == pytest.approx(cam.height - 0.06, abs=0.002)    # the box top
            assert depth[5, 5] == pytest.approx(cam.height, abs=0.002)          # the table
        if gl.name != "raycast":
            assert np.median(np.abs(gl.render(bench)[1] - rays.render(bench)[1])) < 1e-3


def test_rendering_falls_back_to_ray_casting_without_egl():
    code = ("from tvgd.sim.render import SceneRenderer; from tests.test_sim import box_bench; "
            "r = SceneRenderer(); rgb, d = r.render(box_bench()); print(r.name, rgb.shape, round(float(d[5, 5]), 3))")
    env = dict(os.environ, MUJOCO_GL="egl", __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/egl.json",
               __EGL_VENDOR_LIBRARY_DIRS="/nonexistent")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["raycast", "(336,", "336,", "3)", "0.75"]
    assert "falls back to ray casting" in out.stderr


def test_optical_tactile_image_shows_the_contact_only():
    from tvgd.tactile import optical_tactile_image
    blank = optical_tactile_image(np.zeros((24, 32)))
    depth = np.zeros((24, 32))
    depth[10:14, 14:18] = 0.0005
    pressed = optical_tactile_image(depth)
    assert blank.shape == pressed.shape == (240, 320, 3)
    diff = np.abs(pressed.astype(int) - blank.astype(int)).sum(axis=-1)
    assert diff[100:140, 140:180].mean() > 10 * max(diff[:40, :40].mean(), 0.1)
    with pytest.raises(ValueError, match="finite 2-D"):
        optical_tactile_image(np.full((3, 3), np.nan))


# ---- the simulated dataset ---------------------------------------------------------------------

def tiny_settings(**kw):
    from tvgd.sim.grasp_dataset import SimDatasetSettings
    base = dict(n_scenes=2, seed=5, views_per_set=2, objects_per_scene=(1, 2), candidates_per_object=3,
                force_tolerance=0.1)
    return SimDatasetSettings(**{**base, **kw})


@pytest.fixture(scope="module")
def sim_root(tmp_path_factory):
    from tvgd.sim.grasp_dataset import build_sim_grasp_dataset
    return build_sim_grasp_dataset(tmp_path_factory.mktemp("sim") / "cornell", tiny_settings(), workers=1,
                                   progress=False)


def test_simulated_dataset_round_trips_through_the_cornell_reader(sim_root):
    from tvgd.io.cornell import find_cornell_samples, load_cornell_sample
    from tvgd.tactile import FSRModel
    samples = find_cornell_samples(sim_root)
    assert [s.name for s in samples] == ["01/pcd0100", "01/pcd0101"]
    for sample in samples:
        data = load_cornell_sample(sample, with_negatives=True)
        meta = json.loads((sim_root / "meta" / f"{sample.name.split('/')[1]}.json").read_text())
        executed = meta["grasps"]
        assert len(data["positives"]) == sum(g["outcome"] in ("held", "slipped") for g in executed)
        assert len(data["negatives"]) == sum(g["outcome"] in ("dropped", "collided") for g in executed)
        assert data["rgb"].shape == (336, 336, 3) and data["depth"].dtype == np.float32
        # every positive carries its measured voltages, which convert back to the measured grip force
        measured = np.array([g["grip_force"] for g in executed if g["outcome"] in ("held", "slipped")])
        newtons = FSRModel().volts_to_newtons(data["positives"].volts)
        # within 4 standard deviations of the read-out noise (0.01 V / 0.126 V/N = 0.08 N)
        np.testing.assert_allclose(newtons, measured, atol=4 * 0.01 / 0.126)
    assert (sim_root / "object_ids.txt").read_text().split() == ["0100", "0", "0101", "0"]


def test_simulated_dataset_builds_into_hdf5(sim_root, tmp_path):
    from tvgd.datasets import BuildSettings, build_grasp_dataset, open_grasp_file
    out = build_grasp_dataset(sim_root, tmp_path / "sim.h5", BuildSettings(output_size=64, crop_size=336),
                              progress=False)
    with open_grasp_file(out) as f:
        assert len(f["rgb"]) == 2


def test_simulated_dataset_is_deterministic_and_resumes(sim_root, tmp_path):
    from tvgd.sim.grasp_dataset import build_sim_grasp_dataset
    again = tmp_path / "again"
    build_sim_grasp_dataset(again, tiny_settings(n_scenes=1), workers=1, progress=False)
    # the first scene of a build of 2 and of a build of 1 are the same scene
    for name in ("01/pcd0100cpos.txt", "01/tactile/pcd0100cpos_force.txt", "01/pcd0100r.png"):
        assert (again / name).read_bytes() == (sim_root / name).read_bytes()
    with pytest.raises(ValueError, match="other settings"):     # a DataFormatError naming the file
        build_sim_grasp_dataset(again, tiny_settings(n_scenes=1, seed=6), workers=1, progress=False)
    # a folder built before a setting existed resumes when that setting is at its default
    written = json.loads((again / "sim_settings.json").read_text())
    del written["label_positives"]
    (again / "sim_settings.json").write_text(json.dumps(written))
    build_sim_grasp_dataset(again, tiny_settings(n_scenes=1), workers=1, progress=False)
    with pytest.raises(ValueError, match="other settings"):
        build_sim_grasp_dataset(again, tiny_settings(n_scenes=1, label_positives="narrow_side"), workers=1,
                                progress=False)
    # an interrupted build (a scene without its meta file) is completed on the next run
    (again / "meta" / "pcd0100.json").unlink()
    (again / "01" / "pcd0100cpos.txt").write_text("half-written")
    build_sim_grasp_dataset(again, tiny_settings(n_scenes=1), workers=1, progress=False)
    assert (again / "01/pcd0100cpos.txt").read_bytes() == (sim_root / "01/pcd0100cpos.txt").read_bytes()
    # a larger n_scenes grows it into the build of 2; a smaller one later keeps both scenes listed
    build_sim_grasp_dataset(again, tiny_settings(n_scenes=2), workers=1, progress=False)
    for name in ("01/pcd0101cpos.txt", "01/pcd0101r.png", "object_ids.txt"):
        assert (again / name).read_bytes() == (sim_root / name).read_bytes()
    build_sim_grasp_dataset(again, tiny_settings(n_scenes=1), workers=1, progress=False)
    assert (again / "object_ids.txt").read_bytes() == (sim_root / "object_ids.txt").read_bytes()


def test_build_sim_grasp_dataset_cli(tmp_path):
    out = subprocess.run([sys.executable, "data_tools/build_sim_grasp_dataset.py", "n_scenes=1", "seed=0", f"out={tmp_path / 'd'}",
                          "candidates_per_object=2", "force_tolerance=0.2", "objects_per_scene=[1,1]", "progress=false",
                          f"hydra.run.dir={tmp_path / 'run'}"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    text = out.stdout[out.stdout.index("\n{") + 1:]           # Hydra's log lines come first
    summary = json.loads(text[:text.rindex("}") + 1])
    assert summary["scenes"] == 1 and sum(summary[o] for o in ("held", "slipped", "dropped", "collided")) == 2
    assert (tmp_path / "run" / "preview.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "data_tools/build_sim_grasp_dataset.py", "n_scenes=1", f"out={tmp_path / 'e'}",
                          "objects_per_scene=[2,7]", f"hydra.run.dir={tmp_path / 'run2'}"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "objects_per_scene must be [lo, hi]" in bad.stdout + bad.stderr
    assert "Traceback" not in bad.stderr


def test_shake_rotations_match_mujocos_quaternion_algebra():
    from tvgd.sim import mujoco
    from tvgd.sim.episodes import _quat_multiply, _rotvec_quats
    rng = np.random.default_rng(0)
    base = yaw_quat(0.7, roll=0.2)
    rotvecs = rng.normal(size=(5, 3))
    expected = []
    for r in rotvecs:
        q, out = np.zeros(4), np.zeros(4)
        mujoco.mju_axisAngle2Quat(q, r / np.linalg.norm(r), np.linalg.norm(r))
        mujoco.mju_mulQuat(out, base, q)
        expected.append(out)
    np.testing.assert_allclose(_quat_multiply(base, _rotvec_quats(rotvecs)), expected, atol=1e-12)


def test_gymnasium_environment_follows_the_api():
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    import tvgd.sim.env  # noqa: F401  (registers the environment)
    env = gymnasium.make("tvgd/TopDownGrasp-v0", image_size=(64, 64))
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs["depth"], again["depth"])
    bench = env.unwrapped.bench
    pos = bench.object_pose(0)[0]
    grasp = np.array([pos[0], pos[1], max(pos[2], 0.016), 0.0, 0.1, 10.0])
    action = env.unwrapped.action_from_grasp(grasp)
    assert env.action_space.contains(action) and env.unwrapped.metadata["render_fps"] > 0
    np.testing.assert_allclose(env.unwrapped.grasp_from_action(action), grasp, atol=1e-6)
    _, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated and info["outcome"] in ("held", "slipped", "dropped", "collided")
    assert reward == pytest.approx({"held": 1.0, "slipped": 0.5}.get(info["outcome"], 0.0) - 0.1)
    env.close()


def test_a_killed_simulated_build_resumes_to_the_same_files(sim_root, tmp_path):
    import signal
    import time

    from tvgd.sim.grasp_dataset import build_sim_grasp_dataset
    out = tmp_path / "killed"
    script = ("import sys; from tests.test_sim import tiny_settings; "
              "from tvgd.sim.grasp_dataset import build_sim_grasp_dataset; "
              "build_sim_grasp_dataset(sys.argv[1], tiny_settings(), workers=2, progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", script, str(out)], cwd=REPO)
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline and not list(out.glob("01/pcd*r.png")):
        time.sleep(0.01)               # kill as soon as the first scene's image is being written
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(1.5)                    # the workers notice within a second that their parent is gone
    build_sim_grasp_dataset(out, tiny_settings(), workers=1, progress=False)
    files = sorted(p.relative_to(sim_root) for p in sim_root.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    for name in files:
        assert (out / name).read_bytes() == (sim_root / name).read_bytes(), name


def test_labeller_positives_keep_one_way_per_object_across_its_narrow_side(tmp_path):
    from tvgd.errors import SettingsError
    from tvgd.sim.grasp_dataset import SimDatasetSettings, mark_labeller_positives
    long_box = SimObject("box", (0.06, 0.015, 0.015), 0.05, 0.6)            # long along its x axis
    turned = tuple(yaw_quat(np.deg2rad(20)))                                # lying at 20 deg
    bench = Bench(Scene((PlacedObject(long_box, (0.0, 0.0), turned),)))
    across = 20 + 90                                                        # the opening across the narrow side

    def held(yaw_deg, outcome="held"):
        return {"object": 0, "outcome": outcome, "grasp": {"yaw": float(np.deg2rad(yaw_deg))}}

    records = [held(across), held(across - 180 + 25), held(across - 40), held(20), held(20, "dropped")]
    mark_labeller_positives(bench, records)
    assert [r.get("drawn", True) for r in records] == [True, True, False, False, True]
    assert "drawn" not in records[-1]                  # negatives stay negatives
    # the summary counts the drawn positives, and the holds left undrawn apart
    from tvgd.sim.grasp_dataset import dataset_summary
    meta = {"set": 0, "skipped": False, "objects": [{"family": "wood", "volume": 1e-4}], "grasps": records}
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "pcd0100.json").write_text(json.dumps(meta))
    summary = dataset_summary(tmp_path)
    assert summary["held_not_drawn"] == 2 and summary["held"] == 4
    assert summary["labels_per_object"]["wood"] == {"objects": 1, "positives_mean": 2.0, "negatives_mean": 1.0}
    with pytest.raises(SettingsError, match="label.positives"):
        SimDatasetSettings(label_positives="every")
