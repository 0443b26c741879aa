"""Simulated data like real data: camera presets, the structured-light depth model, randomised
looks, mesh assets and dense labels."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from tvgd.io import DataFormatError
from tvgd.sim.appearance import AppearanceRandomisation, random_appearance
from tvgd.sim.bench import CAMERA_PRESETS, Bench, BenchConfig, CameraConfig, PlacedObject, Scene, camera_preset, yaw_quat
from tvgd.sim.depth_noise import STRUCTURED_LIGHT, DepthNoise, projector_shadow
from tvgd.sim.episodes import WorldGrasp, run_grasp
from tvgd.sim.objects import SimObject
from tvgd.sim.render import SceneRenderer

CONF = Path(__file__).resolve().parents[1] / "conf"
BOX = SimObject("box", (0.03, 0.02, 0.015), mass=0.1, friction=0.8, rgba=(0.8, 0.2, 0.2, 1))   # 6 x 4 x 3 cm


def box_scene(xy=(0.0, 0.0), **kw) -> Scene:
    return Scene((PlacedObject(BOX, xy, tuple(yaw_quat(0.0))),), **kw)


def render(scene, camera):
    bench = Bench(scene, BenchConfig(camera=camera, mesh_sdf=False))
    with SceneRenderer(camera.image_size) as renderer:
        rgb, depth = renderer.render(bench)
    return bench, rgb, depth


# ---- camera presets ----------------------------------------------------------------------------

def test_camera_presets_have_their_intrinsics_and_the_configs_say_the_same():
    cornell, jacquard = CAMERA_PRESETS["cornell"], CAMERA_PRESETS["jacquard"]
    k = cornell.intrinsics
    assert cornell.image_size == (480, 640) and k[0, 0] == pytest.approx(579.4, abs=0.1)     # a Kinect's 580 px
    assert (k[0, 2], k[1, 2]) == (319.5, 239.5) and cornell.depth_output == "range"
    assert jacquard.image_size == (1024, 1024) and jacquard.top_down and jacquard.intrinsics[0, 2] == 511.5
    for name in ("bench", "cornell", "jacquard"):
        cfg = OmegaConf.to_container(OmegaConf.load(CONF / "camera" / f"{name}.yaml"))
        # camera.depth chooses the depth model (the builder's depth_camera), not the pose or optics
        camera = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg["camera"].items() if k != "depth"}
        assert CameraConfig(**camera) == CAMERA_PRESETS[name] and cfg["camera"]["depth"] == "noise"
        expected = {"bench": DepthNoise(), "cornell": STRUCTURED_LIGHT, "jacquard": DepthNoise(sigma=0.0005)}[name]
        assert DepthNoise(**cfg["depth_noise"]) == expected
    with pytest.raises(ValueError, match="unknown camera preset 'kinect'"):
        camera_preset("kinect")
    with pytest.raises(ValueError, match="tilt must be in"):
        CameraConfig(tilt=85)


def test_a_known_box_has_its_pixel_size_under_each_preset():
    # Jacquard, top down from 1.5 m: the box's 6 cm side at 1.47 m spans f * 0.06 / 1.47 pixels
    camera = camera_preset("jacquard", image_size=(512, 512), fovy=13.0)    # the preset's pixels, cropped
    _, _, depth = render(box_scene(), camera)
    rows, cols = np.nonzero(depth < camera.height - 0.01)
    f = camera.intrinsics[0, 0]
    assert np.ptp(cols) + 1 == pytest.approx(f * 0.06 / (camera.height - 0.03), abs=2)
    assert np.ptp(rows) + 1 == pytest.approx(f * 0.04 / (camera.height - 0.03), abs=2)
    # Cornell, leaning 50 degrees: the table at the image centre is height / cos(tilt) away, and the
    # box (off the optical axis) covers the pixels its top face's corners project to
    camera = CAMERA_PRESETS["cornell"]
    bench, _, depth = render(box_scene(xy=(0.1, 0.0)), camera)
    ranges = camera.to_output_depth(depth)
    assert ranges[240, 320] == pytest.approx(0.71 / np.cos(np.deg2rad(50)), abs=0.003)
    corners = camera.project([[0.1 + sx * 0.03, sy * 0.02, 0.03] for sx in (-1, 1) for sy in (-1, 1)])
    top = camera.back_project(depth)[..., 2] > 0.025             # pixels on the box's top face
    rows, cols = np.nonzero(top)
    assert cols.min() == pytest.approx(corners[:, 0].min(), abs=2) and cols.max() == pytest.approx(corners[:, 0].max(), abs=2)
    assert rows.min() == pytest.approx(corners[:, 1].min(), abs=2) and rows.max() == pytest.approx(corners[:, 1].max(), abs=2)


def test_grasp_rectangles_are_the_projected_gripper_footprint():
    from tvgd.grasp import GraspRectangles
    from tvgd.sim.grasp_dataset import grasp_rectangle
    grasp = WorldGrasp(0.02, -0.01, 0.02, 0.4, 0.06)
    top = Bench(box_scene(), BenchConfig(mesh_sdf=False))
    centre, angle, opening, jaw = grasp_rectangle(top, grasp)
    cam = top.config.camera
    assert angle == pytest.approx(0.4) and opening == pytest.approx(cam.metres_to_pixels(0.06, 0.02))
    assert jaw == pytest.approx(cam.metres_to_pixels(top.config.gripper.pad_size[1], 0.02))
    tilted = Bench(box_scene(), BenchConfig(camera=camera_preset("cornell"), mesh_sdf=False))
    centre, angle, opening, jaw = grasp_rectangle(tilted, grasp)
    rect = GraspRectangles.from_params(np.array([centre]), np.array([angle]), np.array([opening]), np.array([jaw]))
    a = np.array([np.cos(0.4), np.sin(0.4), 0]) * 0.03
    b = np.array([-np.sin(0.4), np.cos(0.4), 0]) * tilted.config.gripper.pad_size[1] / 2
    footprint = tilted.config.camera.project([grasp.position + sa * a + sb * b for sa, sb in
                                              ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    # each projected footprint corner is a corner of the rectangle, within 2 px: under a 50 degree tilt
    # the footprint is a slight parallelogram, and a rectangle is what Cornell files hold
    dist = np.linalg.norm(rect.corners[0][:, None] - footprint[None], axis=-1)
    assert dist.min(axis=0).max() < 2.0
    # foreshortening: an opening along the view direction looks shorter than one across it
    along = grasp_rectangle(tilted, dataclasses.replace(grasp, yaw=np.pi / 2))[2]
    across = grasp_rectangle(tilted, dataclasses.replace(grasp, yaw=0.0))[2]
    assert along < 0.8 * across


# ---- the structured-light depth model ----------------------------------------------------------

def test_projector_shadows_fall_beside_raised_objects_on_one_side():
    z = np.full((40, 80), 1.0)
    z[10:30, 30:50] = 0.9                                # a 10 cm tall box
    shadow = projector_shadow(z, 580 * 0.075)
    width = 580 * 0.075 * (1 / 0.9 - 1 / 1.0)            # 4.8 px of the table hidden from the projector
    cols = np.nonzero(shadow[20])[0]
    assert not shadow[:10].any() and not shadow[30:].any()
    assert cols.max() == 29 and len(cols) == pytest.approx(width, abs=1)     # left of the box, none right
    assert not projector_shadow(np.full((5, 20), 1.0), 43.5).any()


def test_structured_light_noise_is_seeded_grows_with_distance_and_fills_its_holes():
    noise = dataclasses.replace(STRUCTURED_LIGHT, disparity_step=0.0, edge_dropout=0.0, dark_dropout=0.0, inpaint=False)
    near, far = (noise.apply(np.full((200, 200), z), 580, np.random.default_rng(1)) for z in (0.5, 1.5))
    expected = (0.0005 + 0.0014 * 1.5 ** 2) / (0.0005 + 0.0014 * 0.5 ** 2)
    assert np.std(far) / np.std(near) == pytest.approx(expected, rel=0.1)
    z = np.full((60, 80), 1.1)
    z[20:40, 30:50] = 1.0
    a = STRUCTURED_LIGHT.apply(z, 580, np.random.default_rng(7))
    b = STRUCTURED_LIGHT.apply(z, 580, np.random.default_rng(7))
    c = STRUCTURED_LIGHT.apply(z, 580, np.random.default_rng(8))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert (a > 0).all() and np.isfinite(a).all()                      # inpainted, as Cornell's images are
    holes = dataclasses.replace(STRUCTURED_LIGHT, inpaint=False).apply(z, 580, np.random.default_rng(7))
    lost = holes == 0
    assert lost[20:40, 26:30].mean() > 0.6 and lost[:15].mean() < 0.01    # at the box's edge, not on the table
    # disparity comes in 1/8-pixel steps: depth takes a few levels of fb / (k / 8)
    flat = dataclasses.replace(STRUCTURED_LIGHT, sigma=0, sigma_quadratic=0).apply(np.full((4, 4), 1.1), 580,
                                                                                  np.random.default_rng(0))
    fb = 580 * 0.075
    assert np.allclose(flat, fb / (np.round(fb / 1.1 * 8) / 8)) and abs(flat[0, 0] - 1.1) > 1e-4
    with pytest.raises(ValueError, match="disparity_step must be 0 or more, and only with a baseline"):
        DepthNoise(disparity_step=0.125)


def test_clear_objects_lose_the_requested_share_of_their_depth():
    z = np.full((100, 100), 1.0)
    clear = np.zeros_like(z, dtype=bool)
    clear[20:80, 20:80] = True
    noise = DepthNoise(sigma=0, transparent_dropout=0.6)
    lost = noise.apply(z, 580, np.random.default_rng(0), transparent=clear) == 0
    assert lost[clear].mean() == pytest.approx(0.6, abs=0.02) and not lost[~clear].any()


# ---- randomised looks --------------------------------------------------------------------------

def test_a_randomised_look_changes_the_image_but_no_grasp_outcome():
    r = AppearanceRandomisation(enabled=True, distractors=(3, 3), extra_lights=(2, 2))
    plain = box_scene()
    look = random_appearance(np.random.default_rng(4), plain.objects, r)
    assert look == random_appearance(np.random.default_rng(4), plain.objects, r)          # seeded
    assert len(look.distractors) == 3 and len(look.lights) == 2
    styled = dataclasses.replace(plain, appearance=look)
    camera = CameraConfig(image_size=(96, 96))
    benches = []
    for scene in (plain, styled):
        bench, rgb, depth = render(scene, camera)
        benches.append((bench, rgb))
    assert np.abs(benches[0][1].astype(int) - benches[1][1].astype(int)).mean() > 10
    grasp = WorldGrasp(0.0, 0.0, 0.012, 0.0, 0.08)
    results = [run_grasp(b, grasp, force=10.0, object_index=0, record=False) for b, _ in benches]
    assert results[0].outcome == results[1].outcome == "held"
    assert np.allclose(results[0].grip_force, results[1].grip_force)
    with pytest.raises(ValueError, match="appearance"):
        AppearanceRandomisation(exposure=(1.2, 0.8))


def test_the_table_fills_every_cornell_crop_around_the_objects():
    """The top of a 300 px crop centred on an object, under the jittered Cornell camera, meets the
    table plane inside the smallest table drawn (beyond it a crop would hold the floor, 0.75 m down,
    which no real Cornell crop does)."""
    from tvgd.sim.appearance import jitter_camera
    from tvgd.sim.scenes import WORKSPACE
    r = AppearanceRandomisation(enabled=True)
    rng = np.random.default_rng(0)
    halves, reach = [], []
    for _ in range(300):
        look = random_appearance(rng, box_scene().objects, r)
        halves.append(look.table_half)
        assert look.backdrop_distance >= look.table_half                  # the wall stands beyond the table
        camera = jitter_camera(rng, CAMERA_PRESETS["cornell"], r)
        xy = rng.uniform(-WORKSPACE, WORKSPACE, 2)
        col, row = camera.project([[*xy, 0.0]])[0]
        pose, k = camera.camera_to_world, camera.intrinsics
        for du, dv in ((-150, -150), (150, -150), (-150, 150), (150, 150)):   # the crop's corners
            ray = pose[:3, :3] @ np.array([(col + du - k[0, 2]) / k[0, 0], (row + dv - k[1, 2]) / k[1, 1], 1.0])
            assert ray[2] < 0                                               # looking down: the ray meets the table
            hit = pose[:3, 3] - ray * pose[2, 3] / ray[2]
            reach.append(np.abs(hit[:2]).max())
    assert max(reach) < min(halves)


def test_long_objects_lie_low_and_can_be_held_and_labels_take_their_own_jaw():
    from tvgd.sim.families import FAMILIES, long_family_object
    from tvgd.sim.grasp_dataset import SimDatasetSettings, grasp_rectangle, make_scene
    rng = np.random.default_rng(1)
    for family in ("wood", "thin_plastic"):             # a box family and a capsule family
        for _ in range(10):
            obj = long_family_object(rng, family)
            assert obj.shape in ("box", "capsule") and obj.material == family
            length = obj.size[0] if obj.shape == "box" else obj.size[1] + obj.size[0]
            width = obj.size[1] if obj.shape == "box" else obj.size[0]
            height = obj.size[2] if obj.shape == "box" else obj.size[0]
            assert 0.05 <= length <= 0.095 and width <= 0.03 and height <= 0.02 and length >= 1.6 * width
    assert long_family_object(rng, "felt").shape == "sphere"            # a tennis ball stays one
    assert set(FAMILIES["felt"].shapes) == {"sphere"}
    # a long printed-plastic box (16 x 4 x 2 cm) lies on the table and is held across its middle
    obj = dataclasses.replace(long_family_object(np.random.default_rng(3), "abs_plastic"), size=(0.08, 0.02, 0.01),
                              com_offset=(0.0, 0.0, 0.0))
    bench = Bench(Scene((PlacedObject(obj, (0.0, 0.0), tuple(yaw_quat(0.0))),)), BenchConfig(mesh_sdf=False))
    assert bench.object_top(0) == pytest.approx(0.02, abs=0.002)
    grasp = WorldGrasp(0.0, 0.0, 0.016, np.pi / 2, 0.07)               # opening across the 4 cm width
    assert run_grasp(bench, grasp, force=15.0, object_index=0, record=False).kept
    # the share of long objects is seeded with the scene; 0 keeps the objects every earlier build drew
    long_scene = [p.obj for p in make_scene(SimDatasetSettings(long_objects=1.0, seed=5), 0)[0].objects]
    plain = [p.obj for p in make_scene(SimDatasetSettings(seed=5), 0)[0].objects]
    assert long_scene == [p.obj for p in make_scene(SimDatasetSettings(long_objects=1.0, seed=5), 0)[0].objects]
    assert long_scene != plain
    # the label's jaw: the pads' width by default, or the one asked for (here 5 cm, top down from 0.5 m)
    assert grasp_rectangle(bench, grasp)[3] == pytest.approx(bench.config.camera.metres_to_pixels(0.02, 0.016))
    assert grasp_rectangle(bench, grasp, jaw=0.05)[3] == pytest.approx(bench.config.camera.metres_to_pixels(0.05, 0.016))
    wide, footprint = grasp_rectangle(bench, grasp, jaw=0.05), grasp_rectangle(bench, grasp)
    assert np.allclose(wide[0], footprint[0]) and wide[1:3] == pytest.approx(footprint[1:3])
    with pytest.raises(ValueError, match="label.jaw"):
        SimDatasetSettings(label_jaw=0.5)
    with pytest.raises(ValueError, match="long_objects"):
        SimDatasetSettings(long_objects=1.5)


# ---- mesh assets -------------------------------------------------------------------------------

def write_l_shaped_asset(folder: Path) -> Path:
    """An L of two boxes (cm units: a 10 x 2 x 3 bar and a 2 x 4 x 3 foot), scaled to metres by its URDF."""
    def box(lo, hi, offset):
        v = [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        faces = [(a, b, c) for q in quads for a, b, c in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
        return v, [tuple(i + offset for i in f) for f in faces]
    v1, f1 = box((-5, -1, 0), (5, 1, 3), 0)
    v2, f2 = box((3, 1.5, 0), (5, 5.5, 3), 8)              # a separate part, 5 mm from the bar
    folder.mkdir(parents=True)
    obj = folder / "ell.obj"
    obj.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v1 + v2) +
                   "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f1 + f2))
    (folder / "ell.urdf").write_text('<robot name="ell"><link name="l"><collision><geometry>'
                                     '<mesh filename="ell.obj" scale="0.01 0.01 0.01"/></geometry></collision>'
                                     '</link></robot>')
    return obj


def test_a_mesh_asset_is_converted_once_settles_and_can_be_grasped(tmp_path):
    pytest.importorskip("trimesh")
    from tvgd.sim.assets import build_mesh_library, load_mesh_library, random_mesh_object
    write_l_shaped_asset(tmp_path / "src" / "ell")
    library = build_mesh_library(tmp_path / "meshes.json", tmp_path / "src", workers=1, progress=False)
    parts = load_mesh_library(str(library))["ell/ell"]
    assert len(parts) == 2 and np.ptp(np.concatenate(parts), axis=0) == pytest.approx([0.1, 0.065, 0.03], abs=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(20):                                   # until the L lies flat (3 cm tall)
        obj = random_mesh_object(rng, library, "printed_part")
        if np.ptp(np.asarray(obj.vertices)[:, 2]) < 0.032:
            break
    assert obj.asset == "ell/ell" and len(obj.parts) == 2
    bench = Bench(Scene((PlacedObject(obj, (0.0, 0.0), tuple(yaw_quat(0.0))),)), BenchConfig(mesh_sdf=False))
    pos, _ = bench.object_pose(0)
    assert bench.object_top(0) == pytest.approx(np.ptp(np.asarray(obj.vertices)[:, 2]), abs=0.003)   # on the table
    # across the bar, at its middle: the bar's width along the opening axis
    bar = np.asarray(obj.parts[0]) if np.ptp(np.asarray(obj.parts[0])[:, :2], axis=0).max() > \
        np.ptp(np.asarray(obj.parts[1])[:, :2], axis=0).max() else np.asarray(obj.parts[1])
    long_axis = int(np.argmax(np.ptp(bar[:, :2], axis=0)))
    centre = bar.mean(axis=0)
    yaw = np.pi / 2 if long_axis == 0 else 0.0
    grasp = WorldGrasp(float(pos[0] + centre[0]), float(pos[1] + centre[1]), 0.015, yaw, 0.06)
    result = run_grasp(bench, grasp, force=15.0, object_index=0, record=False)
    assert result.kept, result.outcome
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(DataFormatError, match="not a tvgd mesh library"):
        load_mesh_library(str(bad))
    with pytest.raises(FileNotFoundError, match="mesh library not found"):
        load_mesh_library(str(tmp_path / "missing.json"))


# ---- a Cornell-like build ----------------------------------------------------------------------

@pytest.mark.slow
def test_a_cornell_like_build_has_dense_labels_and_goes_through_the_cornell_builder(tmp_path):
    pytest.importorskip("trimesh")
    from tvgd.datasets import BuildSettings, GraspH5Dataset, build_grasp_dataset
    from tvgd.io.cornell import read_cornell_rectangles
    from tvgd.sim.assets import build_mesh_library
    from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset, dataset_summary
    write_l_shaped_asset(tmp_path / "src" / "ell")
    library = build_mesh_library(tmp_path / "meshes.json", tmp_path / "src", workers=1, progress=False)
    s = SimDatasetSettings(n_scenes=3, seed=2, objects_per_scene=(1, 2), candidates_per_object=6, force_tolerance=0.1,
                           camera=camera_preset("cornell"), depth_noise=STRUCTURED_LIGHT,
                           appearance=AppearanceRandomisation(enabled=True), mesh_library=str(library), mesh_objects=0.5)
    out = build_sim_grasp_dataset(tmp_path / "sim", s, workers=2, progress=False)
    summary = dataset_summary(out)
    assert summary["graspable_objects"] >= 3 and summary["positives_per_graspable_object"]["mean"] >= 2.5
    positives = sum(len(read_cornell_rectangles(p)[0]) for p in (out / "01").glob("pcd*cpos.txt"))
    assert positives == summary["held"] + summary["slipped"]
    meta = json.loads((out / "meta" / "pcd0100.json").read_text())
    assert {"appearance", "exposure"} <= set(meta) and meta["camera"]["tilt"] != 50.0     # the jittered pose
    assert any(o["asset"] == "ell/ell" for p in (out / "meta").glob("*.json")
               for o in json.loads(p.read_text())["objects"])
    # the same seed builds the same files
    again = build_sim_grasp_dataset(tmp_path / "again", s, workers=1, progress=False)
    for f in sorted(p for p in (out / "01").rglob("*") if p.is_file()):
        assert f.read_bytes() == (again / f.relative_to(out)).read_bytes(), f.name
    # and it is a Cornell folder: the real-data builder reads it with its default crop
    h5 = build_grasp_dataset(out, tmp_path / "sim.h5", BuildSettings(output_size=224), workers=1, progress=False)
    ds = GraspH5Dataset(h5)
    assert len(ds) == len(list((out / "01").glob("pcd*r.png"))) and ds.file["depth"].shape[1:] == (224, 224)


def test_a_pybullet_random_urdf_converts_and_settles_when_pybullet_is_installed():
    pytest.importorskip("trimesh")
    pytest.importorskip("pybullet_data", reason="pybullet (the 'assets' extra) is not installed")
    from tvgd.sim.assets import convert_mesh, random_urdfs_folder
    converted = convert_mesh(random_urdfs_folder() / "000" / "000.obj")
    assert converted["scale"] == 0.015 and len(converted["parts"]) >= 2      # the URDF's scale, several pieces
    every = np.concatenate([np.asarray(p) for p in converted["parts"]])
    assert 0.03 < np.ptp(every, axis=0).max() < 0.2                          # a graspable size, in metres
    parts = tuple(tuple(map(tuple, p)) for p in converted["parts"])
    obj = SimObject("mesh", tuple(np.abs(every).max(axis=0)), mass=0.1, friction=0.8,
                    vertices=tuple(map(tuple, every)), parts=parts)
    bench = Bench(Scene((PlacedObject(obj, (0.0, 0.0)),)), BenchConfig(mesh_sdf=False))
    before = bench.object_pose(0)[0]
    bench.reset()
    from tvgd.sim import mujoco
    mujoco.mj_step(bench.model, bench.data, nstep=250)                      # 0.5 s more: it stays put
    assert np.linalg.norm(bench.object_pose(0)[0] - before) < 0.003 and bench.object_top(0) > 0.01


def test_build_sim_grasp_dataset_cli_with_the_cornell_camera_and_random_looks(tmp_path):
    import subprocess
    import sys
    repo = Path(__file__).resolve().parents[1]
    common = [sys.executable, "data_tools/build_sim_grasp_dataset.py", "n_scenes=1", "seed=1", "camera=cornell",
              "candidates_per_object=2", "force_tolerance=0.2", "objects_per_scene=[1,1]", "progress=false", "preview=0"]
    out = subprocess.run(common + ["appearance.enabled=true", f"out={tmp_path / 'd'}", f"hydra.run.dir={tmp_path / 'r'}"],
                         cwd=repo, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    settings = json.loads((tmp_path / "d" / "sim_settings.json").read_text())
    assert settings["camera"] == {**dataclasses.asdict(CAMERA_PRESETS["cornell"]), "image_size": [480, 640],
                                  "target": [0.0, 0.0]}
    assert settings["depth_noise"] == dataclasses.asdict(STRUCTURED_LIGHT) and settings["appearance"]["enabled"]
    meta = json.loads((tmp_path / "d" / "meta" / "pcd0100.json").read_text())
    assert "labels_per_object" in out.stdout and len(meta["grasps"]) == 2
    bad = subprocess.run(common + ["camera.tilt=85", f"out={tmp_path / 'e'}", f"hydra.run.dir={tmp_path / 'r2'}"],
                         cwd=repo, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "camera tilt must be in [0, 80) degrees" in bad.stdout + bad.stderr
    assert "Traceback" not in bad.stderr


def test_the_readme_recipe_builds_the_data_the_benchmark_reports():
    """The documented CPU recipe command (docs/sim-data.md) and benchmarks/sim_to_real.py's recipe
    are the same settings."""
    import importlib.util
    import re
    import shlex
    import sys
    from hydra import compose, initialize_config_dir
    repo = Path(__file__).resolve().parents[1]
    readme = (repo / "docs" / "sim-data.md").read_text()
    command = re.search(r"python data_tools/build_sim_grasp_dataset\.py out=data/sim_recipe (.*?)\n  python",
                        readme, re.S).group(1).replace("\\\n", " ")
    overrides = shlex.split(command)
    sys.path.insert(0, str(repo / "benchmarks"))
    try:
        from sim_to_real import recipe_settings
    finally:
        sys.path.remove(str(repo / "benchmarks"))
    spec = importlib.util.spec_from_file_location("build_sim_cli", repo / "data_tools" / "build_sim_grasp_dataset.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("build_sim_grasp_dataset", overrides=overrides + ["out=x"])
    assert cli.settings_from_config(cfg) == recipe_settings(200)
