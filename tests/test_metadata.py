"""What rides along with the files: the modes outputs get, the names results are recorded under,
the yes/no settings, and the provenance a checkpoint carries."""

import os
import stat

import pytest


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_outputs_get_the_umasks_mode_not_owner_only(tmp_path, umask, mode):
    from tvgd.io.atomic import atomic_path, write_text_atomic
    old = os.umask(umask)
    try:
        write_text_atomic(tmp_path / "metrics.json", "{}")
        with atomic_path(tmp_path / "table.md") as tmp:          # a writer that makes its own file
            tmp.unlink()
            tmp.write_text("| a |\n")
    finally:
        os.umask(old)
    for name in ("metrics.json", "table.md"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode


def test_every_boolean_setting_in_conf_takes_only_true_or_false():
    from omegaconf import OmegaConf
    from tvgd.errors import SettingsError
    from tvgd.pipelines.cli import INT_OR_BOOL, boolean_settings, check_booleans
    found = boolean_settings()
    # the scan puts each group's keys under its package, and finds those a defaults list moves
    assert {"appearance.enabled", "depth_noise.inpaint", "trainer.deterministic", "test.novel_materials",
            "data.persistent_workers", "persistent_workers", "model.net.checkpointing", "progress"} <= found
    assert len(found) >= 20
    for path in sorted(found):
        for good in (True, False):
            cfg = OmegaConf.create({})
            OmegaConf.update(cfg, path, good, force_add=True)
            check_booleans(cfg)
        for bad in ("no", "maybe", 0, "0", 1.0):
            if path in INT_OR_BOOL and isinstance(bad, int):
                continue                                    # fast_dev_run=0: Lightning's own integer
            cfg = OmegaConf.create({})
            OmegaConf.update(cfg, path, bad, force_add=True)
            with pytest.raises(SettingsError, match=f"^{path} must be true or false, got {bad!r}$"):
                check_booleans(cfg)


def test_a_yes_no_override_is_refused_at_the_command_line_before_anything_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    repo = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "data_tools/build_sim_grasp_dataset.py", f"out={tmp_path / 'sim'}",
                        "n_scenes=1", "appearance.enabled=no", f"hydra.run.dir={tmp_path / 'run'}"],
                       cwd=repo, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "appearance.enabled must be true or false, got 'no'" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr and not (tmp_path / "sim").exists()


VALID_RECORD = {
    "data": "data/sim300f_160c.h5", "train_images": 240,
    "simulation": {"stream": "train", "seed": 0, "n_scenes": 300, "families": ["carton", "felt", "metal"],
                   "exclude_families": [], "safety_factor": 1.5, "appearance_enabled": False, "dataset_version": 2,
                   "depth_noise": {"sigma": 0.0008, "edge_jump": 0.01, "inpaint": False}},
    "label_force_n": {"grasps": 2301, "median": 1.63, "median_by_family": {"carton": 6.9, "felt": 0.96},
                      "learnability_r2": 0.59},
    "fixed95_force_n": 19.84}


def _edited(path, value):
    import copy
    record = copy.deepcopy(VALID_RECORD)
    node = record
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return record


_DELETE = object()


@pytest.mark.parametrize("path,value,expected", [
    (("fixed95_force_n",), float("nan"), "training_data.fixed95_force_n: input should be a finite number, got nan"),
    (("fixed95_force_n",), -3.0, "training_data.fixed95_force_n: input should be greater than 0, got -3.0"),
    (("fixed95_force_n",), True, "training_data.fixed95_force_n: input should be a valid number, got True"),
    (("fixed95_force_n",), "19.8", "training_data.fixed95_force_n: input should be a valid number, got '19.8'"),
    (("fixed95_force_n",), list(range(10**6)), "training_data.fixed95_force_n: input should be a valid number, got [0, 1, 2, 3, ...]"),
    (("simulation",), "train", "training_data.simulation: input should be a valid dictionary"),
    (("simulation", "families"), _DELETE, "training_data.simulation.families: field required, got nothing"),
    (("simulation", "families"), ["felt"] * 65, "training_data.simulation.families: list should have at most 64 items"),
    (("simulation", "stream"), "FORCE_TEST", "training_data.simulation.stream: input should be 'train' or 'force_test'"),
    (("simulation", "depth_noise", "bogus"), 1.0, "training_data.simulation.depth_noise.bogus: extra inputs are not permitted"),
    (("simulation", "appearance_enabled"), "no", "training_data.simulation.appearance_enabled: input should be a valid boolean"),
    (("label_force_n", "median"), 0.0, "training_data.label_force_n.median: input should be greater than 0"),
    (("label_force_n", "median_by_family", "plutonium"), 1.0, "training_data.label_force_n.median_by_family.plutonium"),
])
def test_a_bad_training_record_is_refused_in_one_line_naming_the_field(path, value, expected):
    from tvgd.errors import DataFormatError
    from tvgd.io.records import checked_training_record
    with pytest.raises(DataFormatError) as e:
        checked_training_record(_edited(path, value), "run/last.ckpt")
    assert str(e.value).startswith(f"run/last.ckpt: {expected}") and "\n" not in str(e.value)
    assert len(str(e.value)) < 300


def test_a_valid_training_record_reads_back_as_written():
    from tvgd.io.records import checked_training_record
    assert checked_training_record(VALID_RECORD, "x.ckpt") == VALID_RECORD
    assert checked_training_record(None, "x.ckpt") is None


LEAVES = [("data",), ("train_images",), ("fixed95_force_n",), ("simulation",), ("simulation", "stream"),
          ("simulation", "seed"), ("simulation", "families"), ("simulation", "safety_factor"),
          ("simulation", "appearance_enabled"), ("simulation", "depth_noise"), ("simulation", "depth_noise", "sigma"),
          ("simulation", "depth_noise", "inpaint"), ("label_force_n",), ("label_force_n", "grasps"),
          ("label_force_n", "median"), ("label_force_n", "median_by_family"),
          ("label_force_n", "median_by_family", "felt"), ("label_force_n", "learnability_r2")]


def test_random_edits_of_a_training_record_read_exactly_or_are_refused():
    from hypothesis import given, settings, strategies as st
    from tvgd.errors import DataFormatError
    from tvgd.io.records import checked_training_record
    values = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True),
                       st.text(max_size=8), st.lists(st.floats(0, 5), max_size=3),
                       st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
                       st.sampled_from(["train", "force_test", "felt", "carton"]))

    @settings(max_examples=300, deadline=None)
    @given(st.sampled_from(LEAVES), values)
    def check(path, value):
        record = _edited(path, value)
        try:
            read = checked_training_record(record, "x.ckpt")
        except DataFormatError as e:
            assert str(e).startswith("x.ckpt: training_data.") and "\n" not in str(e)
            return
        node = read
        for key in path:
            node = node[key]
        assert node == value and type(node) in (type(value), float)     # an integer number reads as a float
    check()


@pytest.fixture(scope="module")
def tiny_force_checkpoint(tmp_path_factory):
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from test_training import config
    from tvgd.datasets import BuildSettings, build_grasp_dataset, write_synthetic_cornell
    from tvgd.pipelines.train import train
    tmp = tmp_path_factory.mktemp("ckpt")
    root = write_synthetic_cornell(tmp / "cornell", n_images=4, seed=3)
    h5 = build_grasp_dataset(root, tmp / "tiny.h5", BuildSettings(output_size=32, crop_size=320), progress=False,
                             workers=1)
    cfg = config(tmp / "run", "+experiment=ggcnn_force", f"data.path={h5}", "trainer.max_epochs=1", "test=false")
    return train(cfg)["last_checkpoint"]


def test_a_checkpoint_with_a_bad_record_is_refused_on_load_before_the_force_experiment_simulates(
        tiny_force_checkpoint, tmp_path):
    import torch
    from tvgd.errors import DataFormatError
    from tvgd.force_control import experiment
    from tvgd.models.checkpoints import load_checkpoint
    ckpt = torch.load(tiny_force_checkpoint, weights_only=True)
    assert load_checkpoint(tiny_force_checkpoint)["hyper_parameters"]["training_data"]["fixed95_force_n"] > 0
    ckpt["hyper_parameters"]["training_data"]["fixed95_force_n"] = float("nan")
    bad = tmp_path / "bad.ckpt"
    torch.save(ckpt, bad)
    with pytest.raises(DataFormatError, match=r"bad.ckpt: training_data.fixed95_force_n: input should be a finite"):
        experiment.run_force_experiment(bad, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
