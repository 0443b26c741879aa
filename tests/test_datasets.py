import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from tvgd.errors import SettingsError
import torch

import tvgd.datasets.build as build_module
from tvgd.datasets import (BuildSettings, GraspDataModule, GraspH5Dataset, build_grasp_dataset, open_grasp_file,
                           save_dataset_preview, split_images, write_synthetic_cornell)
from tvgd.grasp import angle_difference
from tvgd.io import DataFormatError, find_cornell_samples, load_cornell_sample

REPO = Path(__file__).resolve().parents[1]
SMALL = BuildSettings(output_size=96, crop_size=320, width_scale=100.0, augment_copies=1)


def build(root, out, settings=SMALL, **kw):
    return build_grasp_dataset(root, out, settings, progress=False, workers=1, **kw)


def file_content(path):
    with h5py.File(path) as f:
        return {k: f[k][:] for k in f}, dict(f.attrs)


def test_build_and_reload(cornell_root, tmp_path):
    out = build(cornell_root, tmp_path / "d.h5")
    with open_grasp_file(out) as f:
        assert len(f["rgb"]) == 12                             # 6 images x (original + 1 copy)
        assert f["rgb"].shape[1:] == (96, 96, 3) and f["force"].shape[1:] == (2, 96, 96)
        assert f["copy"][:].tolist() == [0, 1] * 6
        assert f["image_index"][:].tolist() == [i // 2 for i in range(12)]
        assert f["object_id"][:].tolist() == [i // 4 for i in range(12)]  # from object_ids.txt
        assert "object_ids.txt" in f.attrs["object_ids_from"]
        names = [n.decode() for n in f["name"][:]]
        assert names[0] == "01/pcd0100" and names[-1] == "01/pcd0105"
    # stored rectangles are the source rectangles under the stored affine map
    ds = GraspH5Dataset(out)
    src = load_cornell_sample(find_cornell_samples(cornell_root)[1])["positives"]
    for row in (2, 3):
        m = ds.file["affine"][row]
        np.testing.assert_allclose(ds.rectangles(row).corners, src.transformed(m).corners, atol=1e-3)
        np.testing.assert_allclose(ds.rectangles(row).volts, src.volts, atol=1e-5)
    # an un-augmented sample is a pure crop at scale 96/320 with no rotation
    m0 = ds.file["affine"][2]
    np.testing.assert_allclose(m0[:, :2], np.eye(2) * 96 / 320, atol=1e-6)
    item = ds[2]
    assert item["rgb"].shape == (3, 96, 96) and item["depth"].shape == (1, 96, 96)
    assert item["q"].sum() > 0 and item["force_mask"].sum() == item["q"].sum()
    # force target on grasp pixels equals (U - 2.5) / 2.5 of some rectangle
    targets = (src.volts - 2.5) / 2.5
    vals = item["force"][0][item["q"][0] > 0].numpy()
    assert np.isclose(vals[:, None], targets[None, :, 0], atol=2e-3).any(axis=1).all()
    np.testing.assert_array_equal(item["depth"][0].numpy(), ds.file["depth"][2])   # raw metres, as stored


def test_augmented_copy_rotates_maps_with_the_image(cornell_root, tmp_path):
    settings = BuildSettings(output_size=96, crop_size=320, width_scale=100.0, augment_copies=3,
                             rotations_deg=(90.0,), zoom_range=(0.5, 0.5))
    out = build(cornell_root, tmp_path / "d.h5", settings)
    ds = GraspH5Dataset(out)
    orig, aug = ds.rectangles(0), ds.rectangles(1)
    np.testing.assert_allclose(angle_difference(aug.angles, orig.angles + np.pi / 2), 0, atol=1e-4)
    np.testing.assert_allclose(aug.openings, orig.openings * 2, rtol=1e-4)   # zoom 0.5 doubles sizes
    angle = 0.5 * np.arctan2(ds.file["sin2"][1].astype(float), ds.file["cos2"][1].astype(float))
    on = ds.file["q"][1] > 0
    assert np.median(np.degrees(angle_difference(angle[on], aug.angles[0]))) < 15


@pytest.fixture(scope="module")
def many_root(tmp_path_factory):
    """Enough images (40) for the builder to use its process pool, in 5 chunks."""
    n = build_module.POOL_MIN_IMAGES + build_module.CHUNK_IMAGES
    return write_synthetic_cornell(tmp_path_factory.mktemp("many") / "cornell", n_images=n, seed=2)


TINY = BuildSettings(output_size=32, crop_size=320, width_scale=100.0, augment_copies=1)


def assert_same_file(a, b):
    (data_a, attrs_a), (data_b, attrs_b) = file_content(a), file_content(b)
    assert sorted(data_a) == sorted(data_b) and attrs_a == attrs_b
    for k in data_a:
        np.testing.assert_array_equal(data_a[k], data_b[k], err_msg=k)


def test_same_seed_same_file_and_workers_do_not_matter(many_root, tmp_path):
    one = build_grasp_dataset(many_root, tmp_path / "a.h5", TINY, progress=False, workers=1)
    pool = build_grasp_dataset(many_root, tmp_path / "b.h5", TINY, progress=False, workers=2)
    assert_same_file(one, pool)
    c = file_content(build_grasp_dataset(many_root, tmp_path / "c.h5", BuildSettings(**{**TINY.__dict__, "seed": 5}),
                                         progress=False, workers=1))
    assert not np.array_equal(file_content(one)[0]["affine"], c[0]["affine"])


KILLED = BuildSettings(output_size=96, crop_size=320, width_scale=100.0, augment_copies=3)
BUILD_SCRIPT = ("import sys; from tvgd.datasets import BuildSettings, build_grasp_dataset; "
                "build_grasp_dataset(sys.argv[1], sys.argv[2], BuildSettings(output_size=96, crop_size=320, "
                "width_scale=100.0, augment_copies=3), workers=2, progress=False)")


def children_of(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.fixture(scope="module")
def many_reference(many_root, tmp_path_factory):
    return build_grasp_dataset(many_root, tmp_path_factory.mktemp("ref") / "ref.h5", KILLED, progress=False, workers=1)


@pytest.mark.parametrize("moment", ["chunks:0", "chunks:2", "chunks:4", "join"])
def test_a_build_killed_at_any_moment_resumes_to_the_same_file(many_root, many_reference, tmp_path, moment):
    # SIGKILL at a moment of the build (after the n-th chunk is written, or while the chunks are
    # joined into the output), a few random milliseconds late, with the process pool running
    out = tmp_path / "killed.h5"
    parts = out.with_name(out.name + ".parts")
    proc = subprocess.Popen([sys.executable, "-c", BUILD_SCRIPT, str(many_root), str(out)], cwd=REPO)
    kind, _, count = moment.partition(":")
    deadline = time.time() + 60
    while proc.poll() is None and time.time() < deadline:
        if kind == "chunks" and parts.is_dir() and len(list(parts.glob("chunk-*.h5"))) >= int(count):
            break
        if kind == "join" and list(parts.glob(".joined.h5.*")):
            break
        time.sleep(0.002)
    time.sleep(np.random.default_rng(len(moment) + int(count or 0)).uniform(0, 0.02))
    workers = children_of(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if kind == "chunks" and int(count) > 0:
        assert len(workers) >= 2          # the process pool was running
    # the output is absent or whole; no worker outlives its parent
    if out.exists():
        assert_same_file(many_reference, out)
    elif kind == "chunks":
        assert parts.is_dir()
    deadline = time.time() + 5
    while time.time() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if Path(f"/proc/{w}").exists()], "workers survived their parent"
    build_grasp_dataset(many_root, out, KILLED, progress=False, workers=1)
    assert_same_file(many_reference, out)
    assert not parts.exists()


def test_interrupted_build_leaves_no_output_and_resumes(cornell_root, tmp_path, monkeypatch):
    clean = build(cornell_root, tmp_path / "clean.h5", TINY)
    real_find = build_module._find
    calls = {"n": 0}

    def failing_find(settings, root):
        samples, loader = real_find(settings, root)

        def loader_that_dies(sample):
            calls["n"] += 1
            if calls["n"] == 4:
                raise KeyboardInterrupt  # the user pressed Ctrl-C during image 4
            return loader(sample)
        return samples, loader_that_dies

    monkeypatch.setattr(build_module, "CHUNK_IMAGES", 2)
    out = tmp_path / "d.h5"
    monkeypatch.setattr(build_module, "_find", failing_find)
    with pytest.raises(KeyboardInterrupt):
        build(cornell_root, out, TINY)
    assert not out.exists()
    parts = tmp_path / "d.h5.parts"
    assert sorted(p.name for p in parts.iterdir()) == ["chunk-000000.h5", "manifest.json"]   # images 1-2 kept
    monkeypatch.setattr(build_module, "_find", real_find)
    with pytest.raises(DataFormatError, match="interrupted build"):
        GraspH5Dataset(out)
    (parts / ".chunk-000001.h5.junk.h5").write_bytes(b"half a file")          # a killed write's temporary
    build(cornell_root, out, TINY)
    assert not parts.exists()
    monkeypatch.setattr(build_module, "CHUNK_IMAGES", 8)
    assert_same_file(clean, out)


def test_a_partial_build_of_other_data_is_not_resumed(cornell_root, tmp_path, monkeypatch, caplog):
    other = write_synthetic_cornell(tmp_path / "other", n_images=6, seed=9)
    out = tmp_path / "d.h5"
    monkeypatch.setattr(build_module, "CHUNK_IMAGES", 2)
    real_find = build_module._find

    def first_chunk_only(settings, root):
        samples, loader = real_find(settings, root)
        calls = iter(range(100))

        def loader_that_dies(sample):
            if next(calls) == 2:
                raise KeyboardInterrupt
            return loader(sample)
        return samples, loader_that_dies

    monkeypatch.setattr(build_module, "_find", first_chunk_only)
    with pytest.raises(KeyboardInterrupt):
        build(other, out, TINY)
    monkeypatch.setattr(build_module, "_find", real_find)
    with caplog.at_level("WARNING"):
        build(cornell_root, out, TINY)
    assert "another root" in caplog.text
    assert_same_file(build(cornell_root, tmp_path / "clean.h5", TINY), out)


def test_bad_settings_stop_before_any_work(cornell_root, tmp_path):
    for bad, message in [(dict(augment_copies=-2), "augment.copies must be"), (dict(output_size=0), "output_size"),
                         (dict(zoom_range=(0.0, 0.0)), "zoom_range"), (dict(rotations_deg=()), "rotations_deg"),
                         (dict(source="cornel"), "source")]:
        with pytest.raises(ValueError, match=message):
            BuildSettings(**{**TINY.__dict__, **bad})
    with pytest.raises(ValueError, match="is a folder"):
        build(cornell_root, tmp_path, TINY)
    with pytest.raises(ValueError, match="shard must look like"):
        build(cornell_root, tmp_path / "d.h5", TINY, shard="3/2")
    assert list(tmp_path.iterdir()) == [tmp_path / "cornell"]          # nothing was started
    # a crop beyond the image would be all padding (a big file of a few positive pixels)
    with pytest.raises(SettingsError, match=r"source.crop_size=100000 is larger than image .* px\): choose a crop"):
        build(cornell_root, tmp_path / "big.h5", BuildSettings(**{**TINY.__dict__, "crop_size": 100000}))
    assert not (tmp_path / "big.h5").exists()


def test_bad_dataset_files(tmp_path):
    (tmp_path / "x.h5").write_bytes(b"nope")
    with pytest.raises(DataFormatError, match="x.h5: not a readable HDF5"):
        open_grasp_file(tmp_path / "x.h5")
    with h5py.File(tmp_path / "y.h5", "w") as f:
        f["a"] = 1
    with pytest.raises(DataFormatError, match="not a tvgd grasp dataset"):
        open_grasp_file(tmp_path / "y.h5")


@pytest.mark.parametrize("mode", ["image", "object"])
def test_splits_are_disjoint_and_complete(mode):
    objects = np.repeat(np.arange(20), 5)
    s = split_images(objects, mode, test_fraction=0.2, val_fraction=0.1, seed=3)
    parts = [set(s.train), set(s.val), set(s.test)]
    assert sum(map(len, parts)) == 100 and set().union(*parts) == set(range(100))
    assert not (parts[0] & parts[1] or parts[0] & parts[2] or parts[1] & parts[2])
    assert 15 <= len(s.test) <= 25
    if mode == "object":
        sides = [set(objects[list(p)]) for p in parts]
        assert not (sides[0] & sides[1] or sides[0] & sides[2] or sides[1] & sides[2])
    again = split_images(objects, mode, test_fraction=0.2, val_fraction=0.1, seed=3)
    assert np.array_equal(again.test, s.test)
    other = split_images(objects, mode, test_fraction=0.2, val_fraction=0.1, seed=4)
    assert not np.array_equal(other.test, s.test)
    everything = split_images(objects, mode, test_fraction=1.0, val_fraction=0.1, seed=3)
    assert everything.test.tolist() == list(range(100)) and len(everything.train) == len(everything.val) == 0


def test_object_split_without_ids_uses_contiguous_blocks():
    s = split_images(np.full(50, -1), "object", test_fraction=0.2, val_fraction=0.1)
    assert s.test.tolist() == list(range(40, 50)) and s.val.tolist() == list(range(35, 40))
    assert "contiguous blocks" in s.note


@pytest.mark.parametrize("objects", [np.arange(30), np.repeat(np.arange(10), 3), np.full(30, -1)])
def test_kfold_covers_every_image_once(objects):
    mode = "image" if (objects == np.arange(30)).all() else "object"
    tests = [split_images(objects, mode, folds=5, fold=k, seed=0).test for k in range(5)]
    assert sorted(np.concatenate(tests).tolist()) == list(range(30))
    if mode == "object" and (objects >= 0).all():
        for k, t in enumerate(tests):
            s = split_images(objects, mode, folds=5, fold=k, seed=0)
            np.testing.assert_array_equal(s.test, t)
            assert not set(objects[s.test]) & set(objects[s.train]) and not set(objects[s.test]) & set(objects[s.val])
    with pytest.raises(ValueError, match="fold must be in 0..4"):
        split_images(objects, mode, folds=5, fold=5)


def test_datamodule_never_augments_val_and_test(cornell_root, tmp_path):
    out = build(cornell_root, tmp_path / "d.h5", BuildSettings(**{**SMALL.__dict__, "augment_copies": 2}))
    dm = GraspDataModule(str(out), batch_size=2, split="object", test_fraction=0.34, val_fraction=0.0,
                         online_augment=True)
    dm.setup()
    train, test = dm.datasets["train"], dm.datasets["test"]
    assert train.augment and not test.augment
    assert set(test.copy[test.rows]) == {0} and set(train.copy[train.rows]) == {0, 1, 2}
    assert not set(train.object_id[train.rows]) & set(test.object_id[test.rows])
    batch = next(iter(dm.train_dataloader()))
    assert batch["rgb"].shape == (2, 3, 96, 96) and batch["force"].shape == (2, 2, 96, 96)
    # the test loader returns exactly what is stored
    item = test[0]
    row = int(item["index"])
    np.testing.assert_allclose(item["q"][0].numpy(), test.file["q"][row])


def test_online_augmentation_re_renders_maps(cornell_root, tmp_path):
    out = build(cornell_root, tmp_path / "d.h5")
    ds = GraspH5Dataset(out, rows=[0], augment=True, rotations_deg=(90.0,), zoom_range=(1.0, 1.0))
    torch.manual_seed(0)
    item = ds[0]
    plain = GraspH5Dataset(out, rows=[0])[0]
    # a quarter turn counter-clockwise of the stored sample: np.rot90 of the maps
    np.testing.assert_allclose(item["q"][0].numpy(), np.rot90(plain["q"][0].numpy()), atol=0)
    np.testing.assert_allclose(item["cos2"][0].numpy(), -np.rot90(plain["cos2"][0].numpy()), atol=2e-3)
    np.testing.assert_allclose(item["rgb"].numpy(), np.rot90(plain["rgb"].numpy(), axes=(1, 2)), atol=1e-5)


def test_online_augmentation_is_repeatable_with_seed(cornell_root, tmp_path):
    out = build(cornell_root, tmp_path / "d.h5")
    ds = GraspH5Dataset(out, augment=True)
    torch.manual_seed(7)
    a = [ds[i]["q"] for i in range(4)]
    torch.manual_seed(7)
    b = [ds[i]["q"] for i in range(4)]
    assert all(torch.equal(x, y) for x, y in zip(a, b))


def test_preview_png(cornell_root, tmp_path):
    out = build(cornell_root, tmp_path / "d.h5")
    png = save_dataset_preview(out, tmp_path / "p.png", n=3)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_real_cornell_build(shared_data, tmp_path):
    out = build_grasp_dataset(shared_data / "cornell", tmp_path / "c.h5",
                              BuildSettings(output_size=224, augment_copies=0), progress=False, workers=1)
    ds = GraspH5Dataset(out)
    assert len(ds) == 20
    for row in range(20):
        r = ds.rectangles(row)
        assert ((r.centers > 0) & (r.centers < 224)).all()   # crop is centred on the grasps
        assert ds.file["q"][row].sum() > 0


class RecordingNet(torch.nn.Module):
    """Returns empty maps and keeps what it was fed."""

    def forward(self, rgb, depth):
        self.seen = (rgb.clone(), depth.clone())
        zeros = torch.zeros(len(rgb), 1, *rgb.shape[-2:])
        return {"q": zeros, "cos2": zeros, "sin2": zeros, "width": zeros}


def test_training_batches_and_the_planner_feed_the_network_alike(cornell_root, tmp_path):
    from tvgd.datasets import normalise_batch
    from tvgd.planning import GraspPlanner

    out = build(cornell_root, tmp_path / "d.h5")
    ds = GraspH5Dataset(out)
    item = ds[3]
    assert item["rgb"].dtype == torch.uint8 and item["q"].dtype == torch.float16   # compact until on the device
    batch = normalise_batch({k: v[None] for k, v in item.items()})
    assert batch["q"].dtype == torch.float32 and normalise_batch(batch) is batch    # idempotent
    # the planner on the stored sample itself (a crop of its own size is the identity warp)
    net = RecordingNet()
    planner = GraspPlanner(net, output_size=96, crop_size=96, width_scale=100.0, device="cpu")
    row = int(item["index"])
    planner.plan(ds.file["rgb"][row], ds.file["depth"][row])
    np.testing.assert_allclose(net.seen[0].numpy(), batch["rgb"].numpy(), atol=1e-6)
    np.testing.assert_allclose(net.seen[1].numpy(), batch["depth"].numpy(), atol=1e-6)


def test_training_items_carry_exactly_one_draw_of_the_augmentation(cornell_root, tmp_path):
    settings = BuildSettings(**{**SMALL.__dict__, "augment_copies": 2, "zoom_range": (0.5, 0.5),
                                "rotations_deg": (90.0,)})
    out = build(cornell_root, tmp_path / "d.h5", settings)
    ds = GraspH5Dataset(out, augment=True, rotations_deg=(90.0,), zoom_range=(0.5, 0.5))
    torch.manual_seed(0)
    for row in range(len(ds)):
        item, stored = ds[row], ds.file["q"][row]
        if ds.copy[row] == 0:      # an original gets a fresh quarter turn at zoom 0.5
            assert not np.array_equal(item["q"][0].numpy(), stored)
        else:                      # a stored copy is served as stored: the zoom does not compound
            np.testing.assert_array_equal(item["q"][0].numpy(), stored)
            np.testing.assert_array_equal(item["rgb"].numpy().transpose(1, 2, 0), ds.file["rgb"][row])


def test_cornells_own_image_to_object_list_gives_the_object_ids(tmp_path, caplog):
    """Cornell's z.txt (one line per rectangle: image id, object id, description, background)
    gives the object ids when no object_ids.txt is there; without either, the builder says that
    object-wise splits fall back to blocks."""
    from tvgd.datasets.build import object_ids_for, read_cornell_object_list
    from tvgd.io import DataFormatError, find_cornell_samples
    root = write_synthetic_cornell(tmp_path / "cornell", n_images=4, seed=3)
    (root / "object_ids.txt").unlink()
    samples = find_cornell_samples(root)
    ids, note = object_ids_for(samples, "cornell", root)
    assert (ids == -1).all() and "contiguous blocks" in note and "z.txt" in note
    lines = [f"{s.number:04d} {7 + k // 2} mug 3" for k, s in enumerate(samples) for _ in range(2)]
    (root / "z.txt").write_text("\n".join(lines) + "\n")
    ids, note = object_ids_for(samples, "cornell", root)
    assert ids.tolist() == [7, 7, 8, 8] and "z.txt" in note
    (root / "z.txt").write_text(f"{samples[0].number:04d} 1 mug 3\n{samples[0].number:04d} 2 mug 3\n")
    with pytest.raises(DataFormatError, match="z.txt:2: image .* is given object 1 and object 2"):
        read_cornell_object_list(root / "z.txt")
