"""The grasp-height method: patches, the depth heuristic, transparent objects in depth, the soft-gel
tactile image, the dataset, the VAE file, the regressor study and the experiments end to end."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tvgd.sim.episodes import OUTCOMES
from tvgd.height.patches import HEIGHT_UNIT, ImageGrasp, grasp_patch, initial_height, strip_heights

REPO = Path(__file__).resolve().parents[1]


def scene_images(size=64, seed=0):
    """A random-coloured image and a height map with a 3 cm box and a slope."""
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (size, size, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:size, 0:size]
    height = 0.0005 * xx + 0.0002 * yy
    height[20:40, 24:44] += 0.03
    return rgb, height.astype(np.float32)


def rotate_grasp_90(g: ImageGrasp, width: int) -> ImageGrasp:
    """The grasp in the image ``np.rot90`` turns: (x, y) -> (y, W - 1 - x), directions turn by -90 degrees."""
    x, y = g.center
    return ImageGrasp((y, width - 1 - x), g.angle - np.pi / 2, g.opening, g.jaw)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, -65.0])
def test_patch_is_the_same_when_scene_and_grasp_turn_together(angle_deg):
    rgb, height = scene_images()
    g = ImageGrasp((33.0, 29.0), np.deg2rad(angle_deg), 20.0, 8.0)
    patch = grasp_patch(rgb, height, g, crop=24, metres_per_pixel=0.002, size=16)
    assert patch.shape == (7, 16, 16) and patch.dtype == np.float32
    turned = grasp_patch(np.rot90(rgb).copy(), np.rot90(height).copy(), rotate_grasp_90(g, 64), crop=24,
                         metres_per_pixel=0.002, size=16)
    np.testing.assert_allclose(turned, patch, atol=2e-3)
    # and a different grasp angle gives a different patch
    other = grasp_patch(rgb, height, ImageGrasp(g.center, g.angle + 0.6, 20.0, 8.0), 24, 0.002, 16)
    assert np.abs(other - patch).max() > 0.1


def test_patch_channels_are_colour_height_and_normals_in_the_grasp_frame():
    size = 48
    yy, xx = np.mgrid[0:size, 0:size]
    height = (0.01 + 0.001 * xx).astype(np.float32)           # rises 1 mm per pixel along +x
    rgb = np.full((size, size, 3), 200, np.uint8)
    g = ImageGrasp((24.0, 24.0), 0.0, 10.0, 5.0)
    p = grasp_patch(rgb, height, g, crop=16, metres_per_pixel=0.002, size=16)   # 1 mm over 2 mm: slope 0.5
    np.testing.assert_allclose(p[:3], 200 / 255, atol=1e-5)
    assert p[3, 8, 8] == pytest.approx((0.01 + 0.001 * 24) / HEIGHT_UNIT, abs=0.02)
    expected = np.array([-0.5, 0.0, 1.0]) / np.hypot(0.5, 1.0)
    np.testing.assert_allclose(p[4:, 8, 8], expected, atol=1e-3)
    # a grasp turned by 90 degrees sees the slope across its opening instead
    q = grasp_patch(rgb, height, ImageGrasp((24.0, 24.0), np.pi / 2, 10.0, 5.0), 16, 0.002, 16)
    np.testing.assert_allclose(q[4:, 8, 8], [0.0, 0.5 / np.hypot(0.5, 1.0), 1 / np.hypot(0.5, 1.0)], atol=1e-3)


def test_initial_height_is_the_strips_top_minus_the_grasp_depth_with_a_floor():
    height = np.zeros((60, 60), np.float32)
    height[25:35, 10:50] = 0.05                      # a bar along x
    height[5:8, 5:8] = 0.2                           # something tall outside the strip
    across = ImageGrasp((30.0, 30.0), np.pi / 2, 20.0, 6.0)     # the strip runs along y over the bar
    assert strip_heights(height, across).max() == pytest.approx(0.05)
    assert initial_height(height, across, grasp_depth=0.01, lowest=0.02) == pytest.approx(0.04)
    # nothing in the strip (a clear object the camera sees through): the floor
    assert initial_height(np.zeros((60, 60)), across, 0.01, 0.024) == pytest.approx(0.024)
    with pytest.raises(ValueError, match="2-D"):
        initial_height(np.zeros((4, 4, 3)), across, 0.01, 0.02)


def test_depth_sees_the_table_through_a_transparent_object():
    from tvgd.height.objects import height_object
    from tvgd.sim.bench import Bench, BenchConfig, CameraConfig, PlacedObject, Scene
    from tvgd.sim.render import SceneRenderer
    rng = np.random.default_rng(0)
    clear, opaque = height_object(rng, "clear_box"), height_object(rng, "carton")
    assert clear.transparent and not opaque.transparent
    config = BenchConfig(camera=CameraConfig(image_size=(64, 64)))
    for backend in ("auto", "raycast"):
        with SceneRenderer((64, 64), backend=backend) as renderer:
            views = {}
            for name, obj in (("clear", clear), ("opaque", opaque), ("empty", None)):
                objects = (PlacedObject(obj, (0.0, 0.0)),) if obj else (PlacedObject(opaque, (0.25, 0.25)),)
                views[name] = renderer.render(Bench(Scene(objects), config))
        centre = (32, 32)
        assert views["opaque"][1][centre] < 0.75 - 0.02                  # the carton's top
        assert views["clear"][1][centre] == pytest.approx(0.75, abs=1e-3)  # the table behind the clear box
        # ... while its colour shows
        assert np.abs(views["clear"][0][centre].astype(int) - views["empty"][0][centre].astype(int)).sum() > 10


def test_a_flat_press_over_the_whole_pad_shows_at_the_gels_frame():
    from tvgd.tactile import ContactArea, optical_tactile_image
    from tvgd.tactile.optical import background_image, gel_indentation
    pressure = np.full((16, 16), 1.0e4)                          # 10 kPa everywhere
    img = optical_tactile_image(gel_indentation(pressure), (240, 320))
    base = (background_image((240, 320)) * 255).astype(np.uint8)
    e = ContactArea(base, relative=0.15)(img)
    assert e is not None and e.area > 0.6 * 240 * 320
    half = pressure.copy()
    half[:8] = 0                                                # only the lower half of the pad touches
    e_half = ContactArea(base, relative=0.15)(optical_tactile_image(gel_indentation(half), (240, 320)))
    assert e_half is not None and 0.3 < e_half.area / e.area < 0.75 and e_half.center[1] > 120
    assert gel_indentation(np.array([-5.0, 1e9])).tolist() == [0.0, 0.0015]


def test_best_height_is_the_largest_combined_contact():
    from tvgd.height.dataset import best_height
    eps = np.array([[0, 0], [100, 50], [120, 10], [0, 0]])
    assert best_height(eps) == 1
    assert best_height(np.zeros((5, 2))) == -1


HELD, SLIPPED, DROPPED, COLLIDED = (OUTCOMES.index(o) for o in ("held", "slipped", "dropped", "collided"))


def test_the_label_ignores_heights_that_dropped():
    from tvgd.height.dataset import height_label
    offsets = (0.02, 0.01, 0.0, -0.01, -0.02)
    outcome = np.array([DROPPED, HELD, HELD, DROPPED, COLLIDED])
    eps = np.array([[0, 0], [300, 300], [100, 100], [900, 900], [0, 0]])   # the largest epsilon dropped
    assert height_label(offsets, outcome, eps, "held") == (1, pytest.approx(0.01))
    assert height_label(offsets, outcome, eps, "argmax") == (3, pytest.approx(-0.01))   # the paper's rule
    # a toss-up between two held heights: their epsilon-weighted mean; a far weaker neighbour is left out
    outcome = np.array([DROPPED, HELD, HELD, HELD, SLIPPED])
    eps = np.array([[0, 0], [100, 100], [500, 500], [480, 480], [990, 990]])
    best, label = height_label(offsets, outcome, eps, "held")
    assert best == 2 and label == pytest.approx((0.0 * 1000 - 0.01 * 960) / 1960)
    # no height held: no label; held without any ellipse: the held heights alike
    assert height_label(offsets, np.full(5, DROPPED), eps, "held")[0] == -1
    assert np.isnan(height_label(offsets, np.full(5, DROPPED), eps, "held")[1])
    zero = np.zeros((5, 2))
    assert height_label(offsets, np.array([DROPPED, HELD, HELD, DROPPED, DROPPED]), zero, "held")[1] == \
        pytest.approx(0.005)
    with pytest.raises(ValueError, match="label must be one of"):
        height_label(offsets, outcome, eps, "mean")


def small_settings(**kw):
    from tvgd.height.dataset import HeightDatasetSettings
    base = dict(objects=("brick", "fruit"), n_scenes=4, candidates_per_scene=1, image_size=(96, 96), pad_grid=(8, 8))
    return HeightDatasetSettings(**{**base, **kw})


def test_dataset_build_is_deterministic_and_refuses_other_settings(tmp_path):
    from tvgd.height.dataset import build_height_dataset, load_height_dataset
    from tvgd.io import DataFormatError
    s = small_settings()
    a = load_height_dataset(build_height_dataset(tmp_path / "a.h5", s, workers=2, progress=False))
    b = load_height_dataset(build_height_dataset(tmp_path / "b.h5", s, workers=1, progress=False))
    assert len(a) == 4 and a.patch.shape == (4, 7, 32, 32) and a.epsilon.shape == (4, 5, 2)
    for key in ("patch", "heights", "outcome", "epsilon", "best", "z_initial"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert list(a.object) == ["brick", "fruit", "brick", "fruit"]
    np.testing.assert_allclose(a.heights - a.z_initial[:, None], np.tile(s.offsets, (4, 1)), atol=1e-6)
    from tvgd.height.dataset import height_label
    for k in range(len(a)):            # the label of the heights that held, by default
        assert (a.best[k], a.target[k]) == pytest.approx(height_label(s.offsets, a.outcome[k], a.epsilon[k]),
                                                         nan_ok=True)
        if a.best[k] >= 0:
            assert a.outcome[k, a.best[k]] == HELD
    argmax = load_height_dataset(tmp_path / "a.h5", label="argmax")   # relabelled from the stored sweeps
    for k in range(len(a)):            # the paper's label: the offset of the largest epsilon
        if argmax.best[k] >= 0:
            assert argmax.target[k] == pytest.approx(s.offsets[argmax.best[k]])
            assert argmax.epsilon[k, argmax.best[k]].sum() == argmax.epsilon[k].sum(axis=1).max()
    with pytest.raises(DataFormatError, match="other settings"):
        build_height_dataset(tmp_path / "a.h5", small_settings(grip_force=7.0))
    with pytest.raises(ValueError, match="contact_area must map ContactArea parameters"):
        small_settings(contact_area={"relatve": 0.1})
    with pytest.raises(FileNotFoundError, match="build_height_dataset"):
        load_height_dataset(tmp_path / "missing.h5")


def test_vae_file_round_trip_and_refusal(tmp_path):
    import torch
    from safetensors.torch import save_file

    from tvgd.io import DataFormatError
    from tvgd.models.patch_vae import PatchVAE, load_patch_vae, save_patch_vae
    torch.manual_seed(0)
    vae = PatchVAE(latent=4, width=8).eval()
    x = torch.rand(3, 7, 32, 32)
    path = save_patch_vae(vae, tmp_path / "vae.safetensors")
    again = load_patch_vae(path)
    torch.testing.assert_close(again.encode(x)[0], vae.encode(x)[0])
    assert again(x)[0].shape == x.shape
    save_file({"w": torch.zeros(1)}, str(tmp_path / "other.safetensors"))
    with pytest.raises(DataFormatError, match="not a patch VAE"):
        load_patch_vae(tmp_path / "other.safetensors")


def test_regressor_study_learns_a_learnable_target_and_beats_the_mean():
    from tvgd.height.regression import regressor_study
    rng = np.random.default_rng(0)
    x = rng.normal(size=(120, 3))
    y = 0.01 * (1.5 * x[:, 0] - 0.5 * x[:, 1])                   # corrections in metres, about +-2 cm
    groups = np.repeat(np.arange(40), 3)
    study = regressor_study(x, y, groups, names=("linear", "svr"), folds=4, workers=1, progress=False)
    assert study["mean"]["linear"] < 1e-8
    assert study["mean"]["svr"] < 0.5 * study["baseline"]["mean"]
    assert len(study["folds"]) == 8
    # the nested choice: in each fold the regressor with the lower inner-CV MAE, scored on that fold
    for c in study["nested"]["folds"]:
        rows = {r["regressor"]: r for r in study["folds"] if r["fold"] == c["fold"]}
        assert c["chosen"] == min(rows, key=lambda n: rows[n]["inner_mae"]) and c["mae"] == rows[c["chosen"]]["mae"]
    assert {c["chosen"] for c in study["nested"]["folds"]} == {"linear"}       # the target is linear
    assert study["nested"]["mean"] == pytest.approx(study["mean"]["linear"])
    with pytest.raises(ValueError, match="at least 4 scenes"):
        regressor_study(x[:6], y[:6], groups[:6], names=("linear",), folds=4)


def run(*args):
    return subprocess.run([sys.executable, *map(str, args)], cwd=REPO, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_the_experiments_run_end_to_end_on_a_tiny_dataset(tmp_path):
    data = tmp_path / "h.h5"
    common = ["data.objects=[brick,fruit]", "data.n_scenes=8", "data.candidates_per_scene=1", "data.image_size=[96,96]",
              "data.pad_grid=[8,8]", "progress=false"]
    r = run("data_tools/build_height_dataset.py", f"out={data}", *[c.removeprefix("data.") for c in common],
            f"hydra.run.dir={tmp_path / 'build'}")
    assert r.returncode == 0, r.stderr
    assert '"grasps": 8' in r.stdout
    # the VAE's own patches: other objects, another seed, no grasps
    vae_data = tmp_path / "v.h5"
    r = run("data_tools/build_height_dataset.py", f"out={vae_data}", "objects=[card,toy]", "sweep=false", "seed=2000",
            *[c.removeprefix("data.") for c in common[1:]], f"hydra.run.dir={tmp_path / 'build_vae'}")
    assert r.returncode == 0, r.stderr
    r = run("train.py", "+experiment=height_vae", f"data.path={vae_data}", "trainer.max_epochs=2", "vae.latent=4",
            "vae.width=8", "trainer.enable_progress_bar=false", f"hydra.run.dir={tmp_path / 'vae'}")
    assert r.returncode == 0, r.stderr
    # a VAE of the study's own scenes is refused
    r = run("train.py", "+experiment=height_vae", f"data.path={data}", "trainer.max_epochs=1", "vae.latent=4",
            "vae.width=8", "trainer.enable_progress_bar=false", f"hydra.run.dir={tmp_path / 'vae_same'}")
    assert r.returncode == 0, r.stderr
    same = run("train.py", "+experiment=height_regressor", f"data.path={data}",
               f"vae_path={tmp_path / 'vae_same' / 'vae.safetensors'}", f"hydra.run.dir={tmp_path / 'reg_same'}")
    assert same.returncode == 2 and "trained on objects of this study" in same.stdout + same.stderr
    vae = tmp_path / "vae" / "vae.safetensors"
    assert vae.is_file() and list((tmp_path / "vae" / "tensorboard").glob("events.*"))
    r = run("train.py", "+experiment=height_regressor", f"data.path={data}", f"vae_path={vae}",
            "regressors=[linear,svr]", "evaluation.scenes_per_object=1", "evaluation.candidates_per_scene=1",
            "evaluation.seen=[brick]", "evaluation.difficult=[thin_plate]", "progress=false",
            f"hydra.run.dir={tmp_path / 'reg'}")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "reg"
    metrics = json.loads((out / "metrics.json").read_text())
    for name in ("linear", "svr"):
        per_fold = metrics["regressors"][name]["mae_m_per_fold"]
        assert len(per_fold) == 4 and metrics["regressors"][name]["mae_m_mean"] == pytest.approx(np.mean(per_fold))
        # the file holds metres, the table shows cm
        assert f"| {name} | " + " | ".join(f"{100 * v:.3f}" for v in per_fold) in (out / "regressors.md").read_text()
    assert metrics["grasps"] + metrics["no_label"] == 8 and metrics["label"] == "held"
    assert (out / "corrections.md").is_file() and "calibrated_grasp_depth_m" in metrics["heuristic_calibration"]
    # known answer, from the dataset file alone: the constant baseline's error per scene-grouped
    # fold is the test targets' mean distance from the training targets' median, in metres
    from tvgd.height.dataset import load_height_dataset
    from tvgd.height.regression import outer_folds
    d = load_height_dataset(data)
    usable = np.isfinite(d.target)
    target, scene = d.target[usable], d.scene[usable]
    expected = [float(np.abs(target[te] - np.median(target[tr])).mean()) for tr, te in outer_folds(scene, 4, 0)]
    np.testing.assert_allclose(metrics["baseline_mae_m"]["folds"], expected, rtol=1e-6)
    evaluation = json.loads((out / "evaluation.json").read_text())
    assert [g["object"] for g in evaluation["grasps"]] == ["brick", "thin_plate"]
    assert set(evaluation["groups"]) == {"ordinary", "difficult"}
    assert all(g["oracle"] in OUTCOMES for g in evaluation["grasps"])
    for name in ("epsilon_boxplot.png", "regressor_folds.png", "height_corrector.skops", "epsilon_validation.md"):
        assert (out / name).is_file(), name
    bad = run("train.py", "+experiment=height_regressor", f"data.path={data}", f"vae_path={tmp_path / 'none'}",
              f"hydra.run.dir={tmp_path / 'bad'}")
    assert bad.returncode == 2 and "train one with python train.py +experiment=height_vae" in bad.stdout + bad.stderr
    assert "Traceback" not in bad.stderr
    missing = run("train.py", "+experiment=height_regressor", f"data.path={data}", f"hydra.run.dir={tmp_path / 'bad2'}")
    assert missing.returncode == 2 and "vae_path must be given" in missing.stdout + missing.stderr


def test_the_height_corrector_is_an_sklearn_estimator_that_saves_and_cross_validates(tmp_path):
    from sklearn.model_selection import GroupKFold, cross_val_score

    from tvgd.height.corrector import encode, load_height_corrector, make_height_corrector, save_height_corrector
    from tvgd.height.regression import make_regressor
    from tvgd.models.patch_vae import PatchVAE
    rng = np.random.default_rng(0)
    vae = PatchVAE(channels=7, size=8, latent=3, width=4).eval()
    patches = rng.normal(size=(24, 7, 8, 8)).astype(np.float32)
    target = rng.normal(0, 0.01, 24).astype(np.float32)             # metres, as the datasets hold it
    # the same as encoding, regressing in cm and dividing by 100 by hand
    regressor = make_regressor("linear", inner_folds=2).fit(encode(vae, patches), 100.0 * target).best_estimator_
    corrector = make_height_corrector(vae, regressor).fit(patches, target)
    expected = regressor.predict(encode(vae, patches)) / 100.0
    np.testing.assert_array_equal(corrector.predict(patches), expected)
    loaded = load_height_corrector(save_height_corrector(corrector, tmp_path / "corrector.skops"))
    np.testing.assert_array_equal(loaded.predict(patches), corrector.predict(patches))
    scores = cross_val_score(make_height_corrector(vae, make_regressor("linear", inner_folds=2)), patches, target,
                             groups=np.repeat(np.arange(6), 4), cv=GroupKFold(3), scoring="neg_mean_absolute_error")
    assert len(scores) == 3 and np.all(np.isfinite(scores))


def one_object_view(name, seed=0, size=(128, 128), **kw):
    """A bench with one random ``name`` at the table's centre, the height settings' camera view
    of it and one ground-truth candidate with its heuristic height."""
    from tvgd.height.dataset import candidate_grasps, heuristic_and_patch, observe
    from tvgd.height.objects import height_object
    from tvgd.sim.bench import Bench, PlacedObject, Scene
    s = small_settings(objects=(name,), image_size=size, **kw)
    rng = np.random.default_rng(seed)
    bench = Bench(Scene((PlacedObject(height_object(rng, name), (0.0, 0.0)),)), s.bench_config())
    rgb, hmap = observe(bench, s, rng)
    grasp = candidate_grasps(bench, rng, 1)[0]
    z_i, _ = heuristic_and_patch(bench, rgb, hmap, grasp, s)
    return s, bench, hmap, z_i


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_difficult_preset_defeats_the_heuristic_as_stated(seed):
    from tvgd.sim.render import process_renderer
    pad_half = small_settings().bench_config().gripper.pad_size[0] / 2
    # thin: the heuristic grasps too high, its fingertips above the plate's top (the floor holds them up)
    s, bench, _, z_i = one_object_view("thin_plate", seed)
    assert z_i == pytest.approx(s.lowest()) and z_i - pad_half > bench.object_top(0)
    # the ball: curved all round, the heuristic's grasp centre is above its widest part
    s, bench, _, z_i = one_object_view("ball", seed)
    radius = bench.scene.objects[0].obj.size[0]
    assert z_i > radius + 0.005
    # transparent: about half of the clear object's pixels read it, the others the table through it
    s, bench, hmap, _ = one_object_view("clear_box", seed)
    _, through, surface = process_renderer(s.image_size).render_clear(bench)
    clear = through - surface > 1e-4
    reads_object = np.abs(hmap - (bench.config.camera.height - surface)) < 0.004
    reads_table = np.abs(hmap) < 0.004
    assert clear.sum() > 100
    assert 0.35 < reads_object[clear].mean() < 0.65 and reads_object[clear].mean() + reads_table[clear].mean() > 0.97
    # the capped tin: the strip's top is its lid, which overhangs the body under it (a 1 cm grasp
    # depth, so that z_i shows the top it was taken from, not the floor under a deeper grasp)
    s, bench, hmap, z_i = one_object_view("capped_tin", seed, grasp_depth=0.01)
    tin = bench.scene.objects[0].obj
    body, lid = (np.abs(np.asarray(p)).max(axis=0) for p in tin.parts)
    assert np.all(lid[:2] - body[:2] >= 0.008) and z_i + s.grasp_depth == pytest.approx(bench.object_top(0), abs=0.004)
    # the bowl: its top is the rim, and the wall flares out from the base up to it
    s, bench, hmap, z_i = one_object_view("bowl", seed)
    base, *walls = bench.scene.objects[0].obj.parts
    rim = max(np.hypot(*np.asarray(w)[:, :2].T).max() for w in walls)
    assert rim > 1.5 * np.hypot(*np.asarray(base)[:, :2].T).max()
    assert z_i == pytest.approx(max(bench.object_top(0) - s.grasp_depth, s.lowest()), abs=0.004)


def test_calibration_is_the_grasp_depth_that_zeroes_the_median_label():
    from tvgd.height.calibration import corrections, heuristic_calibration, markdown
    from tvgd.height.dataset import HeightDataset
    offsets = [0.02, 0.01, 0.0, -0.01, -0.02]
    n = 8
    target = np.array([-0.01, -0.012, -0.008, np.nan, -0.01, 0.004, -0.03, -0.03], dtype=np.float32)
    outcome = np.zeros((n, 5), np.int8)
    # every height held; the boxes' epsilon peaks 1 cm below z_i, the cans' at z_i, inside the sweep
    epsilon = np.zeros((n, 5, 2))
    epsilon[:4, 3], epsilon[4:6, 2], epsilon[6:, 4] = 1.0, 1.0, 1.0
    data = HeightDataset(patch=np.zeros((n, 7, 4, 4), np.float32), z_initial=np.array([0.04] * 6 + [0.024] * 2),
                         heights=np.zeros((n, 5)), outcome=outcome, epsilon=epsilon,
                         best=np.where(np.isnan(target), -1, 1), target=target,
                         object=np.array(["box"] * 4 + ["can"] * 2 + ["plate"] * 2), scene=np.arange(n),
                         settings={"grasp_depth": 0.01, "offsets": offsets})
    c = heuristic_calibration(data, ["box", "can"])           # the plate's z_i is the floor: left out
    assert c["grasps"] == 5 and c["censored"] == 0 and c["median_correction_m"] == pytest.approx(-0.01)
    assert c["calibrated_grasp_depth_m"] == pytest.approx(0.02)
    # z_i is the best height of the two cans, 1 cm from the boxes' best
    assert c["z_initial_among_best_share"] == pytest.approx(2 / 5) and c["median_distance_to_best_m"] == 0.01
    per = corrections(data)
    assert per["objects"]["box"]["no_held_height"] == 1 and per["objects"]["plate"]["floor_rate"] == 1.0
    assert per["objects"]["box"]["heuristic_held_rate"] == 1.0
    assert per["spread_of_medians_m"] == pytest.approx(0.03 - 0.003, abs=1e-6)
    assert "| plate | difficult |" in markdown(per, {"plate"})
    with pytest.raises(ValueError, match="no labelled candidate"):
        heuristic_calibration(data, ["plate"])
    # a box whose run of equally good heights goes down to the sweep's lowest height (and may go on
    # past it): its label is set by the sweep, not the box, so it is censored
    flat = epsilon.copy()
    flat[0, 2:] = 1.0
    c = heuristic_calibration(dataclasses.replace(data, epsilon=flat), ["box", "can"])
    assert c["censored"] == 1 and c["median_correction_m"] == pytest.approx(-0.009)
    assert c["median_correction_with_censored_m"] == pytest.approx(-0.01)
    # the same at the top, where a run reaching +2 cm is censored too
    flat = epsilon.copy()
    flat[5, :3] = 1.0
    assert heuristic_calibration(dataclasses.replace(data, epsilon=flat), ["box", "can"])["censored"] == 1
    # every height as good as every other: nothing is left to calibrate on, and the error says why
    with pytest.raises(ValueError, match="reaches the end of the sweep"):
        heuristic_calibration(dataclasses.replace(data, epsilon=np.zeros_like(epsilon)), ["box", "can"])
    with pytest.raises(ValueError, match="no swept heights"):
        heuristic_calibration(dataclasses.replace(data, settings={"grasp_depth": 0.01}), ["box", "can"])


def test_the_vae_must_be_trained_apart_from_the_study(tmp_path):
    from hydra import compose, initialize_config_dir

    from tvgd.models.patch_vae import PatchVAE, patch_vae_training_data, save_patch_vae
    from tvgd.pipelines.height import check_vae_apart
    vae = PatchVAE(latent=2, width=4)
    apart = save_patch_vae(vae, tmp_path / "apart.safetensors", {"seed": 2000, "objects": ["card", "toy"]})
    assert patch_vae_training_data(apart) == {"seed": 2000, "objects": ["card", "toy"]}
    check_vae_apart(apart, {"brick", "can"}, {0, 1000})
    with pytest.raises(ValueError, match="objects of this study \\(card\\)"):
        check_vae_apart(apart, {"card", "can"}, {0, 1000})
    with pytest.raises(ValueError, match="seed 2000"):
        check_vae_apart(apart, {"brick"}, {2000})
    with pytest.raises(ValueError, match="does not record what it was trained on"):
        check_vae_apart(save_patch_vae(vae, tmp_path / "old.safetensors"), {"brick"}, {0})
    # the shipped configs: the VAE's scenes and objects are none of the study's or its evaluation's
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        v = compose("train", overrides=["+experiment=height_vae"])
        r = compose("train", overrides=["+experiment=height_regressor", "vae_path=x"])
    study = set(r.data.objects) | set(r.evaluation.seen) | set(r.evaluation.difficult)
    assert not set(v.data.objects) & study and not v.data.sweep and r.data.sweep
    assert v.data.seed not in {r.data.seed, r.evaluation.seed}


def test_an_image_grasp_goes_to_the_table_and_back():
    from tvgd.grasp import Grasp
    from tvgd.height.dataset import image_grasp, world_grasp
    from tvgd.sim.bench import Bench, PlacedObject, Scene
    from tvgd.height.objects import height_object
    s = small_settings(image_size=(128, 128))
    bench = Bench(Scene((PlacedObject(height_object(np.random.default_rng(0), "brick"), (0.0, 0.0)),)),
                  s.bench_config())
    g = Grasp((70.0, 50.0), np.deg2rad(30), 30.0, 10.0)
    w = world_grasp(bench, g)
    back = image_grasp(bench, w)
    assert back.center == pytest.approx(g.center, abs=1e-6) and back.opening == pytest.approx(30.0, rel=1e-6)
    # the image's angles run from +x towards the rows below, a Grasp's towards the rows above
    assert np.cos(2 * (back.angle + g.angle)) == pytest.approx(1.0)


def test_candidates_can_come_from_a_trained_grasp_network(tmp_path):
    import torch

    from tvgd.height.dataset import make_scene, observe, planner_candidates, scene_candidates
    from tvgd.models import GGCNN
    from tvgd.planning import GraspPlanner
    from tvgd.sim.bench import Bench
    torch.manual_seed(0)
    state = {f"net.{k}": v for k, v in GGCNN(inputs="rgbd").state_dict().items()}
    state["net.heads.q.bias"] += 1.0          # an untrained network whose quality clears the detection threshold
    ckpt = tmp_path / "ggcnn.ckpt"
    torch.save({"state_dict": state, "hyper_parameters": {"net_config": {"name": "ggcnn", "inputs": "rgbd"},
                                                          "data_settings": {"output_size": 96}}}, ckpt)
    s = small_settings(objects=("brick",), candidates="planner", ckpt_path=str(ckpt), candidates_per_scene=2)
    scene, rng, _ = make_scene(s, 0)
    bench = Bench(scene, s.bench_config())
    rgb, hmap = observe(bench, s, rng)
    grasps = scene_candidates(bench, rng, rgb, hmap, s)
    planned = GraspPlanner.from_checkpoint(ckpt, device="cpu").plan(
        rgb, (bench.config.camera.height - hmap).astype(np.float32), n_grasps=2)
    assert len(grasps) == len(planned) >= 1
    assert grasps == planner_candidates(bench, rgb, hmap, str(ckpt), 2)
    from tvgd.height.dataset import image_grasp
    for g, p in zip(grasps, planned):         # the network's own grasps, on the table
        assert image_grasp(bench, g).center == pytest.approx(p.center, abs=1e-4)
    with pytest.raises(ValueError, match="ckpt_path"):
        small_settings(candidates="planner")
    with pytest.raises(ValueError, match="no such checkpoint"):
        small_settings(candidates="planner", ckpt_path=str(tmp_path / "none.ckpt"))


@pytest.mark.parametrize("name, size", [("carton", (0.04, 0.025, 0.03)),      # a box 8 x 5 x 6 cm
                                        ("can", (0.025, 0.04))])               # a cylinder 5 cm across, 8 cm tall
def test_the_calibrated_heuristic_grasps_a_box_and_a_cylinder_at_one_of_their_best_heights(name, size):
    """With the default grasp depth, z_i is one of the held heights that the label averages (5 mm
    sweep) for most grasps of a box and a cylinder of known size, and their median label (the best
    height's correction) is within 2 mm: the heuristic is right for them. (One label, the weighted
    mean of a run of equally good heights, may lie half a step or more off.)"""
    from tvgd.height.dataset import (HeightDatasetSettings, best_run, candidate_grasps, contact_area,
                                     height_label, heuristic_and_patch, observe, try_heights)
    from tvgd.height.objects import height_object
    from tvgd.sim.bench import Bench, PlacedObject, Scene
    offsets = (0.01, 0.005, 0.0, -0.005, -0.01)
    s = HeightDatasetSettings(objects=(name,), offsets=offsets, image_size=(96, 96))
    assert s.grasp_depth == pytest.approx(0.0325)               # the calibrated default
    rng = np.random.default_rng(3)
    obj = height_object(rng, name)
    def volume(half):                                          # the preset's density, at the size given
        return 8 * np.prod(half) if obj.shape == "box" else np.pi * half[0] ** 2 * 2 * half[1]
    obj = dataclasses.replace(obj, size=size, mass=float(obj.mass * volume(size) / volume(obj.size)),
                              com_offset=(0.0, 0.0, 0.0))
    bench = Bench(Scene((PlacedObject(obj, (0.0, 0.0)),)), s.bench_config())
    rgb, hmap = observe(bench, s, rng)
    area, at_best, labels = contact_area(s), [], []
    for grasp in candidate_grasps(bench, rng, 4):
        z_i, _ = heuristic_and_patch(bench, rgb, hmap, grasp, s)
        # the object's top, seen by the camera, minus the grasp depth (not the floor)
        assert z_i + s.grasp_depth == pytest.approx(2 * size[-1], abs=0.003) and z_i > s.lowest() + 0.004
        swept = try_heights(bench, grasp, z_i + np.asarray(offsets), s, area)
        run = best_run(offsets, swept["outcome"], swept["epsilon"])
        assert run is not None, f"no height held a {name} grasp"
        at_best.append(bool(np.isclose(np.asarray(offsets)[run[1]], 0.0).any()))
        labels.append(height_label(offsets, swept["outcome"], swept["epsilon"])[1])
    assert sum(at_best) >= 3, at_best
    assert abs(np.median(labels)) <= 0.002, labels      # the calibration's criterion: the best height within 2 mm
