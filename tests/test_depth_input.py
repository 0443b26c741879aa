"""The height-above-the-table depth input: the plane fit, one transform for the dataset builder and
the planner, and checkpoints that carry it."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from tvgd import GraspPlanner
from tvgd.datasets import BuildSettings, GraspH5Dataset, build_grasp_dataset, write_synthetic_cornell
from tvgd.grasp.transforms import clamped_center
from tvgd.inputs import PlaneFitWarning, depth_input_image, fit_table_plane
from tvgd.io import DataFormatError, find_cornell_samples, load_cornell_sample
from tvgd.pipelines.train import train

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def tilted_table(kind="z", h=240, w=320, tilt_deg=50.0, distance=0.7, f=580.0, noise=0.0005, seed=0):
    """A pinhole camera's depth (``z``, or ``range`` along the ray, as Cornell's images hold it) of
    a table tilted about the image's x axis (50 degrees and 580 px: Cornell's Kinect, over a crop),
    with two boxes on it: (depth, the table's own depth,
    the boxes' mask)."""
    v, u = np.mgrid[:h, :w].astype(np.float64)
    rays = np.stack([(u - w / 2) / f, (v - h / 2) / f, np.ones_like(u)], axis=-1)
    t = np.deg2rad(tilt_deg)
    normal = np.array([0.0, np.sin(t), np.cos(t)])
    table = distance / (rays @ normal)
    if kind == "range":
        table = table * np.linalg.norm(rays, axis=-1)
    depth, boxes = table.copy(), np.zeros((h, w), bool)
    for (r0, r1, c0, c1), height in (((100, 150, 140, 200), 0.03), ((40, 80, 40, 120), 0.06)):
        depth[r0:r1, c0:c1] -= height
        boxes[r0:r1, c0:c1] = True
    depth += np.random.default_rng(seed).normal(0, noise, depth.shape)
    return depth.astype(np.float32), table, boxes


@pytest.mark.parametrize("kind", ["z", "range"])
def test_the_plane_fit_recovers_a_tilted_table_with_objects_on_it(kind):
    depth, table, boxes = tilted_table(kind)
    plane = fit_table_plane(depth)
    assert plane.fitted and plane.table_share > 0.8
    fitted = plane.depth(depth.shape)
    h, w = depth.shape
    assert abs(fitted[h // 2, w // 2] - table[h // 2, w // 2]) < 0.001          # within 1 mm at the centre
    height, _ = depth_input_image(depth, "height")
    assert np.median(height[~boxes]) == pytest.approx(0.0, abs=0.001)
    # the boxes stand out by their heights (the table itself falls ~0.2 m across this image)
    assert np.median(height[100:150, 140:200]) == pytest.approx(0.03, abs=0.002)
    assert np.median(height[40:80, 40:120]) == pytest.approx(0.06 * (1 if kind == "z" else 1.03), abs=0.003)
    assert table.max() - table.min() > 0.15
    # the same seed, the same fit
    assert fit_table_plane(depth) == plane


def test_a_view_with_no_table_warns_and_falls_back_to_the_depth_below_the_table():
    clutter = np.random.default_rng(1).uniform(0.5, 0.9, (120, 160)).astype(np.float32)
    with pytest.warns(PlaneFitWarning, match="table not found"):
        plane = fit_table_plane(clutter)
    assert not plane.fitted and plane.table_share < 0.3
    unchanged, _ = depth_input_image(clutter, "range")
    assert unchanged is clutter                               # range: the depth as it is
    with pytest.raises(ValueError, match="depth_input"):
        depth_input_image(clutter, "disparity")


@pytest.fixture(scope="module")
def height_data(tmp_path_factory):
    root = write_synthetic_cornell(tmp_path_factory.mktemp("src") / "cornell", n_images=8, seed=5)
    out = tmp_path_factory.mktemp("h5")
    settings = dict(output_size=64, crop_size=320, width_scale=40.0)
    height = build_grasp_dataset(root, out / "height.h5", BuildSettings(**settings, depth_input="height"),
                                 progress=False, workers=1)
    rng = build_grasp_dataset(root, out / "range.h5", BuildSettings(**settings), progress=False, workers=1)
    return root, height, rng


def test_the_builder_and_the_planner_make_the_same_height_input(height_data):
    root, height_h5, _ = height_data
    ds = GraspH5Dataset(height_h5)
    row = next(int(r) for r in ds.rows if ds.copy[r] == 0)
    name = ds.file["name"][row]
    name = name.decode() if isinstance(name, bytes) else str(name)
    sample = next(s for s in find_cornell_samples(root) if s.name == name)
    data = load_cornell_sample(sample)
    planner = GraspPlanner(_tiny_net(), output_size=64, crop_size=320, depth_input="height")
    center = clamped_center(data["positives"].centers.mean(axis=0), data["rgb"].shape, 320.0)
    _, depth_crop, _ = planner.prepare(data["rgb"], data["depth"], center)
    np.testing.assert_allclose(depth_crop, ds.file["depth"][row], atol=1e-6)
    # and it is not the range input: the table reads about 0 m, not its distance
    assert abs(float(np.median(depth_crop))) < 0.01 < float(np.median(data["depth"]))
    assert ds.file.attrs["plane_fit_failures"] == 0


def _tiny_net():
    from tvgd.models import GGCNN
    return GGCNN(inputs="rgbd", force_channels=1)


def config(tmp_path, *overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("train", overrides=[f"paths.output_dir={tmp_path}", "trainer.accelerator=cpu",
                                           "trainer.devices=1", "trainer.enable_progress_bar=false",
                                           "+experiment=ggcnn_force", "data.batch_size=2", "test=false",
                                           "trainer.max_steps=1", "trainer.max_epochs=1", *overrides])


@pytest.mark.slow          # trains a network: with the end-to-end runs, for make test's margin
def test_a_height_checkpoint_makes_the_planner_apply_it_and_refuses_range_data(height_data, tmp_path):
    root, height_h5, range_h5 = height_data
    result = train(config(tmp_path / "h", f"data.path={height_h5}", "model.net.depth_gain=100",
                          "model.net.depth_norm=peak"))
    planner = GraspPlanner.from_checkpoint(result["last_checkpoint"], device="cpu")
    assert planner.depth_input == "height"                    # not told: it came with the checkpoint
    assert (planner.net.depth_gain, planner.net.depth_norm) == (100.0, "peak")   # and so did its scaling
    data = load_cornell_sample(find_cornell_samples(root)[0])
    maps, _ = planner.predict_maps(data["rgb"], data["depth"])
    rgb_c, height_c, _ = planner.prepare(data["rgb"], data["depth"])
    np.testing.assert_array_equal(maps["q"], planner.crop_maps(rgb_c, height_c)["q"])
    # fine-tuning it on range data is refused in one line, before any training
    with pytest.raises(DataFormatError, match="trained on depth_input=height") as e:
        train(config(tmp_path / "r", f"data.path={range_h5}", f"init_from={result['last_checkpoint']}",
                     "model.net.depth_gain=100", "model.net.depth_norm=peak"))
    assert "\n" not in str(e.value)
    # and so is fine-tuning it with another depth gain (the weights were learnt for the checkpoint's)
    with pytest.raises(DataFormatError, match="not the one configured here") as e:
        train(config(tmp_path / "g", f"data.path={height_h5}", f"init_from={result['last_checkpoint']}",
                     "model.net.depth_norm=peak"))
    assert "\n" not in str(e.value) and str(e.value).endswith("pass model.net.depth_gain=100")
    # and so is asking for a depth input the file does not hold
    with pytest.raises(DataFormatError, match="built with depth_input=range"):
        train(config(tmp_path / "r2", f"data.path={range_h5}", "data.depth_input=height"))
