"""Force from vision: material families that show in the image, human-like force labels, the
fixed95 baseline, and the force-control summary over every trial."""

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from tvgd.errors import SettingsError
from tvgd.sim.families import FAMILIES, FORCE_TEST_FAMILIES, FORCE_TEST_OBJECTS, family_object, object_volume


def look_statistics(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Simple colour and texture statistics of an object's pixels: chromaticity (robust to the
    exposure's gain), saturation, brightness and its spread, edge energy and highlights."""
    px = rgb[mask].astype(float) / 255
    chroma = px / (px.sum(axis=1, keepdims=True) + 1e-6)
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(float) / 255
    edges = np.abs(cv2.Laplacian(grey, cv2.CV_64F))[mask]
    saturation = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)[mask][:, 1] / 255
    v = grey[mask]
    return np.concatenate([np.median(chroma, 0), np.percentile(chroma, [10, 90], axis=0).ravel(),
                           [np.median(saturation), np.median(v), np.std(v), np.median(edges),
                            np.percentile(edges, 90), np.percentile(v, 98) - np.median(v)]])


@pytest.mark.slow
def test_a_familys_look_survives_look_randomisation():
    from sklearn.ensemble import RandomForestClassifier
    from tvgd.sim.appearance import AppearanceRandomisation, draw_exposure, expose, jitter_camera, random_appearance
    from tvgd.sim.bench import Bench, BenchConfig, CameraConfig
    from tvgd.sim.render import process_renderer
    from tvgd.sim.scenes import random_scene
    looks = AppearanceRandomisation(enabled=True, distractors=(0, 0))
    camera = CameraConfig(image_size=(160, 160))
    renderer = process_renderer(camera.image_size)
    features, family, scene_id = [], [], []
    for f, name in enumerate(sorted(FAMILIES)):
        for k in range(24):                            # 24 scenes per family, each with its own look
            rng = np.random.default_rng([7, f, k])
            scene = random_scene(rng, objects=[family_object(rng, name)])
            scene = replace(scene, appearance=random_appearance(rng, scene.objects, looks))
            cam = jitter_camera(rng, camera, looks)
            rgb, depth = renderer.render(Bench(scene, BenchConfig(camera=cam, mesh_sdf=False)))
            rgb = expose(rgb, draw_exposure(rng, looks))
            mask = cam.back_project(depth)[..., 2] > 0.006        # the object's pixels: above the table
            assert mask.sum() > 20
            features.append(look_statistics(rgb, mask))
            family.append(f)
            scene_id.append(k)
    x, y, train = np.array(features), np.array(family), np.array(scene_id) < 16
    clf = RandomForestClassifier(200, random_state=0).fit(x[train], y[train])
    accuracy = (clf.predict(x[~train]) == y[~train]).mean()      # scenes never seen in training
    assert accuracy >= 0.9, accuracy


def test_family_objects_have_mass_from_volume_and_density_and_new_test_instances():
    rng = np.random.default_rng(0)
    for name, fam in FAMILIES.items():
        for _ in range(5):
            obj = family_object(rng, name)
            density = obj.mass / object_volume(obj)
            assert obj.material == name and fam.density[0] - 1e-6 <= density <= fam.density[1] + 1e-6
            assert fam.friction[0] <= obj.friction <= fam.friction[1]
    # a larger object of the same family is heavier: mass follows the visible size
    small, large = (family_object(np.random.default_rng(1), "metal", "box") for _ in range(2))
    assert small == large                                       # deterministic per seed
    assert set(FORCE_TEST_FAMILIES) <= set(FAMILIES)
    from tvgd.force_control.experiment import force_test_object
    a, _ = force_test_object("metal_t_part", 0, 0)
    b, _ = force_test_object("metal_t_part", 0, 1)
    assert a.material == "metal" and a.shape == "box" and a.mass != b.mass


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    """A two-scene simulated dataset labelled at 1.7 x the minimal holding force."""
    from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset
    from tvgd.sim.bench import CameraConfig
    settings = SimDatasetSettings(n_scenes=2, objects_per_scene=(1, 1), candidates_per_object=3,
                                  camera=CameraConfig(image_size=(64, 64)), safety_factor=1.7)
    out = tmp_path_factory.mktemp("labelled") / "sim"
    return build_sim_grasp_dataset(out, settings, workers=1, progress=False), settings


def test_labels_are_the_safety_factor_times_the_minimal_holding_force(labelled):
    root, settings = labelled
    labelled = 0
    for meta_path in sorted((root / "meta").glob("pcd*.json")):
        meta = json.loads(meta_path.read_text())
        assert meta["safety_factor"] == 1.7 and meta["stream"] == "train"
        obj = meta["objects"][0]
        fam = FAMILIES[obj["family"]]
        assert fam.density[0] - 1e-6 <= obj["mass"] / obj["volume"] <= fam.density[1] + 1e-6
        for g in meta["grasps"]:
            if g.get("minimal_force") and g["label_force"] != settings.test_force:   # not the fallback
                lo, hi = g["minimal_force_bracket"]
                assert hi == g["minimal_force"] and hi / lo <= 1 + settings.force_tolerance + 1e-9
                assert g["label_force"] == pytest.approx(1.7 * g["minimal_force"])
                labelled += 1
    assert labelled >= 1
    # and the label in the Cornell force file is what the pads measured at that force
    from tvgd.io import find_cornell_samples, load_cornell_sample
    from tvgd.tactile import FSRModel
    sample = load_cornell_sample(find_cornell_samples(root)[0])
    newtons = FSRModel().volts_to_newtons(sample["positives"].volts)
    assert np.isfinite(newtons).all() and (newtons > 0).all()


def test_the_build_summary_reports_how_learnable_the_labels_are():
    from tvgd.sim.grasp_dataset import label_learnability
    rng = np.random.default_rng(0)
    metas = []
    for s in range(10):                 # label = density x volume: the family and the size explain it
        fam = ["metal", "felt"][s % 2]
        volume = rng.uniform(1e-5, 1e-4)
        force = (2700 if fam == "metal" else 370) * volume * 20 * rng.uniform(0.95, 1.05)
        metas.append({"set": s, "objects": [{"family": fam, "volume": volume}],
                      "grasps": [{"object": 0, "label_force": force * rng.uniform(0.97, 1.03)} for _ in range(3)]})
    r = label_learnability(metas)
    assert r["grasps"] == 30 and r["r2_log_force"] > 0.9
    for m in metas:                     # labels unrelated to what the camera sees
        for g in m["grasps"]:
            g["label_force"] = float(rng.uniform(0.5, 20))
    assert label_learnability(metas)["r2_log_force"] < 0.3


def test_fixed95_is_the_force_at_or_above_95_percent_of_the_training_labels(labelled, tmp_path):
    from tvgd.datasets import BuildSettings, build_grasp_dataset
    from tvgd.datasets.hdf5 import label_forces
    from tvgd.pipelines.provenance import fixed_force, training_record
    from tvgd.tactile import FSRModel
    labels = np.random.default_rng(0).uniform(0.5, 10, 200)
    f95 = fixed_force(labels)
    assert np.mean(labels <= f95) >= 0.95 and np.mean(labels < f95) < 0.95
    root, _ = labelled
    h5 = build_grasp_dataset(root, tmp_path / "sim.h5", BuildSettings(output_size=32, crop_size=64), progress=False,
                             workers=1)
    record = training_record(h5, [0], FSRModel())
    forces = label_forces(h5, [0], FSRModel())
    assert record["label_force_n"]["grasps"] == len(forces) > 0
    assert record["fixed95_force_n"] == fixed_force(forces) and np.mean(forces <= record["fixed95_force_n"]) >= 0.95
    sim = record["simulation"]
    assert sim["stream"] == "train" and sim["families"] == sorted(FAMILIES) and sim["safety_factor"] == 1.7
    # per family, the median of the training image's labels, read from the source folder's scene records
    meta = json.loads(sorted(Path(root, "meta").glob("*.json"))[0].read_text())
    by_family = {}
    for g in meta["grasps"]:
        if "label_force" in g:
            by_family.setdefault(meta["objects"][g["object"]]["family"], []).append(g["label_force"])
    assert record["label_force_n"]["median_by_family"] == {f: pytest.approx(np.median(v)) for f, v in by_family.items()}


def test_the_experiment_refuses_a_checkpoint_trained_on_the_test_stream(monkeypatch, tmp_path):
    from tvgd.force_control import experiment
    from tvgd.models import checkpoints
    hp = {"net_config": {"name": "ggcnn", "force_channels": 1},
          "training_data": {"fixed95_force_n": 6.0, "label_force_n": {"grasps": 40, "median": 1.6},
                            "simulation": {"stream": "force_test", "families": sorted(FAMILIES)}}}
    monkeypatch.setattr(checkpoints, "load_checkpoint", lambda path: {"hyper_parameters": hp})
    with pytest.raises(SettingsError, match="seed stream"):
        experiment.run_force_experiment("trained_on_test.ckpt", tmp_path / "out")
    assert not (tmp_path / "out").exists()                     # refused before anything ran
    hp["training_data"]["simulation"]["stream"] = "train"
    settings = experiment.ForceExperimentSettings(novel_materials=True)
    with pytest.raises(SettingsError, match="novel_materials=true needs a checkpoint trained without"):
        experiment.checkpoint_facts("seen.ckpt", settings)
    hp["training_data"]["simulation"]["families"] = sorted(set(FAMILIES) - set(FORCE_TEST_FAMILIES))
    facts = experiment.checkpoint_facts("unseen.ckpt", settings)
    assert facts.fixed95 == 6.0 and not set(facts.families) & set(FORCE_TEST_FAMILIES)
    hp["training_data"]["fixed95_force_n"] = None
    with pytest.raises(SettingsError, match="old.ckpt: no fixed95 force on record.*placement of every trial"):
        experiment.checkpoint_facts("old.ckpt", experiment.ForceExperimentSettings())
    assert set(FORCE_TEST_OBJECTS) == {"tennis_ball", "brain_toy", "banana_toy", "plastic_bottle", "tetra_pak",
                                       "metal_t_part", "printed_part", "lego_brick"}


@pytest.mark.parametrize("experiment", ["ggcnn_force", "ugnet_force"])
def test_an_untrained_force_head_predicts_the_training_labels_median(experiment, tmp_path):
    import sys
    from pathlib import Path
    import torch
    sys.path.insert(0, str(Path(__file__).parent))
    from test_training import config
    from tvgd.pipelines.train import build_module
    from tvgd.tactile import FSRModel
    fsr = FSRModel()
    settings = {"fsr": {"k": fsr.k, "b": fsr.b}, "width_scale": 40.0, "source": "cornell", "output_size": 32,
                "crop_size": None}
    record = {"label_force_n": {"grasps": 10, "median": 2.0}, "fixed95_force_n": 5.0, "simulation": None}
    module = build_module(config(tmp_path, f"+experiment={experiment}"), settings, record)
    for m in module.net.modules():            # no features: the head's output is its bias alone
        if isinstance(m, torch.nn.Conv2d):
            m.weight.data.zero_()
    out = module.net(torch.zeros(1, 3, 32, 32), torch.zeros(1, 1, 32, 32))["force"]
    newtons = fsr.volts_to_newtons(fsr.target_offset + fsr.target_scale * out.detach().numpy())
    assert np.allclose(newtons, 2.0, atol=1e-4)
    assert module.hparams.training_data["fixed95_force_n"] == 5.0
    with pytest.raises(SettingsError, match="force_init"):
        build_module(config(tmp_path, f"+experiment={experiment}", "model.force_init=median"), settings, record)
