"""Training, checkpoints, evaluation and the planner on tiny generated data."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from tvgd import GraspPlanner
from tvgd.datasets import BuildSettings, build_grasp_dataset, write_synthetic_cornell
from tvgd.io import DataFormatError
from tvgd.errors import SettingsError
from tvgd.lit import GraspDetectionModule
from tvgd.models import GGCNN
from tvgd.pipelines.evaluate import evaluate_checkpoint
from tvgd.pipelines.train import train
from tvgd.tactile import FSRModel

CONF = str(Path(__file__).resolve().parents[1] / "conf")
EXPERIMENTS = ["ugnet_force", "ugnet_rgbd", "ggcnn", "ggcnn_force", "grconvnet", "grconvnet_force"]


@pytest.fixture(scope="module")
def tiny_h5(tmp_path_factory):
    root = write_synthetic_cornell(tmp_path_factory.mktemp("src") / "cornell", n_images=10, seed=3)
    out = tmp_path_factory.mktemp("h5") / "tiny.h5"
    return build_grasp_dataset(root, out, BuildSettings(output_size=64, crop_size=320, width_scale=40.0),
                               progress=False, workers=1)


def config(tmp_path, *overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("train", overrides=[f"paths.output_dir={tmp_path}", "trainer.accelerator=cpu",
                                           "trainer.devices=1", "trainer.enable_progress_bar=false", *overrides])


NETWORKS = {"ugnet_force": "UGNet+F", "ugnet_rgbd": "UGNet", "ggcnn": "GGCNN", "ggcnn_force": "GGCNN+F",
            "grconvnet": "GRConvNet", "grconvnet_force": "GRConvNet+F"}


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_fast_dev_run_of_every_experiment(experiment, tiny_h5, tmp_path):
    cfg = config(tmp_path, f"+experiment={experiment}", f"data.path={tiny_h5}", "trainer.fast_dev_run=true",
                 "data.batch_size=2")
    result = train(cfg)
    # the experiment's network (with its force head or without) took one optimiser step
    assert result["network"] == NETWORKS[experiment] and result["global_step"] == 1


def test_train_checkpoint_evaluate_round_trip(tiny_h5, tmp_path):
    cfg = config(tmp_path, "+experiment=ggcnn_force", f"data.path={tiny_h5}", "trainer.max_epochs=2",
                 "data.batch_size=4", "data.val_fraction=0.2", "data.test_fraction=0.2")
    result = train(cfg)
    ckpt = Path(result["best_checkpoint"])
    assert ckpt.is_file() and ckpt.parent == tmp_path / "checkpoints"
    # loads without running code, holds tensors + plain config
    raw = torch.load(ckpt, map_location="cpu", weights_only=True)
    assert raw["hyper_parameters"]["net_config"]["name"] == "ggcnn"
    assert raw["hyper_parameters"]["width_scale"] == 40.0          # taken from the dataset
    m = json.loads((tmp_path / "test" / "metrics.json").read_text())
    for key in ("iou_accuracy", "force_accuracy", "joint_accuracy", "planning_time_ms", "forward_time_ms",
                "params", "n_images", "split"):
        assert key in m
    assert m["n_images"] == 2 and m["params"] == GGCNN(inputs="rgbd", force_channels=1).n_params
    assert m["planning_time_ms"] > 0 and m["forward_time_ms"] > 0
    assert (tmp_path / "test" / "table.md").read_text().startswith("| Method |")
    assert (tmp_path / "test" / "predictions.png").is_file()
    assert list((tmp_path / "tensorboard").glob("events.out.tfevents.*"))
    # resume from the last checkpoint for one more epoch
    cfg2 = config(tmp_path / "resumed", "+experiment=ggcnn_force", f"data.path={tiny_h5}", "trainer.max_epochs=3",
                  "data.batch_size=4", f"ckpt_path={result['last_checkpoint']}", "test=false")
    train(cfg2)
    first = torch.load(result["last_checkpoint"], weights_only=True)
    resumed = torch.load(tmp_path / "resumed" / "checkpoints" / "last.ckpt", weights_only=True)
    assert resumed["global_step"] == first["global_step"] * 3 // 2   # 2 epochs, then one more


def test_a_network_overfits_one_batch(tiny_h5):
    from tvgd.datasets import GraspDataModule
    torch.manual_seed(0)
    dm = GraspDataModule(str(tiny_h5), batch_size=4, online_augment=False)
    dm.setup()
    batch = dm.on_after_batch_transfer(next(iter(dm.train_dataloader())), 0)
    module = GraspDetectionModule(GGCNN(inputs="rgbd", force_channels=1), lr=3e-3, width_scale=40.0)
    opt = module.configure_optimizers()
    losses = []
    for _ in range(80):                    # the loss falls below a fifth of the first by step 50 or so
        opt.zero_grad()
        loss = module.losses(module(batch["rgb"], batch["depth"]), batch)["total"]
        loss.backward()
        opt.step()
        losses.append(float(loss))
    assert losses[-1] < 0.25 * losses[0], (losses[0], losses[-1])


def test_the_geometry_loss_on_grasp_pixels_ignores_the_background():
    from tvgd.errors import SettingsError
    q = torch.zeros(1, 1, 8, 8)
    q[..., 2:4, 2:6] = 1.0
    angle = torch.where(q > 0, 0.8, 0.0)
    batch = {"q": q, "cos2": angle, "sin2": angle, "width": angle * 0.5}
    right_on_grasps = {k: torch.where(q > 0, v, 0.7) for k, v in batch.items() if k != "q"}
    pred = {"q": q, **right_on_grasps}
    everywhere = GraspDetectionModule(FixedMapsNet()).losses(pred, batch)
    on_grasps = GraspDetectionModule(FixedMapsNet(), geometry_loss_pixels="grasp").losses(pred, batch)
    assert everywhere["cos2"] > 0.1 and on_grasps["cos2"] == 0 and on_grasps["width"] == 0
    wrong_angle = {**pred, "cos2": torch.where(q > 0, -0.8, 0.0)}
    # on the grasp pixels the mean is over those pixels only: an eighth of the image weighs 8x more
    assert GraspDetectionModule(FixedMapsNet(), geometry_loss_pixels="grasp").losses(wrong_angle, batch)["cos2"] == \
        pytest.approx(8 * GraspDetectionModule(FixedMapsNet()).losses(wrong_angle, batch)["cos2"])
    with pytest.raises(SettingsError, match="geometry_loss_pixels"):
        GraspDetectionModule(FixedMapsNet(), geometry_loss_pixels="background")


@pytest.fixture(scope="module")
def checkpoint(tiny_h5, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = config(out, "+experiment=ggcnn_force", f"data.path={tiny_h5}", "trainer.max_epochs=1", "test=false",
                 "model.net.inputs=rgbd")
    return train(cfg)["last_checkpoint"]


class FixedMapsNet(torch.nn.Module):
    """A network whose answer is known: one grasp at sample pixel (col 40, row 20), angle 30 deg,
    width 0.5 (x width_scale px), force target 0.2 for both fingers."""

    def forward(self, rgb, depth):
        b, _, h, w = rgb.shape
        q = torch.zeros(b, 1, h, w)
        q[:, :, 17:24, 37:44] = 1.0
        full = torch.ones(b, 1, h, w)
        return {"q": q, "cos2": full * float(np.cos(np.pi / 3)), "sin2": full * float(np.sin(np.pi / 3)),
                "width": full * 0.5, "force": full * 0.2}


def test_planner_maps_a_known_grasp_back_to_the_camera_image(rng):
    planner = GraspPlanner(FixedMapsNet(), output_size=64, crop_size=320, width_scale=40.0, device="cpu")
    rgb = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 0.7, (480, 640)).astype(np.float32)
    (g,) = planner.plan(rgb, depth)
    # the 320 px crop around the image centre (319.5, 239.5) is scaled by 64 / 320 = 1 / 5
    assert g.center == pytest.approx((319.5 + (40 - 31.5) * 5, 239.5 + (20 - 31.5) * 5), abs=0.01)
    assert np.degrees(g.angle) == pytest.approx(30.0, abs=0.01)
    assert g.opening == pytest.approx(0.5 * 40 * 5, rel=1e-4)      # de-normalised, then back to image pixels
    assert g.force == pytest.approx((float(FSRModel().target_to_newtons(0.2)),) * 2)   # newtons
    # around another centre the same grasp comes back shifted by the crop's offset
    (h,) = planner.plan(rgb, depth, center=(200.0, 300.0))
    assert h.center == pytest.approx((200.0 + (40 - 31.5) * 5, 300.0 + (20 - 31.5) * 5), abs=0.01)


def test_planner_on_raw_size_inputs(checkpoint, rng):
    planner = GraspPlanner.from_checkpoint(checkpoint, n_grasps=3)
    assert planner.output_size == 64 and planner.crop_size == 320
    rgb = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 0.7, (480, 640)).astype(np.float32)
    maps, m = planner.predict_maps(rgb, depth)
    assert maps["q"].shape == (64, 64) and maps["force"].shape == (1, 64, 64)
    for grasp in planner.plan(rgb, depth):
        assert 0 <= grasp.center[0] < 640 and 0 <= grasp.center[1] < 480
        assert grasp.force is not None and len(grasp.force) == 2


def test_evaluate_averages_the_test_maps_over_quarter_turns_and_tests_a_whole_file_when_asked(checkpoint, tmp_path, monkeypatch):
    import tvgd.lit.grasp_module as grasp_module
    asked = []
    real = grasp_module.rotation_averaged

    def spy(forward, rgb, depth, n):
        asked.append(n)
        return real(forward, rgb, depth, n)
    monkeypatch.setattr(grasp_module, "rotation_averaged", spy)
    m = evaluate_checkpoint(checkpoint, tmp_path / "eval", n_figures=0, test_time_rotations=4)
    assert asked and set(asked) == {4}                 # every test batch, turned
    assert m["test_time_rotations"] == 4
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["test_time_rotations"] == 4
    with pytest.raises(SettingsError, match="test_time_rotations must be one of"):
        evaluate_checkpoint(checkpoint, tmp_path / "bad", test_time_rotations=8)
    assert not (tmp_path / "bad").exists()
    # every image of a file (real test images for a simulated model), not the checkpoint's split
    assert m["n_images"] < 10
    assert evaluate_checkpoint(checkpoint, tmp_path / "all", n_figures=0, test_fraction=1.0)["n_images"] == 10
    with pytest.raises(SettingsError, match=r"test_fraction must be in \(0, 1\]"):
        evaluate_checkpoint(checkpoint, tmp_path / "bad", test_fraction=1.5)


def test_files_cannot_make_the_loader_run_code(checkpoint, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    hostile = {"_target_": "builtins.open", "file": str(victim), "mode": "w"}
    raw = torch.load(checkpoint, weights_only=True)
    raw["hyper_parameters"]["net_config"] = hostile
    torch.save(raw, tmp_path / "hostile.ckpt")
    with pytest.raises(DataFormatError, match="hostile.ckpt: .*refusing _target_ 'builtins.open'"):
        GraspPlanner.from_checkpoint(tmp_path / "hostile.ckpt")
    with pytest.raises(DataFormatError, match="refusing _target_"):
        evaluate_checkpoint(tmp_path / "hostile.ckpt", tmp_path / "eval")
    raw["hyper_parameters"]["net_config"] = {"name": "ggcnn", "force_channels": 1, "inputs": "rgbd",
                                             "filters": {"_target_": "os.system"}}
    torch.save(raw, tmp_path / "nested.ckpt")
    with pytest.raises(DataFormatError, match="argument 'filters' of network 'ggcnn' must be a number"):
        GraspPlanner.from_checkpoint(tmp_path / "nested.ckpt")
    from tvgd.planning import export_safetensors
    weights, config = export_safetensors(checkpoint, tmp_path / "shared")
    meta = json.loads(config.read_text())
    config.write_text(json.dumps({**meta, "net_config": hostile}))
    with pytest.raises(DataFormatError, match="shared.json: .*refusing _target_"):
        GraspPlanner.from_safetensors(weights)
    config.write_text(json.dumps({**meta, "net_config": {**meta["net_config"], "evil": 1}}))
    with pytest.raises(DataFormatError, match="takes no argument 'evil'"):
        GraspPlanner.from_safetensors(weights)
    assert victim.read_text() == "precious"
    # files that are not checkpoints at all get one line, not torch's advice to unpickle them
    (tmp_path / "image.ckpt").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(DataFormatError, match="image.ckpt: not a checkpoint torch can read"):
        GraspPlanner.from_checkpoint(tmp_path / "image.ckpt")
    import pickle
    (tmp_path / "raw.ckpt").write_bytes(pickle.dumps({"state_dict": {}}))
    with pytest.raises(DataFormatError, match="raw.ckpt: not a checkpoint torch can read"):
        GraspPlanner.from_checkpoint(tmp_path / "raw.ckpt")
    torch.save({"state_dict": {"net.x": torch.zeros(1)}, "net": GGCNN}, tmp_path / "module.ckpt")
    with pytest.raises(DataFormatError, match="module.ckpt: holds objects other than tensors"):
        GraspPlanner.from_checkpoint(tmp_path / "module.ckpt")


def test_planner_rejects_bad_input(checkpoint):
    planner = GraspPlanner.from_checkpoint(checkpoint)
    rgb = np.zeros((100, 120, 3), np.uint8)
    with pytest.raises(ValueError, match="rgb is 120x100 but depth is 120x90"):
        planner.plan(rgb, np.ones((90, 120), np.float32))
    d = np.ones((100, 120), np.float32)
    d[5, 5] = np.nan
    with pytest.raises(ValueError, match="1 NaN / inf pixels"):
        planner.plan(rgb, d)
    with pytest.raises(ValueError, match="uint8"):
        planner.plan(rgb.astype(np.float32), np.ones((100, 120), np.float32))
    with pytest.raises(ValueError, match="float array in metres"):
        planner.plan(rgb, np.ones((100, 120), np.uint16))
    with pytest.raises(DataFormatError, match="nope.ckpt: checkpoint not found"):
        GraspPlanner.from_checkpoint("nope.ckpt")
    depth = np.full((100, 120), 0.6, np.float32)
    for center in [(np.nan, 10), (10,), (500, 10)]:
        with pytest.raises(ValueError, match="center must be an"):
            planner.plan(rgb, depth, center=center)
    with pytest.raises(ValueError, match="looks like millimetres.*depth_scale=0.001"):
        planner.plan(rgb, depth * 1000)
    in_mm = GraspPlanner.from_checkpoint(checkpoint, depth_scale=0.001)
    np.testing.assert_allclose(in_mm.predict_maps(rgb, depth * 1000)[0]["q"], planner.predict_maps(rgb, depth)[0]["q"],
                               atol=1e-5)


def test_robot_frame_conversion():
    from tvgd.grasp import Grasp
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    t = np.eye(4)
    t[:3, 3] = [0.1, 0.2, 0.0]
    depth = np.full((480, 640), 0.5, np.float32)
    g = Grasp((370.0, 240.0), 0.0, 100.0, 50.0, force=(4.0, 6.0))
    x, y, z, phi, w, f = GraspPlanner.to_robot([g], depth, k, t)[0]
    assert (x, y, z) == pytest.approx((0.1 + 50 / 500 * 0.5, 0.2, 0.5))
    assert phi == pytest.approx(0.0) and w == pytest.approx(100 / 500 * 0.5) and f == pytest.approx(5.0)
    # a hole (0 or NaN) at the grasp centre: the valid depth around it places the grasp
    holed = depth.copy()
    holed[238:243, 368:373] = 0.0
    holed[240, 370] = np.nan
    np.testing.assert_allclose(GraspPlanner.to_robot([g], holed, k, t)[0], [x, y, z, phi, w, f])
    holed[200:280, 330:410] = 0.0
    with pytest.raises(ValueError, match=r"grasp 0 at pixel \(370, 240\) has no valid depth"):
        GraspPlanner.to_robot([g], holed, k, t)
    with pytest.raises(ValueError, match="millimetres"):
        GraspPlanner.to_robot([g], depth * 1000, k, t)
    np.testing.assert_allclose(GraspPlanner.to_robot([g], depth * 1000, k, t, depth_scale=0.001)[0],
                               [x, y, z, phi, w, f])


def test_compare_writes_one_combined_table(tiny_h5, tmp_path, monkeypatch):
    import sys
    monkeypatch.setattr(sys, "argv", ["compare.py"])
    from hydra import initialize_config_dir
    from tvgd.pipelines.compare import compare
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("compare", overrides=[f"data.path={tiny_h5}", "experiments=[ggcnn,ggcnn_force]",
                                            "train_overrides=['trainer.max_epochs=1','trainer.accelerator=cpu',"
                                            "'trainer.enable_progress_bar=false']"])
        rows = compare(cfg, tmp_path)
    table = (tmp_path / "comparison.md").read_text().splitlines()
    assert len(rows) == 2 and len(table) == 4
    assert table[2].startswith("| GGCNN |") and table[3].startswith("| GGCNN+F |")
    assert json.loads((tmp_path / "comparison.json").read_text())[1]["experiment"] == "ggcnn_force"


def test_safetensors_export_round_trip(checkpoint, tmp_path, rng):
    from tvgd.planning import export_safetensors
    weights, config = export_safetensors(checkpoint, tmp_path / "ggcnn_force")
    assert weights.suffix == ".safetensors" and config.is_file()
    a = GraspPlanner.from_checkpoint(checkpoint)
    b = GraspPlanner.from_safetensors(weights)
    rgb = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 0.7, (120, 160)).astype(np.float32)
    ma, _ = a.predict_maps(rgb, depth)
    mb, _ = b.predict_maps(rgb, depth)
    np.testing.assert_array_equal(ma["q"], mb["q"])
    assert b.width_scale == a.width_scale and b.crop_size == a.crop_size


@pytest.mark.slow
def test_evaluate_cli_test_and_plan_modes(checkpoint, tmp_path, rng):
    import subprocess
    import sys
    from tvgd.io import write_depth, write_rgb
    repo = Path(__file__).resolve().parents[1]

    def run(*args):
        return subprocess.run([sys.executable, "evaluate.py", *args], cwd=repo, capture_output=True, text=True,
                              timeout=300)
    r = run(f"ckpt_path={checkpoint}", f"hydra.run.dir={tmp_path / 'eval'}", "n_figures=2")
    assert r.returncode == 0, r.stderr
    assert "| GGCNN+F |" in r.stdout and (tmp_path / "eval" / "metrics.json").is_file()
    write_rgb(tmp_path / "pcd0100r.png", rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
    write_depth(tmp_path / "pcd0100d.tiff", rng.uniform(0.5, 0.7, (240, 320)).astype(np.float32))
    r = run("+experiment=plan", f"ckpt_path={checkpoint}", f"image={tmp_path / 'pcd0100r.png'}",
            f"depth={tmp_path / 'pcd0100d.tiff'}", f"hydra.run.dir={tmp_path / 'plan'}")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "plan" / "plan.png").read_bytes()[:4] == b"\x89PNG"
    r = run("+experiment=plan", f"ckpt_path={checkpoint}", f"image={tmp_path / 'pcd0100r.png'}",
            f"depth={tmp_path / 'pcd0100d.tiff'}", f"hydra.run.dir={tmp_path / 'plan4'}", "test_time_rotations=4")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "plan4" / "plan.png").is_file()
    r = run("+experiment=plan", f"ckpt_path={checkpoint}", f"image={tmp_path / 'missing.png'}",
            f"depth={tmp_path / 'pcd0100d.tiff'}", f"hydra.run.dir={tmp_path / 'plan2'}")
    assert r.returncode == 2 and "missing.png: RGB image not found" in r.stderr + r.stdout


def _count_on_two_processes(rank: int, port: int, out) -> None:
    import torch.distributed as dist
    from tvgd.evaluation import EvaluationCounts
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=2)
    records = [{"iou_ok": ok, "force_ok": None, "force_error_n": None, "labelled": False}
               for ok in ([True, True, False] if rank == 0 else [False, False])]
    counts = EvaluationCounts()
    counts.update(records)

    def gather(t):
        out = [torch.zeros_like(t) for _ in range(2)]
        dist.all_gather(out, t)
        return torch.stack(out)
    summary = counts.compute(gather)            # pooled over both processes
    if rank == 0:
        out.put(summary)
    dist.destroy_process_group()


@pytest.mark.slow
def test_accuracies_are_pooled_over_processes_not_averaged():
    import socket
    import torch.multiprocessing as mp
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    mp.start_processes(_count_on_two_processes, args=(port, out), nprocs=2, start_method="spawn")
    summary = out.get(timeout=60)
    # 2 of 5 images: 0.4 (a mean of the per-process means would say (2/3 + 0/2) / 2 = 0.33)
    assert summary["n_images"] == 5 and summary["iou_accuracy"] == pytest.approx(0.4)


@pytest.mark.slow
def test_validation_on_two_processes_sees_every_image_once(checkpoint, tiny_h5):
    import lightning as L
    from tvgd.datasets import GraspDataModule
    from tvgd.pipelines.evaluate import module_from_checkpoint
    from tvgd.planning import load_checkpoint

    def run(devices):
        module = module_from_checkpoint(load_checkpoint(checkpoint), checkpoint)
        dm = GraspDataModule(str(tiny_h5), batch_size=2, val_fraction=0.5, test_fraction=0.1)
        trainer = L.Trainer(accelerator="cpu", devices=devices, strategy="ddp_spawn" if devices > 1 else "auto",
                            logger=False, enable_progress_bar=False, enable_model_summary=False,
                            enable_checkpointing=False)
        trainer.validate(module, datamodule=dm, verbose=False)
        return {k: float(v) for k, v in trainer.callback_metrics.items()}

    one, two = run(1), run(2)
    assert one["val/n_images"] == two["val/n_images"] == 5     # an odd count: no image repeated to pad a process
    assert one["val/iou_accuracy"] == pytest.approx(two["val/iou_accuracy"])
    # the loss is a per-batch mean (the force term over the batch's labelled pixels), so how the
    # images fall into batches moves it a little
    assert one["val/loss"] == pytest.approx(two["val/loss"], rel=0.05)


def test_the_test_step_scores_known_predictions(tmp_path):
    """FixedMapsNet always predicts one grasp (sample pixel (40, 20), 30 deg, 100 px, force target
    0.2 = 14.6 N): images whose label is that grasp (with that force) count, the others do not."""
    import lightning as L
    from torch.utils.data import DataLoader

    from tvgd.datasets import GraspH5Dataset, collate_grasps, normalise_batch
    from tvgd.grasp import GraspRectangles
    from tvgd.io import write_cornell_sample, write_text_atomic
    fsr = FSRModel()
    right_volts = fsr.newtons_to_volts([14.6, 14.6])
    rgb, depth = np.full((64, 64, 3), 128, np.uint8), np.full((64, 64), 0.6, np.float32)
    cases = [((40, 20), 30, right_volts), ((40, 20), 30, fsr.newtons_to_volts([2.0, 2.0])),   # grasp ok, force off
             ((15, 45), -60, right_volts), ((40, 20), 30, right_volts), ((50, 50), 0, right_volts)]
    for i, (centre, angle, volts) in enumerate(cases):
        rect = GraspRectangles.from_params(np.array([centre], float), np.radians([angle]), np.array([20.0]),
                                           np.array([20.0]), volts=np.array([volts]))
        write_cornell_sample(tmp_path / "src" / "01", f"pcd{100 + i:04d}", rgb, depth, rect)
    write_text_atomic(tmp_path / "src" / "object_ids.txt", "".join(f"{100 + i:04d} {i}\n" for i in range(5)))
    h5 = build_grasp_dataset(tmp_path / "src", tmp_path / "known.h5",
                             BuildSettings(output_size=64, width_scale=40.0), progress=False, workers=1)
    module = GraspDetectionModule(FixedMapsNet(), net_config={"name": "ggcnn", "force_channels": 1}, width_scale=40.0)
    loader = DataLoader(GraspH5Dataset(h5, with_rectangles=True), batch_size=2,
                        collate_fn=lambda items: normalise_batch(collate_grasps(items)))
    trainer = L.Trainer(accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.test(module, dataloaders=loader, verbose=False)
    s = module.test_summary
    assert s["n_images"] == 5
    assert s["iou_accuracy"] == pytest.approx(3 / 5)             # images 0, 1 and 3 have the predicted grasp
    assert s["force_accuracy"] == pytest.approx(2 / 3)           # of those, image 1's label is 2 N, not 14.6
    assert s["joint_accuracy"] == pytest.approx(2 / 5)
    assert s["grasp_force_accuracy"] == pytest.approx(2 / 5)     # 14.6 N is 7.3x image 1's label


def test_grasp_force_accuracy_asks_for_a_force_within_a_factor_of_the_label_where_2_n_passes_light_objects():
    """Three force-labelled images whose top grasp matched, one whose grasp missed: 1.6 N at a
    0.5 N label is within 2 N (joint) but 3.2x the label; 1.0 N at 1.2 N and 14 N at 13 N are both."""
    from tvgd.evaluation import EvaluationCounts
    from tvgd.evaluation.metrics import FORCE_RATIO_BAND

    def record(iou_ok, pred, label):
        matched = iou_ok and label is not None
        return {"iou_ok": iou_ok, "labelled": True, "force_ok": abs(pred - label) < 2 if matched else None,
                "force_error_n": abs(pred - label) if matched else None,
                "force_ratio": pred / label if matched else None,
                "force_ratio_ok": FORCE_RATIO_BAND[0] <= pred / label <= FORCE_RATIO_BAND[1] if matched else None}
    counts = EvaluationCounts()
    counts.update([record(True, 1.6, 0.5), record(True, 1.0, 1.2), record(True, 14.0, 13.0), record(False, 1.0, None)])
    s = counts.compute()
    assert s["joint_accuracy"] == pytest.approx(3 / 4) and s["grasp_force_accuracy"] == pytest.approx(2 / 4)


def test_force_models_keep_the_checkpoint_best_on_grasp_force_accuracy_and_fall_back_to_iou_without_labels(tmp_path):
    from tvgd.pipelines.train import checkpoint_criterion
    labelled, unlabelled = {"label_force_n": {"grasps": 12}}, {"label_force_n": {"grasps": 0}}
    cfg = config(tmp_path, "+experiment=ggcnn_force")
    checkpoint_criterion(cfg, labelled)
    assert cfg.callbacks.model_checkpoint.monitor == "val/grasp_force_accuracy"
    checkpoint_criterion(cfg, unlabelled)               # e.g. fine-tuning on real images without force labels
    assert cfg.callbacks.model_checkpoint.monitor == "val/iou_accuracy"
    assert "iou" in cfg.callbacks.model_checkpoint.filename
    assert config(tmp_path, "+experiment=ggcnn").callbacks.model_checkpoint.monitor == "val/iou_accuracy"


def test_fine_tuning_starts_from_the_checkpoint_weights_with_a_fresh_optimiser(checkpoint, tiny_h5, tmp_path,
                                                                              monkeypatch):
    from tvgd.models.checkpoints import load_checkpoint, network_from_checkpoint
    from tvgd.pipelines import train as train_pipeline
    start = {}

    class RecordStart(train_pipeline.L.Callback):
        def on_train_start(self, trainer, module):
            start.update({k: v.clone() for k, v in module.net.state_dict().items()})

    original = train_pipeline.instantiate_all
    monkeypatch.setattr(train_pipeline, "instantiate_all", lambda group: original(group) + (
        [RecordStart()] if group is not None and "model_checkpoint" in group else []))
    result = train(config(tmp_path, "+experiment=ggcnn_force", f"data.path={tiny_h5}", "trainer.max_steps=1",
                          "test=false", "model.net.inputs=rgbd", f"init_from={checkpoint}"))
    trained = network_from_checkpoint(load_checkpoint(checkpoint)).state_dict()
    assert start and all(torch.equal(start[k], trained[k]) for k in trained)
    assert result["global_step"] == 1                                   # the step count started again
    # a checkpoint of another network is refused with its path
    with pytest.raises(DataFormatError, match="is not the one configured"):
        train(config(tmp_path / "other", "+experiment=grconvnet", f"data.path={tiny_h5}", "trainer.max_steps=1",
                     "test=false", f"init_from={checkpoint}"))


def test_trainer_compile_is_taken_out_of_the_trainers_arguments_and_auto_follows_the_measurements():
    from omegaconf import OmegaConf
    from tvgd.pipelines.train import COMPILE_WINS, compile_choice
    def cfg(value):
        return OmegaConf.create({"trainer": {"compile": value, "accelerator": "cpu", "precision": "32-true"}})
    for value, expected in ((True, True), (False, False)):
        c = cfg(value)
        assert compile_choice(c, "grconvnet") is expected and "compile" not in c.trainer
    # auto follows the measurements: GG-CNN + F compiled was >= 1.3x faster in fp32 on AVX2 and
    # AVX-512 CPUs, GR-ConvNet + F on AVX-512 only (0.84-1.22x with AVX2)
    assert COMPILE_WINS[("ggcnn", "cpu", "32-true")] == {"AVX2", "AVX512"}
    for capability in ("AVX2", "AVX512"):
        assert compile_choice(cfg("auto"), "ggcnn", capability)
    assert compile_choice(cfg("auto"), "grconvnet", "AVX512") and not compile_choice(cfg("auto"), "grconvnet", "AVX2")
    assert not compile_choice(cfg("auto"), "ggcnn", "DEFAULT")          # unmeasured: eager
    assert not compile_choice(cfg("auto"), "ugnet", "AVX512")
    bf16 = OmegaConf.create({"trainer": {"compile": "auto", "accelerator": "cpu", "precision": "bf16-mixed"}})
    assert not compile_choice(bf16, "ggcnn", "AVX512")


@pytest.mark.slow
def test_a_compiled_network_trains_with_the_same_first_losses(monkeypatch):
    from torch._inductor.compile_fx import compile_fx
    from tvgd.lit import GraspDetectionModule
    from tvgd.models import GGCNN
    monkeypatch.delenv("TORCHDYNAMO_DISABLE", raising=False)          # the suite turns compiling off
    graphs = []

    def inductor(graph, example_inputs):                             # the default backend, counted
        graphs.append(graph)
        return compile_fx(graph, example_inputs)
    g = torch.Generator().manual_seed(0)
    batch = {"rgb": torch.rand(2, 3, 32, 32, generator=g), "depth": torch.rand(2, 1, 32, 32, generator=g),
             "force": torch.rand(2, 2, 32, 32, generator=g)}
    for key in ("q", "cos2", "sin2", "width", "force_mask"):
        batch[key] = torch.rand(2, 1, 32, 32, generator=g)
    curves = []
    for compiled in (False, True):
        torch.manual_seed(0)
        module = GraspDetectionModule(GGCNN(inputs="depth", force_channels=1), log_images=0, lr=1e-2)
        if compiled:
            module.net.compile(backend=inductor)
        opt = module.configure_optimizers()
        losses = []
        for _ in range(5):
            opt.zero_grad()
            loss = module.losses(module(batch["rgb"], batch["depth"]), batch)["total"]
            loss.backward()
            opt.step()
            losses.append(loss.item())
        curves.append(losses)
        # compiling in place keeps the network's own parameter names (checkpoints load as before)
        assert all(not k.startswith("_orig_mod") for k in module.net.state_dict())
    assert graphs                                                    # it did compile
    np.testing.assert_allclose(curves[1], curves[0], rtol=1e-4)


@pytest.mark.slow          # trains twice: with the end-to-end runs, for make test's margin
def test_callbacks_ema_checkpoints_the_moving_average_of_the_weights(tiny_h5, tmp_path):
    runs = {}
    for callbacks in ("default", "ema"):
        extra = ["callbacks.weight_averaging.update_starting_at_step=1"] if callbacks == "ema" else []
        result = train(config(tmp_path / callbacks, "+experiment=ggcnn", f"data.path={tiny_h5}", "trainer.max_epochs=2",
                              "data.batch_size=2", f"callbacks={callbacks}", "test=false", *extra))
        runs[callbacks] = torch.load(result["last_checkpoint"], weights_only=True)
    plain, ema = (runs[k]["state_dict"] for k in ("default", "ema"))
    assert plain.keys() == ema.keys() and runs["default"]["global_step"] == runs["ema"]["global_step"] > 2
    # the same seed and batches: only the averaging differs
    assert any(not torch.equal(plain[k], ema[k]) for k in plain)
    assert GraspPlanner.from_checkpoint(tmp_path / "ema" / "checkpoints" / "last.ckpt", device="cpu").net is not None


def test_training_with_no_test_images_skips_the_test(tiny_h5, tmp_path, caplog):
    result = train(config(tmp_path, "+experiment=ggcnn", f"data.path={tiny_h5}", "trainer.max_steps=1",
                          "trainer.max_epochs=1", "data.batch_size=2", "data.test_fraction=0", "test=true"))
    assert Path(result["last_checkpoint"]).is_file() and "metrics" not in result
    assert "no test images" in caplog.text


def test_training_with_no_validation_images_keeps_the_last_checkpoint_without_lightning_warnings(tiny_h5, tmp_path,
                                                                                                 caplog):
    caplog.set_level("INFO")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = train(config(tmp_path, "+experiment=ggcnn", f"data.path={tiny_h5}", "trainer.max_steps=2",
                              "trainer.max_epochs=-1", "data.batch_size=2", "data.val_fraction=0",
                              "data.test_fraction=0", "test=false"))
    assert result["global_step"] == 2 and Path(result["last_checkpoint"]).is_file()
    assert result["best_checkpoint"] == result["last_checkpoint"]
    assert "no validation images" in caplog.text
    # Lightning was not asked to validate (an empty loader) or to monitor a metric nobody logs
    said = " ".join(str(w.message) for w in caught)
    assert "could not find the monitored key" not in said and "DataLoader` across ranks is zero" not in said


def test_lightning_messages_reach_the_root_logger_once():
    import logging
    from tvgd.pipelines.cli import route_lightning_logs
    seen = []

    class Count(logging.Handler):
        def emit(self, record):
            seen.append(record.getMessage())

    root, handler = logging.getLogger(), Count()
    root.addHandler(handler)
    try:
        route_lightning_logs()
        assert not logging.getLogger("lightning").handlers and not logging.getLogger("lightning.pytorch").handlers
        logging.getLogger("lightning.pytorch.utilities.rank_zero").warning("one message")
        assert seen == ["one message"]
    finally:
        root.removeHandler(handler)
