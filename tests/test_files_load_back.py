"""Every file the project writes loads back, and no file or setting is trusted blindly.

Each defect found by trying bad inputs as a new user would has a test here: the file or
setting is refused with a message that names it, before any expensive work and before any
large allocation.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from tvgd.contact_learning.experiment import ExperimentSettings, experiment_tasks
from tvgd.contact_learning.learner import InstanceLearner
from tvgd.contact_learning.task import ContactTaskSettings
from tvgd.io import DataFormatError
from tvgd.models.checkpoints import load_checkpoint
from tvgd.models.ggcnn import GGCNN
from tvgd.models.patch_vae import PatchVAE, load_patch_vae, save_patch_vae
from tvgd.parallel import build_in_chunks, check_output_file, cluster, ordered_map
from tvgd.stability.models import PAPER_MODELS, TUNED_MODELS, load_model, make_model, save_model
from tvgd.stability.table import read_tactile_table
from tvgd.tactile import FSRModel

ROOT = Path(__file__).resolve().parents[1]


# ---- 1. the stability models load back ------------------------------------------------------
@pytest.mark.parametrize("n_features", [4, 15, 16, 72])
def test_every_stability_model_loads_back_and_predicts_the_same(tmp_path, n_features):
    # 15 or fewer taxels make KNN keep a KD-tree with its distance metric; tuned models hold
    # GridSearchCV's scorer: both were missing from the trusted list
    rng = np.random.default_rng(n_features)
    x = rng.normal(size=(48, n_features))
    y = (x[:, 0] + 0.3 * rng.normal(size=48) > 0).astype(int)
    for name in PAPER_MODELS + TUNED_MODELS:          # the forest is tuned_forest
        model = make_model(name, inner_folds=2).fit(x, y)
        path = save_model(model, tmp_path / f"{name}.skops")
        loaded = load_model(path)
        np.testing.assert_array_equal(loaded.predict_proba(x), model.predict_proba(x), err_msg=name)


def test_a_model_fitted_on_another_width_or_poisoned_with_nan_is_refused_on_load(tmp_path):
    from tvgd.stability.deploy import OnnxPredictor, to_onnx_bytes
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(40, 6)), np.arange(40) % 2
    model = make_model("lr").fit(x, y)
    path = save_model(model, tmp_path / "model.skops")
    assert load_model(path, features=6) is not None
    with pytest.raises(DataFormatError, match="model.skops: the model takes 6 features, but this pipeline gives it 64"):
        load_model(path, features=64)
    step = model.steps[-1][1] if hasattr(model, "steps") else model
    step.coef_[0, 2] = np.nan
    save_model(model, tmp_path / "poisoned.skops")
    with pytest.raises(DataFormatError, match=r"poisoned.skops: .*coef_ holds NaN or infinite values"):
        load_model(tmp_path / "poisoned.skops")
    onnx = tmp_path / "model.onnx"
    onnx.write_bytes(to_onnx_bytes(make_model("lr").fit(x, y), 6))
    assert OnnxPredictor.load(onnx, features=6).features == 6
    with pytest.raises(DataFormatError, match="model.onnx: the graph takes 6 features, but this pipeline gives it 64"):
        OnnxPredictor.load(onnx, features=64)


def test_the_height_regressors_load_back(tmp_path):
    from tvgd.height.regression import REGRESSOR_NAMES, TRUSTED_TYPES, make_regressor
    from tvgd.io.sklearn_models import load_sklearn_model, save_sklearn_model
    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 4))
    y = x[:, 0] + 0.1 * rng.normal(size=30)
    for name in REGRESSOR_NAMES:
        model = make_regressor(name, inner_folds=2).fit(x, y).best_estimator_
        loaded = load_sklearn_model(save_sklearn_model(model, tmp_path / f"{name}.skops"), TRUSTED_TYPES)
        np.testing.assert_array_equal(loaded.predict(x), model.predict(x), err_msg=name)


# ---- 2. the tactile table reader never drops or replaces data ----------------------------------
def _csv(tmp_path, text, name="t.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


BASE = "object,stable,t0,t1\ncup,1,1.0,2.0\ncup,0,1.5,2.5\nbox,1,0.5,0.1\nbox,0,7,8\n"


def test_duplicated_column_names_are_refused(tmp_path):
    path = _csv(tmp_path, BASE.replace("t0,t1", "t0,t0"))
    with pytest.raises(DataFormatError, match=r"t\.csv:1: column names \['t0'\] appear more than once"):
        read_tactile_table(path, group_column="object")


@pytest.mark.parametrize("row", [2, 4])
@pytest.mark.parametrize("cell", ["", "abc"])
def test_a_bad_taxel_cell_is_refused_in_any_row(tmp_path, row, cell):
    lines = BASE.splitlines()
    parts = lines[row - 1].split(",")
    parts[2] = cell                                  # t0 of that line
    lines[row - 1] = ",".join(parts)
    path = _csv(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=rf"t\.csv:{row}: column 't0': '{cell}' is not a number"):
        read_tactile_table(path, group_column="object")


def test_the_label_or_group_cannot_be_a_feature(tmp_path):
    path = _csv(tmp_path, BASE)
    for columns in (["stable", "t0"], ["object", "t1"]):
        with pytest.raises(DataFormatError, match="label or group column"):
            read_tactile_table(path, group_column="object", feature_columns=columns)
    # a pattern that matches the label leaves it out
    assert read_tactile_table(path, group_column="object", feature_columns="*").feature_names == ["t0", "t1"]


def test_a_byte_order_mark_is_not_part_of_the_header(tmp_path):
    path = _csv(tmp_path, "\ufeff" + BASE)
    table = read_tactile_table(path, group_column="object")
    assert table.group_names == ["box", "cup"] and table.feature_names == ["t0", "t1"]


def test_latin1_bytes_name_the_file_and_line(tmp_path):
    path = _csv(tmp_path, BASE.replace("box,0", "bo\u00eete,0"), encoding="latin-1")
    with pytest.raises(DataFormatError, match=r"t\.csv:5: byte 0xee is not UTF-8"):
        read_tactile_table(path, group_column="object")


def test_values_beyond_float32_are_refused_at_the_reader(tmp_path):
    path = _csv(tmp_path, BASE.replace("0.5,0.1", "1e308,0.1"))
    with pytest.raises(DataFormatError, match=r"t\.csv:4: column 't0': '1e308' is outside float32's finite range"):
        read_tactile_table(path, group_column="object")


def _h5(tmp_path, **datasets):
    path = tmp_path / "t.h5"
    with h5py.File(path, "w") as f:
        for name, value in datasets.items():
            f.create_dataset(name, data=value)
    return path


def test_hdf5_columns_of_the_wrong_length_or_rank_are_refused(tmp_path):
    y = np.array([0, 1, 0, 1])
    cols = {f"t{k}": np.arange(4.0) + k for k in range(3)}
    with pytest.raises(DataFormatError, match=r"dataset 't3' has shape \(3,\)"):
        read_tactile_table(_h5(tmp_path, stable=y, t3=np.zeros(3), **cols))
    with pytest.raises(DataFormatError, match=r"dataset 't3' has shape \(4, 2\)"):
        read_tactile_table(_h5(tmp_path, stable=y, t3=np.zeros((4, 2)), **cols))
    with pytest.raises(DataFormatError, match=r"dataset 'stable' \(the label\) has shape \(4, 1\)"):
        read_tactile_table(_h5(tmp_path, stable=y[:, None], **cols))
    with pytest.raises(DataFormatError, match=r"dataset 'stable' \(the label\) has shape \(\)"):
        read_tactile_table(_h5(tmp_path, stable=1, **cols))
    with pytest.raises(DataFormatError, match=r"dataset 'features' has shape \(\)"):
        read_tactile_table(_h5(tmp_path, stable=y, features=3.0))
    with pytest.raises(DataFormatError, match=r"dataset 'object' has shape \(4, 2\)"):
        read_tactile_table(_h5(tmp_path, stable=y, object=np.zeros((4, 2)), **cols), group_column="object")
    with pytest.raises(DataFormatError, match=r"dataset 'object' has shape \(3,\); expected \(4,\)"):
        read_tactile_table(_h5(tmp_path, stable=y, object=np.zeros(3), **cols), group_column="object")
    table = read_tactile_table(_h5(tmp_path, stable=y, **cols))
    assert table.feature_names == ["t0", "t1", "t2"]


# ---- 3. a contact-learning memory is checked before it is resumed ----------------------------------
LIMITS = np.array([0.05, 0.05, 0.0125, np.pi / 2])


def _memory(tmp_path, name="memory_contact_run0.h5", n_features=5):
    rng = np.random.default_rng(0)
    learner = InstanceLearner(n_features, LIMITS, k=4, rng=np.random.default_rng(1))
    for i in range(6):
        learner.record(rng.normal(size=n_features), rng.uniform(-LIMITS, LIMITS), float(i % 2), i - 1)
    return learner.save(tmp_path / name)


@pytest.mark.parametrize("field,corrupt,message", [
    ("features", lambda v: v.__setitem__((2, 1), np.nan), "'features': entry 2 is not finite"),
    ("features", lambda v: v.__setitem__((3, 0), np.inf), "'features': entry 3 is not finite"),
    ("rewards", lambda v: v.__setitem__(1, np.nan), "'rewards': entry 1 is not finite"),
    ("rewards", lambda v: v.__setitem__(4, 1e6), "'rewards': entry 4 is 1000000.0"),
    ("actions", lambda v: v.__setitem__((0, 2), 12.5), r"'actions': entry 0 .* outside the correction limits"),
    ("parents", lambda v: v.__setitem__(2, 4), "'parents': entry 2 names parent 4"),
])
def test_a_corrupt_memory_is_refused(tmp_path, field, corrupt, message):
    path = _memory(tmp_path)
    with h5py.File(path, "r+") as f:
        values = f[field][()]
        corrupt(values)
        del f[field]
        f.create_dataset(field, data=values)
    with pytest.raises(DataFormatError, match=message):
        InstanceLearner.load(path)


def test_a_memory_with_bad_attributes_or_other_settings_is_refused(tmp_path):
    path = _memory(tmp_path)
    restored = InstanceLearner.load(path, n_features=5, limits=LIMITS, k=4)
    assert restored.n == 6 and restored.k == 4
    with pytest.raises(DataFormatError, match=r"made with k = 4, the settings ask for 8"):
        InstanceLearner.load(path, k=8)
    with pytest.raises(DataFormatError, match=r"made with limits = \[0.05"):
        InstanceLearner.load(path, limits=LIMITS * 2)
    with h5py.File(path, "r+") as f:
        f.attrs["k"] = -3
    with pytest.raises(DataFormatError, match="attribute 'k' must be a positive integer"):
        InstanceLearner.load(path)


def test_resume_refuses_a_folder_without_memories_and_a_memory_of_other_settings(tmp_path):
    task, s = ContactTaskSettings(), ExperimentSettings(methods=("contact",), runs=1, attempts=2, policy="paper")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="has no learner memory memory_contact_run0.h5"):
        experiment_tasks(task, s, tmp_path / "out", resume_from=empty)
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    from tvgd.contact_learning.experiment import N_FEATURES
    _memory(earlier, n_features=N_FEATURES["contact"])
    tasks = experiment_tasks(task, s, tmp_path / "out", resume_from=earlier)
    assert tasks[0][5] == str(earlier / "memory_contact_run0.h5")
    with pytest.raises(DataFormatError, match="made with k = 4, the settings ask for 8"):
        experiment_tasks(task, ExperimentSettings(methods=("contact",), runs=1, attempts=2, k=8, policy="paper"),
                         tmp_path / "out", resume_from=earlier)
    with pytest.raises(DataFormatError, match="made with policy = 'paper', the settings ask for 'recover'"):
        experiment_tasks(task, ExperimentSettings(methods=("contact",), runs=1, attempts=2),
                         tmp_path / "out", resume_from=earlier)


# ---- 4. a small file cannot make a loader allocate gigabytes ----------------------------------------
def _under_memory_limit(code: str, limit_gib: float = 1.5) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter whose address space may grow by ``limit_gib`` past
    what its imports took: a loader that allocates what a file declares fails fast there."""
    program = textwrap.dedent("""
        import resource, sys
        import h5py, numpy, torch, safetensors.torch
        import tvgd.models.checkpoints, tvgd.models.patch_vae, tvgd.stability.table
        from tvgd.io import DataFormatError
        vm = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmSize"))
        resource.setrlimit(resource.RLIMIT_AS, (vm + int(__LIMIT__ * 2**30), resource.RLIM_INFINITY))
        try:
            __CODE__
        except DataFormatError as e:
            print("refused:", e)
            sys.exit(3)
    """).replace("__LIMIT__", str(limit_gib)).replace("__CODE__", code)
    return subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=120)


def _ggcnn_checkpoint(path, net_config=None, **hp):
    net_config = net_config or {"name": "ggcnn", "inputs": "depth", "force_channels": 1}
    state = {f"net.{k}": v for k, v in GGCNN(inputs="depth", force_channels=1).state_dict().items()}
    torch.save({"state_dict": state, "hyper_parameters": {"net_config": net_config, "width_scale": 40.0,
                                                          "fsr": {}, **hp}}, path)
    return path


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads the address-space size from /proc")
def test_oversized_declarations_are_refused_before_allocation(tmp_path):
    # a checkpoint that names a UG-Net of 9.6 GB but stores a small GG-CNN's weights
    huge = _ggcnn_checkpoint(tmp_path / "huge.ckpt", {"name": "ugnet", "widths": [16384] * 5})
    r = _under_memory_limit(f"tvgd.models.checkpoints.load_checkpoint({str(huge)!r})")
    assert r.returncode == 3 and "do not fit the network" in r.stdout, r.stderr[-2000:]
    # VAE metadata describing a network of more than 8 GB: refused by its size, before it is built
    from safetensors.torch import save_file
    vae = tmp_path / "vae.safetensors"
    save_file({"w": torch.zeros(3)}, str(vae),
              metadata={"patch_vae": json.dumps({"channels": 7, "size": 256, "latent": 16, "width": 4096})})
    r = _under_memory_limit(f"tvgd.models.patch_vae.load_patch_vae({str(vae)!r})")
    assert r.returncode == 3 and "parameters, more than 50,000,000: not built" in r.stdout, r.stderr[-2000:]
    # a few kilobytes of HDF5 declaring 10 GiB of features
    table = tmp_path / "table.h5"
    with h5py.File(table, "w") as f:
        f.create_dataset("stable", data=np.arange(40) % 2)
        f.create_dataset("features", shape=(40, 2, 4096, 4096), dtype="f4", chunks=(1, 1, 64, 64))
    assert table.stat().st_size < 100_000
    r = _under_memory_limit(f"tvgd.stability.table.read_tactile_table({str(table)!r})")
    assert r.returncode == 3 and "taxels per grasp" in r.stdout, r.stderr[-2000:]


def test_bad_vae_files_get_one_line(tmp_path):
    from safetensors.torch import save_file
    good = save_patch_vae(PatchVAE(channels=2, size=8, latent=2, width=4), tmp_path / "good.safetensors")
    assert load_patch_vae(good).config["width"] == 4
    state = {k: v.contiguous() for k, v in PatchVAE(channels=2, size=8, latent=2, width=4).state_dict().items()}
    cases = {"not json": ("{width: 4", "not valid JSON"),
             "negative": (json.dumps({"channels": 2, "size": 8, "latent": -2, "width": 4}),
                          r"patch_vae.latent: input should be greater than or equal to 1, got -2"),
             "not a multiple of 8": (json.dumps({"channels": 2, "size": 12, "latent": 2, "width": 4}), "multiple of 8")}
    for name, (meta, message) in cases.items():
        path = tmp_path / f"{name}.safetensors"
        save_file(state, str(path), metadata={"patch_vae": meta})
        with pytest.raises(DataFormatError, match=message):
            load_patch_vae(path)
    missing = tmp_path / "missing.safetensors"
    save_file({k: v for k, v in state.items() if not k.startswith("mean.")}, str(missing),
              metadata={"patch_vae": json.dumps({"channels": 2, "size": 8, "latent": 2, "width": 4})})
    with pytest.raises(DataFormatError, match=r"missing tensors \['mean.weight'"):
        load_patch_vae(missing)


def test_bad_checkpoints_get_one_line(tmp_path):
    assert load_checkpoint(_ggcnn_checkpoint(tmp_path / "good.ckpt"))["hyper_parameters"]["width_scale"] == 40.0
    extra = torch.load(tmp_path / "good.ckpt", weights_only=True)
    extra["state_dict"]["optimiser_note"] = torch.zeros(1)
    torch.save(extra, tmp_path / "extra.ckpt")
    with pytest.raises(DataFormatError, match=r"besides the network's"):
        load_checkpoint(tmp_path / "extra.ckpt")
    extra["state_dict"].pop("optimiser_note")
    extra["state_dict"]["net.unknown"] = torch.zeros(1)
    torch.save(extra, tmp_path / "extra_net.ckpt")
    with pytest.raises(DataFormatError, match=r"unexpected \['unknown'\]"):
        load_checkpoint(tmp_path / "extra_net.ckpt")
    negative = _ggcnn_checkpoint(tmp_path / "neg.ckpt", {"name": "ggcnn", "inputs": "depth", "force_channels": -1})
    with pytest.raises(DataFormatError, match="does not describe a network that can be built"):
        load_checkpoint(negative)
    with pytest.raises(DataFormatError, match="width_scale must be a positive number"):
        load_checkpoint(_ggcnn_checkpoint(tmp_path / "nan.ckpt", width_scale=float("nan")))
    with pytest.raises(DataFormatError, match="fsr.k must be non-zero"):
        load_checkpoint(_ggcnn_checkpoint(tmp_path / "k0.ckpt", fsr={"k": 0.0}))


@pytest.mark.parametrize("damage,match", [
    (lambda t: torch.full_like(t, float("nan")), r"has \d+ of \d+ values NaN or infinite"),
    (lambda t: t.to(torch.int64), "is int64, expected a floating type"),
    (lambda t: torch.where(torch.arange(t.numel()).reshape(t.shape) == 0, torch.tensor(float("inf")), t),
     "has 1 of"),
])
def test_weights_that_cannot_compute_are_refused_on_load(tmp_path, damage, match):
    """A checkpoint whose weights are NaN, infinite or cast to integers evaluated to IoU 0.0 and
    exit 0; it is refused on load, naming the weight, for .ckpt and .safetensors alike."""
    from tvgd.planning import export_safetensors
    from tvgd.models.checkpoints import load_safetensors
    good = _ggcnn_checkpoint(tmp_path / "good.ckpt")
    ckpt = torch.load(good, weights_only=True)
    name = next(k for k, v in ckpt["state_dict"].items() if v.dim() > 1)
    ckpt["state_dict"][name] = damage(ckpt["state_dict"][name])
    torch.save(ckpt, tmp_path / "bad.ckpt")
    with pytest.raises(DataFormatError, match=f"bad.ckpt: weight {name} " + match):
        load_checkpoint(tmp_path / "bad.ckpt")
    exported, _ = export_safetensors(good, tmp_path / "w.safetensors")
    from safetensors.torch import load_file, save_file
    state = load_file(str(exported))
    state[name[len("net."):]] = damage(state[name[len("net."):]]).contiguous()
    save_file(state, str(exported))
    with pytest.raises(DataFormatError, match="w.safetensors: weight .* " + match):
        load_safetensors(exported)


def test_train_refuses_a_text_file_as_checkpoint_before_any_data(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("not a checkpoint\n")
    r = subprocess.run([sys.executable, "train.py", f"ckpt_path={notes}", f"paths.cache_dir={tmp_path / 'cache'}",
                        f"hydra.run.dir={tmp_path / 'run'}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "notes.txt: not a checkpoint torch can read" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "cache").exists()          # the default dataset was not simulated


# ---- 5. settings are checked before the work ------------------------------------------------------
def test_out_of_range_settings_are_refused_when_built():
    from tvgd.height.dataset import HeightDatasetSettings
    from tvgd.stability.closed_loop import ClosedLoopSettings
    for aperture in (2.0, -1.0):
        with pytest.raises(ValueError, match="lifted_aperture"):
            ContactTaskSettings(lifted_aperture=aperture)
    with pytest.raises(ValueError, match="offsets must be distinct heights within"):
        HeightDatasetSettings(offsets=(5.0, -5.0))
    with pytest.raises(ValueError, match="depth_noise must be 0 or more"):
        HeightDatasetSettings(depth_noise=-1.0)
    with pytest.raises(ValueError, match="fsr.k must be non-zero"):
        FSRModel(k=0.0)
    with pytest.raises(ValueError, match=r"closed_loop.threshold must be a probability in \(0, 1\), got 1.5"):
        ClosedLoopSettings(threshold=1.5)
    for workers in (0, -1):
        with pytest.raises(ValueError, match="workers must be a positive number"):
            list(ordered_map(abs, [1, 2], workers=workers))


def test_the_closed_loop_threshold_is_checked_before_the_simulation(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    import tvgd.pipelines.stability as pipeline
    monkeypatch.setattr(pipeline, "load_table", lambda cfg: pytest.fail("the table was loaded or simulated"))
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", ["+experiment=stability_ensemble", "closed_loop.threshold=1.5",
                                f"paths.output_dir={tmp_path}"])
    with pytest.raises(ValueError, match="closed_loop.threshold must be a probability"):
        pipeline.run_stability(cfg)
    assert not (tmp_path / "metrics.json").exists()


def _write_chunk(task):
    path, settings, indices = task
    from tvgd.io.atomic import atomic_path
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, value=np.array(indices) * settings["scale"])
    return len(indices)


def _join_chunks(paths, out, settings):
    from tvgd.io.atomic import atomic_path
    with atomic_path(out, suffix=".h5") as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("value", data=np.concatenate([np.load(p)["value"] for p in paths]))
        f.attrs["settings"] = json.dumps(settings)


def _build(out, settings=None, workers=1):
    settings = settings or {"scale": 3}
    return build_in_chunks(out, settings, 10, 4, _write_chunk, lambda paths, o: _join_chunks(paths, o, settings),
                           workers=workers, progress=False)


def test_a_chunked_build_checks_its_output_before_simulating(tmp_path):
    folder = tmp_path / "a_folder"
    folder.mkdir()
    with pytest.raises(DataFormatError, match="exists and is not a file"):
        _build(folder)
    assert not (tmp_path / "a_folder.parts").exists()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 10)
    with pytest.raises(DataFormatError, match="truncated.h5: exists and is not an HDF5 dataset.*never replaced"):
        _build(truncated)
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    with pytest.raises(ValueError, match="out: cannot write to the folder"):
        _build(blocked / "sub" / "out.h5")
    with pytest.raises(ValueError, match="workers must be a positive number"):
        _build(tmp_path / "w.h5", workers=0)
    with pytest.raises(DataFormatError, match="exists and is not a file"):
        check_output_file(folder, "csv")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_output_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(ValueError, match="out: cannot write to the folder"):
            _build(ro / "out.h5")
    finally:
        ro.chmod(0o755)


def test_an_empty_chunk_file_is_simulated_again(tmp_path):
    clean = _build(tmp_path / "clean.h5")
    out = tmp_path / "resumed.h5"
    parts = tmp_path / "resumed.h5.parts"
    parts.mkdir()
    (parts / "manifest.json").write_text(json.dumps({"settings": {"scale": 3}, "n_items": 10, "chunk": 4}))
    (parts / "chunk_00001.npz").write_bytes(b"")          # damaged outside the build
    _build(out)
    with h5py.File(clean) as a, h5py.File(out) as b:
        np.testing.assert_array_equal(a["value"][()], b["value"][()])
        np.testing.assert_array_equal(b["value"][()], np.arange(10) * 3)


def test_a_dask_executor_that_does_not_answer_is_one_line_within_seconds(monkeypatch):
    pytest.importorskip("distributed")
    import time

    import tvgd.parallel as parallel
    with pytest.raises(ValueError, match="local:N needs at least one worker"):
        with cluster("local:0"):
            pass
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 2)
    start = time.monotonic()
    with pytest.raises(ValueError, match=r"executor='tcp://127.0.0.1:1': no Dask scheduler answered within 2 s"):
        with cluster("tcp://127.0.0.1:1"):
            pass
    assert time.monotonic() - start < 15


def test_a_killed_writes_temporary_is_removed_when_the_build_resumes(tmp_path):
    import tempfile

    from tvgd.io.atomic import remove_stale_temporaries
    clean = _build(tmp_path / "clean.h5")
    parts = tmp_path / "resumed.h5.parts"
    parts.mkdir()
    # what atomic_path leaves when its process is killed mid-write (os._exit skips its clean-up)
    fd, stale = tempfile.mkstemp(prefix=".chunk_00000.npz.", suffix=".npz", dir=parts)
    os.close(fd)
    keep = parts / ".notes"                       # a hidden file that is not a temporary stays
    keep.write_text("mine")
    assert remove_stale_temporaries(parts) == 1 and not Path(stale).exists() and keep.exists()
    fd, stale = tempfile.mkstemp(prefix=".chunk_00001.npz.", suffix=".npz", dir=parts)
    os.close(fd)
    out = _build(tmp_path / "resumed.h5")             # resumes past the stale temporary
    with h5py.File(clean) as a, h5py.File(out) as b:
        np.testing.assert_array_equal(a["value"][()], b["value"][()])


def test_one_resume_policy_discards_parts_made_for_another_build(tmp_path, caplog):
    from tvgd.parallel import resume_parts
    parts = tmp_path / "out.h5.parts"
    resume_parts(parts, {"settings": {"scale": 3}})
    (parts / "chunk_00000.npz").write_bytes(b"done")
    resume_parts(parts, {"settings": {"scale": 3}})            # the same build: resumed, the chunk kept
    assert (parts / "chunk_00000.npz").exists()
    with caplog.at_level("WARNING"):
        resume_parts(parts, {"settings": {"scale": 4}})        # another build: discarded, saying why
    assert not (parts / "chunk_00000.npz").exists() and "made with another settings" in caplog.text
    # a finished output made with other settings is refused, never overwritten
    out = _build(tmp_path / "finished.h5")
    with pytest.raises(DataFormatError, match="exists and was built with other settings"):
        _build(out, settings={"scale": 5})


def test_out_never_replaces_a_file_the_builder_did_not_write(tmp_path):
    """A user's CSV at out= stays as it was, for every builder; a builder's own earlier output is
    still replaced (the grasp builder) or resumed (the chunked and the folder builders)."""
    from tvgd.datasets import BuildSettings, build_grasp_dataset, write_synthetic_cornell
    from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset
    from tvgd.stability.table import written_tactile_csv
    users = tmp_path / "grasps.csv"
    users.write_text("object,stable,t0\nmug,1,0.5\n")
    before = users.read_bytes()
    root = write_synthetic_cornell(tmp_path / "cornell", n_images=2, seed=1)
    settings = BuildSettings(output_size=32, crop_size=64)
    with pytest.raises(DataFormatError, match="grasps.csv: exists and is not a tvgd grasp dataset.*never replaced"):
        build_grasp_dataset(root, users, settings, progress=False, workers=1)
    with pytest.raises(DataFormatError, match="grasps.csv: exists and is not an HDF5 dataset"):
        _build(users)
    with pytest.raises(DataFormatError, match="grasps.csv: exists and is a file; out= names the folder"):
        build_sim_grasp_dataset(users, SimDatasetSettings(n_scenes=1), workers=1, progress=False)
    theirs = tmp_path / "photos"
    theirs.mkdir()
    (theirs / "a.png").write_bytes(b"x")
    with pytest.raises(DataFormatError, match="photos: is a folder of other files"):
        build_sim_grasp_dataset(theirs, SimDatasetSettings(n_scenes=1), workers=1, progress=False)
    assert users.read_bytes() == before and [p.name for p in theirs.iterdir()] == ["a.png"]
    # its own output is replaced as documented
    out = build_grasp_dataset(root, tmp_path / "g.h5", settings, progress=False, workers=1)
    assert build_grasp_dataset(root, out, settings, progress=False, workers=1) == out
    # the stability builder's csv= recognises the table it writes, and nothing else
    assert written_tactile_csv(users) and not written_tactile_csv(root / "01" / "pcd0100cpos.txt")


GOOD_DATA_SETTINGS = {"source": "cornell", "output_size": 64, "crop_size": 256.0, "width_scale": 40.0,
                      "depth_input": "range"}
GOOD_DATAMODULE = {"path": "data/x.h5", "batch_size": 8, "split": "object", "test_fraction": 0.1, "val_fraction": 0.1,
                   "folds": None, "fold": 0, "seed": 0, "online_augment": True, "use_stored_copies": True,
                   "rotations_deg": [0.0, 90.0], "zoom_range": [1.0, 1.0], "num_workers": 0, "pin_memory": None,
                   "persistent_workers": True}


@pytest.mark.parametrize("where,change,match", [
    ("data_settings", {"output_size": 100000}, r"data_settings.output_size: input should be less than or equal to 2048"),
    ("data_settings", {"output_size": -3}, r"data_settings.output_size: input should be greater than or equal to 16"),
    ("data_settings", {"crop_size": float("nan")}, r"data_settings.crop_size"),
    ("data_settings", {"colour": "blue"}, r"data_settings.colour: extra inputs are not permitted"),
    ("datamodule", {"test_fraction": 5}, r"datamodule_hyper_parameters.test_fraction: input should be less than 1"),
    ("datamodule", {"val_fraction": -0.5}, r"datamodule_hyper_parameters.val_fraction: input should be greater"),
    ("datamodule", {"test_fraction": 0.6, "val_fraction": 0.5}, r"datamodule_hyper_parameters: test_fraction \+ val_fraction must leave images to train on \(sum below 1\), got 0.6 \+ 0.5"),
    ("datamodule", {"seed": "zero"}, r"datamodule_hyper_parameters.seed: input should be a valid integer"),
    ("datamodule", {"extra": 1}, r"datamodule_hyper_parameters.extra: extra inputs are not permitted"),
    ("datamodule", {"folds": 3, "fold": 5}, r"datamodule_hyper_parameters: fold must be below folds \(3\), got 5"),
])
def test_a_checkpoints_records_go_through_their_schema_on_load(tmp_path, where, change, match):
    """data_settings (the planner resizes to them) and datamodule_hyper_parameters (evaluate.py
    rebuilds the test split from them) are refused in one line, naming the field."""
    good = {"data_settings": dict(GOOD_DATA_SETTINGS)}
    path = _ggcnn_checkpoint(tmp_path / "good.ckpt", **good)
    ckpt = torch.load(path, weights_only=True)
    ckpt["datamodule_hyper_parameters"] = dict(GOOD_DATAMODULE)
    torch.save(ckpt, path)
    assert load_checkpoint(path)["hyper_parameters"]["data_settings"]["output_size"] == 64
    if where == "data_settings":
        ckpt["hyper_parameters"]["data_settings"].update(change)
    else:
        ckpt["datamodule_hyper_parameters"].update(change)
    torch.save(ckpt, tmp_path / "bad.ckpt")
    with pytest.raises(DataFormatError, match=f"bad.ckpt: {match}") as e:
        load_checkpoint(tmp_path / "bad.ckpt")
    assert "\n" not in str(e.value)


def test_a_grasp_file_with_an_impossible_image_index_is_refused_before_allocating(tmp_path):
    from tvgd.datasets import BuildSettings, GraspDataModule, build_grasp_dataset, write_synthetic_cornell
    from tvgd.errors import SettingsError
    root = write_synthetic_cornell(tmp_path / "cornell", n_images=4, seed=2)
    h5 = build_grasp_dataset(root, tmp_path / "g.h5", BuildSettings(output_size=32, crop_size=64), progress=False,
                             workers=1)
    for value in (2 ** 31 - 2, -1):
        with h5py.File(h5, "a") as f:
            f["image_index"][0] = value
        with pytest.raises(DataFormatError, match=r"g.h5: image_index holds values in .*expected whole numbers"):
            GraspDataModule(str(h5)).setup("fit")
    for bad, match in ((dict(test_fraction=1.5), "data.test_fraction must be a fraction in"),
                       (dict(val_fraction=-0.5), "data.val_fraction must be a fraction in"),
                       (dict(test_fraction=0.5, val_fraction=0.5), "sum below 1"),
                       (dict(seed=-1), "seed must be a whole number, 0 or more")):
        with pytest.raises(SettingsError, match=match):
            GraspDataModule(str(h5), **bad)


def test_a_grasp_file_whose_arrays_disagree_or_hold_nan_depth_is_refused_when_opened(tmp_path):
    import shutil
    from tvgd.datasets import BuildSettings, GraspDataModule, build_grasp_dataset, write_synthetic_cornell
    from tvgd.datasets.hdf5 import open_grasp_file
    root = write_synthetic_cornell(tmp_path / "cornell", n_images=4, seed=2)
    good = build_grasp_dataset(root, tmp_path / "g.h5", BuildSettings(output_size=32, crop_size=64), progress=False,
                               workers=1)

    def damaged(name, edit):
        path = tmp_path / name
        shutil.copy(good, path)
        with h5py.File(path, "a") as f:
            edit(f)
        return path
    settings = lambda f: f.attrs.__setitem__("settings", json.dumps({**json.loads(f.attrs["settings"]),
                                                                      "output_size": 64}))
    with pytest.raises(DataFormatError, match=r"size.h5: rgb has shape \(\d+, 32, 32, 3\), expected \d+ rows of 64 x 64"):
        open_grasp_file(damaged("size.h5", settings)).close()
    def short(f):
        data = f["q"][:-1]
        del f["q"]
        f["q"] = data
    with pytest.raises(DataFormatError, match=r"rows.h5: q has shape"):
        open_grasp_file(damaged("rows.h5", short)).close()
    def offsets(f):
        f["rect_offsets"][-1] = 10 ** 9
    with pytest.raises(DataFormatError, match="offsets.h5: rect_offsets must rise from 0"):
        open_grasp_file(damaged("offsets.h5", offsets)).close()
    def nan(f):
        f["depth"][1, 3, 4] = np.nan
    with pytest.raises(DataFormatError, match=r"nan.h5: depth of row 1 \(.*\) holds 1 NaN or infinite pixels"):
        GraspDataModule(str(damaged("nan.h5", nan))).setup("fit")
