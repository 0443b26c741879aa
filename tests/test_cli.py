"""The command-line tools as a user runs them."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tvgd.datasets import GraspH5Dataset
from tvgd.io import read_depth

REPO = Path(__file__).resolve().parents[1]


def run(*args, cwd=REPO):
    return subprocess.run([sys.executable, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_build_grasp_dataset_cli(cornell_root, tmp_path):
    out = tmp_path / "d.h5"
    r = run("data_tools/build_grasp_dataset.py", f"root={cornell_root}", f"out={out}", "output_size=64",
            "source.crop_size=256", "augment.copies=0", f"hydra.run.dir={tmp_path / 'run'}", "preview=2",
            "progress=false")
    assert r.returncode == 0, r.stderr
    assert len(GraspH5Dataset(out)) == 6
    assert (tmp_path / "run" / "preview.png").is_file()
    assert f"dataset: {out}" in r.stdout


def test_build_cli_bad_input_is_one_clear_line(cornell_root, tmp_path):
    (cornell_root / "01" / "pcd0102r.png").unlink()
    r = run("data_tools/build_grasp_dataset.py", f"root={cornell_root}", f"out={tmp_path / 'd.h5'}",
            f"hydra.run.dir={tmp_path / 'run'}")
    assert r.returncode == 2
    assert "pcd0102cpos.txt: label file has no RGB image beside it (expected pcd0102r.png)" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr


def test_build_cli_help_lists_sources():
    r = run("data_tools/build_grasp_dataset.py", "--help")
    assert r.returncode == 0 and "source: cornell   (options: cornell, jacquard)" in r.stdout


def test_pcd_to_depth_cli(tmp_path):
    rows = [f"0 0 {700 + i % 8} 0 {i}" for i in range(6 * 8) if i != 20]
    header = ("FIELDS x y z rgb index\nSIZE 4 4 4 4 4\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
              f"WIDTH {len(rows)}\nHEIGHT 1\nPOINTS {len(rows)}\nDATA ascii\n")
    (tmp_path / "pcd0100.txt").write_text(header + "\n".join(rows) + "\n")
    r = run("data_tools/cornell_pcd_to_depth.py", f"root={tmp_path}", "height=6", "width=8", "workers=1",
            f"hydra.run.dir={tmp_path / 'run'}")
    assert r.returncode == 0, r.stderr
    d = read_depth(tmp_path / "pcd0100d.tiff")
    assert d.shape == (6, 8) and np.isfinite(d).all() and abs(d[0, 1] - 0.701) < 1e-6
    r = run("data_tools/cornell_pcd_to_depth.py", f"root={tmp_path}", "height=6", "width=8",
            f"hydra.run.dir={tmp_path / 'run'}")
    assert "1 point clouds, 0 to convert" in r.stdout       # resumes: done files are kept


def test_bad_settings_are_one_line_before_any_work(cornell_root, tmp_path):
    from hydra import compose, initialize_config_dir
    sys.path.insert(0, str(REPO / "data_tools"))
    from build_grasp_dataset import settings_from_config

    cases = {"augment.copies=-2": "augment.copies must be an integer, 0 or more",
             "output_size=0": "output_size must be an integer of at least 16",
             "output_size=abc": "output_size must be an integer, got 'abc'",
             "augment.zoom_range=[0,0]": "augment.zoom_range must be [lo, hi] with 0 < lo <= hi <= 1",
             "augment.rotations_deg=[]": "augment.rotations_deg must be a non-empty list"}
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        for override, message in cases.items():
            cfg = compose("build_grasp_dataset", overrides=[f"root={cornell_root}", f"out={tmp_path / 'd.h5'}",
                                                            override])
            with pytest.raises(ValueError, match=re.escape(message)):
                settings_from_config(cfg)
    # as a user runs it: exit 2, one line, no traceback, nothing written
    for override, message in [("augment.copies=-2", "augment.copies must be"), ("shard=3/2", "shard must look like"),
                              (f"out={tmp_path}", "is a folder")]:
        args = [f"root={cornell_root}", f"out={tmp_path / 'd.h5'}", override, f"hydra.run.dir={tmp_path / 'run'}"]
        r = run("data_tools/build_grasp_dataset.py", *args)
        assert r.returncode == 2 and message in r.stderr + r.stdout and "Traceback" not in r.stderr, override
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cornell", "run"]


@pytest.mark.slow
def test_training_and_evaluation_settings_are_checked_before_any_work(tmp_path):
    from hydra import compose, initialize_config_dir

    from tvgd.pipelines.train import train
    cache = tmp_path / "cache"
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        for override, message in [("split=objekt", "split must be 'image' or 'object'"),
                                  ("trainer.max_steps=abc", "trainer.max_steps must be an integer"),
                                  ("model.net.name=resnet", "unknown network 'resnet'")]:
            cfg = compose("train", overrides=[f"paths.output_dir={tmp_path}", f"paths.cache_dir={cache}",
                                              "trainer.accelerator=cpu", override])
            with pytest.raises(ValueError, match=re.escape(message)):
                train(cfg)
    assert not cache.exists()            # the default dataset was not simulated first
    r = run("train.py", "trainer.precision=16", "trainer.accelerator=cpu", f"paths.cache_dir={cache}",
            f"hydra.run.dir={tmp_path / 'run'}")
    assert r.returncode == 2 and "trainer.precision=16 on a CPU" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr and not cache.exists()
    r = run("evaluate.py", "ckpt_path=nothing.ckpt", "precision=16", f"hydra.run.dir={tmp_path / 'eval'}")
    assert r.returncode == 2 and "precision must be 'auto', '32' or 'bf16'" in r.stderr + r.stdout


def test_only_the_projects_own_errors_become_one_line(caplog):
    from tvgd.errors import DataFormatError, SettingsError
    from tvgd.pipelines.cli import clear_errors

    def raising(exc):
        @clear_errors
        def run():
            raise exc
        return run
    for exc in (SettingsError("trials must be at least 1, got 0"), DataFormatError("x.csv", "bad", line=3)):
        with pytest.raises(SystemExit) as e:
            raising(exc)()
        assert e.value.code == 2
    # an error from inside numpy is a bug, not the user's mistake: it keeps its traceback
    with pytest.raises(ValueError, match="could not broadcast"):
        raising(ValueError("could not broadcast input array from shape (3,) into shape (2,)"))()
    assert "a bug in tvgd" in caplog.text
    assert issubclass(SettingsError, ValueError)              # callers that catch ValueError still work


def test_the_pipeline_registry_refuses_an_unknown_name():
    from omegaconf import OmegaConf

    from tvgd.errors import SettingsError
    from tvgd.pipelines.registry import PIPELINES, run_pipeline
    assert {"grasp_training", "stability", "contact_learning", "height_vae", "height_regressor", "grasp_test",
            "plan", "force_control"} == set(PIPELINES)
    with pytest.raises(SettingsError, match="pipeline must be one of"):
        run_pipeline(OmegaConf.create({"pipeline": "tvgd.pipelines.train.train"}))
    with pytest.raises(SettingsError, match="planning needs image=RGB.png and depth=D.tiff"):
        run_pipeline(OmegaConf.create({"pipeline": "plan", "image": None, "depth": None}))


def test_the_patch_datamodule_serves_its_split():
    from tvgd.datasets import PatchDataModule
    patches = np.arange(10 * 2 * 8 * 8, dtype=np.float32).reshape(10, 2, 8, 8)
    dm = PatchDataModule(patches, train_rows=[0, 1, 2, 3, 4, 5, 6], val_rows=[7, 8, 9], batch_size=3)
    train = [b[0] for b in dm.train_dataloader()]
    assert [len(b) for b in train] == [3, 3]                       # the incomplete last batch is dropped
    val = np.concatenate([b[0].numpy() for b in dm.val_dataloader()])
    np.testing.assert_array_equal(val, patches[7:])


@pytest.mark.parametrize("override,match", [
    ({"seed": -1}, "seed must be a whole number, 0 or more, got -1"),
    ({"seed": 1.5}, "seed must be a whole number"),
    ({"force_control": {"calibration_seed": -2}}, "force_control.calibration_seed must be a whole number"),
    ({"workers": 0}, "workers must be a positive number of processes"),
    ({"preview": -3}, "preview must be a whole number of images, 0 or more"),
    ({"n_scenes": 0}, "n_scenes must be a whole number, at least 1"),
    ({"model": {"lr": -1.0}}, "model.lr must be above 0"),
    ({"grasp_depth": float("nan")}, "grasp_depth must be a finite number, got nan"),
    ({"camera": {"fov": float("inf")}}, "camera.fov must be a finite number"),
])
def test_settings_that_failed_after_work_started_are_refused_at_the_door(override, match):
    from omegaconf import OmegaConf
    from tvgd.errors import SettingsError
    from tvgd.pipelines.cli import check_at_the_door
    good = {"seed": 0, "workers": None, "preview": 4, "n_scenes": 3, "model": {"lr": 1e-3}, "grasp_depth": 0.015,
            "camera": {"fov": 45.0}, "force_control": {"calibration_seed": 1}, "num_workers": 0}
    check_at_the_door(OmegaConf.create(good))
    bad = OmegaConf.merge(OmegaConf.create(good), OmegaConf.create(override))
    with pytest.raises(SettingsError, match=match):
        check_at_the_door(bad)


def test_a_benchmark_given_a_bad_user_folder_says_so_in_one_line(tmp_path):
    (tmp_path / "labels.csv").write_text("x\n")
    r = subprocess.run([sys.executable, str(REPO / "benchmarks" / "tactile.py"), "--digit", str(tmp_path),
                        "--images", "1"], capture_output=True, text=True, cwd=REPO / "benchmarks", timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and f"tactile.py: {tmp_path}" in r.stderr


def test_a_component_refusing_its_setting_inside_hydra_instantiate_is_one_line(tmp_path):
    from tvgd.datasets import BuildSettings, build_grasp_dataset, write_synthetic_cornell
    root = write_synthetic_cornell(tmp_path / "cornell", n_images=3, seed=1)
    h5 = build_grasp_dataset(root, tmp_path / "g.h5", BuildSettings(output_size=32, crop_size=64), progress=False,
                             workers=1)
    r = run("train.py", "+experiment=ggcnn_force", f"data.path={h5}", "input_size=32", "data.test_fraction=1.5",
            f"hydra.run.dir={tmp_path / 'run'}")
    assert r.returncode == 2 and "data.test_fraction must be a fraction in [0, 1], got 1.5" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr and "bug in tvgd" not in r.stderr + r.stdout
