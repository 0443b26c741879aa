"""The trained models in checkpoints/: each listed with its checksum and beside its model card,
each loading as every checkpoint does (no code runs) and planning at once, and each measuring on
the shared real images what its card says."""

import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED_DATA

REPO = Path(__file__).resolve().parents[1]
CHECKPOINTS = REPO / "checkpoints"
MODELS = sorted([*CHECKPOINTS.glob("*.ckpt"), *CHECKPOINTS.glob("*.skops")])


def _sums() -> dict:
    lines = (CHECKPOINTS / "SHA256SUMS").read_text().splitlines()
    return {name: digest for digest, name in (line.split(maxsplit=1) for line in lines if line)}


def _shipped_figure(model: str, data: str) -> str:
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from report import load_results, table_cell
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return table_cell(load_results(REPO / "benchmarks" / "results", "shipped"), "figures", f"{model} / {data}",
                      "figure (%)")


def test_every_shipped_model_is_listed_with_its_checksum_and_has_a_card():
    assert MODELS, "checkpoints/ ships trained models"
    sums = _sums()
    assert sorted(sums) == sorted(p.name for p in MODELS)
    for path in MODELS:
        assert hashlib.sha256(path.read_bytes()).hexdigest() == sums[path.name], f"{path.name} is not what was shipped"
        card = path.with_suffix(".md").read_text()
        for heading in ("## Data", "## Command", "## Figures"):
            assert heading in card, f"{path.with_suffix('.md').name} has no {heading!r}"
    assert sum(p.stat().st_size for p in MODELS) < 8e6          # a few MB in all


@pytest.mark.parametrize("path", [p for p in MODELS if p.suffix == ".ckpt"], ids=lambda p: p.stem)
def test_a_shipped_grasp_network_plans_on_an_rgbd_frame_at_once(path):
    from tvgd.datasets.synthetic import synthetic_box_scene
    from tvgd.models.checkpoints import load_checkpoint
    from tvgd.planning import GraspPlanner
    load_checkpoint(path)                                  # tensors and plain data only, checked
    planner = GraspPlanner.from_checkpoint(path, device="cpu", n_grasps=3)
    rgb, depth, *_ = synthetic_box_scene(np.random.default_rng(0))
    grasps = planner.plan(rgb, depth)
    assert grasps and all(np.isfinite([*g.center, g.angle, g.opening]).all() for g in grasps)
    if planner.net.force_channels:                         # the force network plans grasps with newtons
        assert all(g.force is not None and np.isfinite(g.force).all() for g in grasps)


@pytest.mark.skipif(not (SHARED_DATA / "cornell").is_dir(), reason="the shared real Cornell images are absent")
@pytest.mark.parametrize("path", [p for p in MODELS if p.suffix == ".ckpt"], ids=lambda p: p.stem)
def test_a_shipped_grasp_network_scores_on_the_report_images_what_its_card_says(path, tmp_path):
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from shipped import grasp_figures
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    measured = grasp_figures(path, SHARED_DATA / "cornell", None, tmp_path, names=("cornell_report",), rotations=(1,))
    assert measured["cornell_report"] == _shipped_figure(path.stem, "cornell_report")


def test_the_shipped_height_corrector_loads_from_its_trusted_types_and_corrects_a_patch():
    from tvgd.height.corrector import load_height_corrector
    corrector = load_height_corrector(CHECKPOINTS / "height_corrector.skops")
    config = corrector.steps[0][1].vae_config                # the grasp patch the VAE encodes
    patches = np.random.default_rng(0).random((3, config["channels"], config["size"], config["size"]), np.float32)
    corrections = corrector.predict(patches)
    assert corrections.shape == (3,) and np.all(np.abs(corrections) < 0.05)   # metres: a few cm at most


@pytest.mark.parametrize("path", [p for p in MODELS if p.stem.startswith("stability")], ids=lambda p: p.stem)
def test_a_shipped_stability_model_loads_from_its_trusted_types_and_predicts(path):
    from tvgd.stability.models import load_model
    model = load_model(path)
    rows = np.random.default_rng(0).normal(size=(5, model.n_features_in_))
    assert set(model.predict(rows)) <= {0, 1} and np.allclose(model.predict_proba(rows).sum(axis=1), 1)
    table = SHARED_DATA / "tactile" / "bts3_palmside" / "biotac-palmside-grasps.csv"
    if table.is_file():
        sys.path.insert(0, str(REPO / "benchmarks"))
        try:
            from shipped import stability_figures
        finally:
            sys.path.remove(str(REPO / "benchmarks"))
        figure = stability_figures(path, table)["biotac_training_table"]
        assert figure == _shipped_figure(path.stem, "biotac_training_table")


def test_planned_forces_far_beyond_the_training_labels_are_flagged():
    from tvgd.grasp import Grasp
    from tvgd.pipelines.registry import forces_unlike_training
    ckpt = CHECKPOINTS / "ggcnn_force_sim.ckpt"
    grasp = lambda newtons: Grasp((10.0, 10.0), 0.0, 40.0, 20.0, 0.9, (newtons, newtons))
    assert forces_unlike_training(ckpt, [grasp(2.0)]) is None
    assert "unlike its training images" in forces_unlike_training(ckpt, [grasp(2.0), grasp(60.0)])
