"""Simulated data for grasp detection on real images: the stereo depth camera, the antipodal label
rule against the physics lift, the builder with both, and the documented recipe's commands."""

import json
import re
import shlex
import subprocess
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from tvgd.errors import SettingsError
from tvgd.sim.antipodal import antipodal_check
from tvgd.sim.appearance import AppearanceRandomisation
from tvgd.sim.bench import Bench, BenchConfig
from tvgd.sim.camera import camera_preset
from tvgd.sim.episodes import WorldGrasp
from tvgd.sim.grasp_dataset import (SimDatasetSettings, build_sim_grasp_dataset, dataset_summary, label_scene_antipodal,
                                    make_scene)
from tvgd.sim.mjcf import PlacedObject, Scene
from tvgd.sim.objects import SimObject
from tvgd.sim.stereo import StereoDepth

REPO = Path(__file__).resolve().parents[1]
FOCAL = 580.0                       # the Cornell camera's focal length, px


def test_stereo_depth_of_a_plane_is_its_distance_within_the_stated_accuracy():
    camera = StereoDepth(inpaint=False)
    for z in (0.7, 1.1, 1.6):
        depth = camera.apply(np.full((120, 200), z, np.float32), FOCAL, np.random.default_rng(0))
        measured = depth[depth > 0]
        assert measured.size > 0.95 * depth.size                     # a lit, grey plane in range: measured
        # one 1/8 px disparity step and the matcher's sub-pixel bias (1/4 px): 10 mm at 1.1 m
        accuracy = camera.depth_accuracy(z, FOCAL)
        assert abs(np.median(measured) - z) <= accuracy
        assert np.mean(np.abs(measured - z) <= 1.5 * accuracy) > 0.9


def test_a_raised_box_shadows_the_table_on_the_side_the_baseline_predicts():
    camera = StereoDepth(inpaint=False)
    z = np.full((160, 320), 1.0, np.float32)
    z[50:110, 140:200] = 0.9                                         # a box 10 cm nearer than the table
    depth = camera.apply(z, FOCAL, np.random.default_rng(1))
    shadow = FOCAL * camera.baseline * (1 / 0.9 - 1 / 1.0)           # the projector sits at +x: 4.8 px on the left
    rows = slice(60, 100)
    left = (depth[rows, 125:140] == 0).mean(axis=0)
    right = (depth[rows, 200:215] == 0).mean(axis=0)
    assert left[-int(shadow) + 1:].mean() > 0.8                     # the columns just left of the box: lost
    assert left[:5].mean() < 0.1 and right.mean() < 0.1              # far from it, and on its right: measured
    assert abs(np.median(depth[60:100, 150:190]) - 0.9) <= camera.depth_accuracy(0.9, FOCAL)


def test_dark_surfaces_return_too_little_pattern_and_holes_are_inpainted_when_asked():
    z = np.full((100, 160), 1.0, np.float32)
    dark = np.full((100, 160, 3), 8, np.uint8)
    lost = StereoDepth(inpaint=False).apply(z, FOCAL, np.random.default_rng(0), dark)
    assert (lost == 0).mean() > 0.5
    rgb = np.full((100, 160, 3), 180, np.uint8)
    rgb[:, 60:100] = 8                                               # a dark stripe on a light table
    filled = StereoDepth().apply(z, FOCAL, np.random.default_rng(0), rgb)
    assert (filled > 0).all() and abs(np.median(filled[:, 60:100]) - 1.0) < 0.01


def test_stereo_depth_is_seeded_and_its_settings_are_checked():
    z = np.full((64, 128), 1.2, np.float32)
    a, b = (StereoDepth().apply(z, FOCAL, np.random.default_rng(5)) for _ in range(2))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(SettingsError, match="block_size"):
        StereoDepth(block_size=8)
    with pytest.raises(SettingsError, match="depth_range"):
        StereoDepth(depth_range=(2.0, 1.0))


def _box_bench(*extra):
    box = SimObject("box", (0.06, 0.02, 0.02), mass=0.1, friction=0.8)
    objects = (PlacedObject(box, (0.0, 0.0)),) + tuple(extra)
    return Bench(Scene(objects), BenchConfig(mesh_sdf=False))


def test_the_antipodal_rule_tells_apart_grasps_it_can_judge_from_rays():
    bench = _box_bench()
    z = bench.object_top(0) - 0.015
    across = WorldGrasp(0.02, 0.0, z, np.pi / 2, 0.08)              # across the 4 cm side, off centre along it
    assert antipodal_check(bench, across, 0) == "antipodal"
    assert antipodal_check(bench, replace(across, x=0.12), 0) == "miss"             # beside the box
    assert antipodal_check(bench, WorldGrasp(0.0, 0.0, z, 0.0, 0.2), 0) == "too_wide"
    # a closing direction 50 degrees off the faces' normals: outside a friction cone of atan(0.8) = 39 degrees
    assert antipodal_check(bench, WorldGrasp(0.0, 0.0, z, np.pi / 2 + np.deg2rad(50), 0.1), 0) == "slides"
    # a second box under a finger's back (the finger comes down at y = 0.04-0.044 m), clear of the pads' rays
    other = PlacedObject(SimObject("box", (0.02, 0.02, 0.03), mass=0.1, friction=0.8), (0.02, 0.062))
    assert antipodal_check(_box_bench(other), across, 0) == "finger_blocked"


def test_the_antipodal_labels_agree_with_the_physics_lift_on_fixed_bench_scenes():
    """Every candidate of 8 fixed scenes also executed on the bench: the rule agrees with the
    physics on 80% of them or more (86% measured), and what it calls antipodal nearly always holds."""
    settings = SimDatasetSettings(objects_per_scene=(1, 2), long_objects=0.3, procedural_objects=0.5,
                                  label_rule="antipodal", verify_share=1.0, candidates_per_object=8)
    rule, lift = [], []
    for index in range(8):
        scene, rng = make_scene(settings, index)
        for record in label_scene_antipodal(Bench(scene, settings.bench_config()), rng, settings):
            rule.append(record["verdict"] == "antipodal")
            lift.append(record["positive"])
    rule, lift = np.array(rule), np.array(lift)
    assert len(rule) >= 80
    assert np.mean(rule == lift) >= 0.8
    assert lift[rule].mean() >= 0.9


def test_a_stereo_antipodal_dataset_builds_resumes_and_counts_the_rule_against_the_lift(tmp_path):
    settings = SimDatasetSettings(n_scenes=3, objects_per_scene=(1, 1), camera=camera_preset("cornell"),
                                  depth_camera="stereo", appearance=AppearanceRandomisation(
                                      enabled=True, procedural_textures=1.0, border_distractors=(1, 2)),
                                  procedural_objects=1.0, label_rule="antipodal", verify_share=0.5, label_jaw=0.055)
    out = build_sim_grasp_dataset(tmp_path / "sim", settings, workers=1, progress=False)
    summary = dataset_summary(out)
    assert summary["scenes"] == 3 and summary["rule_vs_lift"]["executed"] > 0
    assert sum(summary["rule_verdicts"].values()) == 3 * settings.candidates_per_object
    meta = json.loads((out / "meta" / "pcd0100.json").read_text())
    assert meta["label_rule"] == "antipodal" and meta["depth_camera"] == "stereo"
    assert meta["objects"][0]["asset"].startswith("procedural:")
    assert not (out / "01" / "tactile").exists()                     # grasp-only labels: no force files
    images = sorted((out / "01").glob("pcd*d.tiff"))
    assert images
    before = [p.stat().st_mtime_ns for p in images]
    build_sim_grasp_dataset(out, settings, workers=1, progress=False)   # done: nothing is built again
    assert [p.stat().st_mtime_ns for p in images] == before


def test_a_folder_built_before_a_nested_setting_existed_still_resumes(tmp_path):
    settings = SimDatasetSettings(n_scenes=1, objects_per_scene=(1, 1), appearance=AppearanceRandomisation(enabled=True))
    out = build_sim_grasp_dataset(tmp_path / "sim", settings, workers=1, progress=False)
    held = json.loads((out / "sim_settings.json").read_text())
    for key in ("procedural_textures", "border_distractors", "border_ring"):
        del held["appearance"][key]                                  # as an older build wrote it
    del held["stereo"]
    (out / "sim_settings.json").write_text(json.dumps(held))
    build_sim_grasp_dataset(out, replace(settings, n_scenes=2), workers=1, progress=False)
    assert (out / "meta" / "pcd0101.json").is_file()


def _recipe_commands() -> list[list[str]]:
    """The CPU recipe's three commands as docs/sim-data.md gives them."""
    text = (REPO / "docs" / "sim-data.md").read_text()
    block = re.search(r"<!-- sim-only recipe -->\n```bash\n(.*?)```", text, re.S).group(1)
    commands = [shlex.split(c.replace("\\\n", " ")) for c in re.split(r"\n(?=python )", block.strip())]
    return [c[:c.index("#")] if "#" in c else c for c in commands]


def test_the_documented_recipe_is_the_benchmarks_recipe():
    import importlib.util
    from hydra import compose, initialize_config_dir
    build, _, _ = _recipe_commands()
    assert build[:2] == ["python", "data_tools/build_sim_grasp_dataset.py"]
    spec = importlib.util.spec_from_file_location("build_sim_cli", REPO / "data_tools" / "build_sim_grasp_dataset.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("build_sim_grasp_dataset", overrides=build[2:])
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from sim_only import sim_only_settings
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    ours = cli.settings_from_config(cfg)
    assert ours == sim_only_settings(ours.n_scenes)


@pytest.mark.slow
def test_the_recipe_commands_run_end_to_end_at_a_tiny_size(tmp_path):
    build, h5, train = _recipe_commands()
    data = tmp_path / "sim"
    h5_path = tmp_path / "sim.h5"

    def tiny(command: list[str]) -> list[str]:
        out = []
        for arg in command:
            key, _, value = arg.partition("=")
            value = {"n_scenes": "3", "trainer.max_steps": "2", "out": str(data), "root": str(data)}.get(key, value)
            if key in ("data.path",) or (key == "out" and command is h5):
                value = str(h5_path)
            out.append(f"{key}={value}" if _ else arg)
        return out + [f"hydra.run.dir={tmp_path / command[1].replace('/', '_')}"]
    env = {"MUJOCO_GL": "egl", "PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin"}
    for command in (build, h5, train + ["trainer.accelerator=cpu", "trainer.compile=false",
                                        f"paths.output_dir={tmp_path / 'run'}", "data.val_fraction=0.34"]):
        args = tiny(command)
        r = subprocess.run([sys.executable] + args[1:], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
    assert h5_path.is_file() and list((tmp_path / "run").rglob("last.ckpt"))


def test_a_stereo_folder_resumes_whatever_its_unused_depth_noise_says(tmp_path):
    from tvgd.errors import DataFormatError
    from tvgd.sim.depth_noise import STRUCTURED_LIGHT
    settings = SimDatasetSettings(n_scenes=1, objects_per_scene=(1, 1), camera=camera_preset("cornell"),
                                  depth_camera="stereo", label_rule="antipodal", verify_share=0.0)
    out = build_sim_grasp_dataset(tmp_path / "sim", settings, workers=1, progress=False)
    # the stereo camera does not read depth_noise: the same images, so the folder grows
    build_sim_grasp_dataset(out, replace(settings, n_scenes=2, depth_noise=STRUCTURED_LIGHT), workers=1, progress=False)
    assert (out / "meta" / "pcd0101.json").is_file()
    with pytest.raises(DataFormatError, match="built with other settings"):   # what it reads still counts
        build_sim_grasp_dataset(out, replace(settings, stereo=StereoDepth(block_size=11)), workers=1, progress=False)
