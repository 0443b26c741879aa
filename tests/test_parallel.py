"""The executor: local processes by default, a Dask cluster inside ``cluster()``; the builds it
runs write the same files either way."""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from tvgd.parallel import cluster, ordered_map

REPO = Path(__file__).resolve().parents[1]


def square(x):
    return x * x


def test_outside_a_cluster_nothing_changes_and_bad_addresses_are_refused():
    with cluster(None) as client:
        assert client is None
        assert list(ordered_map(square, range(5), workers=1, progress=False)) == [0, 1, 4, 9, 16]
    with pytest.raises(ValueError, match="scheduler address .* or local:N, got 'my-cluster'"):
        with cluster("my-cluster"):
            pass


def files_of(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def h5_arrays(path) -> dict:
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        out["attrs"] = dict(f.attrs)
    return out


@pytest.mark.slow
def test_a_build_on_a_two_worker_dask_cluster_writes_the_same_files_as_the_local_build(tmp_path):
    from tvgd.datasets import BuildSettings, build_grasp_dataset
    from tvgd.sim.bench import CameraConfig
    from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset
    s = SimDatasetSettings(n_scenes=3, seed=3, objects_per_scene=(1, 2), candidates_per_object=2, force_tolerance=0.1,
                           camera=CameraConfig(image_size=(96, 96)))
    h5 = BuildSettings(output_size=64, crop_size=96)
    build_sim_grasp_dataset(tmp_path / "local", s, workers=2, progress=False)
    build_grasp_dataset(tmp_path / "local", tmp_path / "local.h5", h5, workers=2, progress=False)
    with cluster("local:2") as client:
        assert sum(client.nthreads().values()) == 2
        # the tasks really run in the cluster's worker processes
        assert set(ordered_map(_pid, range(6), progress=False)) <= set(client.run(_pid_of_worker).values())
        build_sim_grasp_dataset(tmp_path / "dask", s, progress=False)
        build_grasp_dataset(tmp_path / "dask", tmp_path / "dask.h5", h5, progress=False)
    local, remote = files_of(tmp_path / "local"), files_of(tmp_path / "dask")
    assert len(local) >= 3 * 2 and local.keys() == remote.keys()
    assert [k for k in local if local[k] != remote[k]] == []
    a, b = h5_arrays(tmp_path / "local.h5"), h5_arrays(tmp_path / "dask.h5")
    assert a.keys() == b.keys()
    for key in a:
        if key != "attrs":
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def _pid(_):
    import os
    return os.getpid()


def _pid_of_worker():
    import os
    return os.getpid()


def test_the_builders_take_an_executor_and_refuse_a_bad_one_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "data_tools/build_stability_dataset.py", f"out={tmp_path / 's.h5'}",
                        "executor=somewhere", f"hydra.run.dir={tmp_path / 'run'}"], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2
    assert "executor must be a Dask scheduler address (tcp://host:8786) or local:N, got 'somewhere'" in r.stdout + r.stderr
    assert "Traceback" not in r.stderr
