"""The command-line tools as a user runs them."""

import subprocess
import sys
from pathlib import Path

import numpy as np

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
    assert r.returncode == 0 and "source: cornell, jacquard" in r.stdout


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
