"""The figures the README and the documentation show, made by the project's own code.

    python docs/figures.py                                   # all it can make, into docs/figures/
    python docs/figures.py --sim-folder data/sim300f --presses PATH/digit_presses \\
                           --force-trials benchmarks/results/force_control_ggcnn_trials.csv

- ``sim_dataset.png``: four images of a simulated force-labelled dataset with their rectangles
  (the folder given, or ``--scenes`` scenes simulated into a temporary folder);
- ``episode.png``: one grasp-lift-shake episode on the bench, its forces and both pads' pressure;
- ``contact_area.png``: real DIGIT presses with the labelled circle and the contact ellipses
  (``--presses``, the labelled-press folder; left out without it);
- ``force_tradeoff.png``: drops against force for the predicted force, the median constant and
  the oracle on the test split, the mean of the training seeds, from a trials file
  (``--force-trials``: a run's ``trials.csv`` or the merged ``benchmarks/results/*_trials.csv``;
  left out without it).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def sim_dataset(out: Path, folder: Path | None, scenes: int) -> Path:
    from tvgd.sim.figures import dataset_preview
    from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset
    if folder is not None:
        return dataset_preview(folder, out, n=4)
    with tempfile.TemporaryDirectory() as tmp:
        root = build_sim_grasp_dataset(Path(tmp) / "sim", SimDatasetSettings(n_scenes=scenes, seed=0), progress=False)
        return dataset_preview(root, out, n=min(4, scenes))


def episode(out: Path) -> Path:
    from tvgd.sim.bench import Bench, BenchConfig, GripperConfig, PlacedObject, Scene
    from tvgd.sim.episodes import WorldGrasp, run_grasp
    from tvgd.sim.figures import episode_figure
    from tvgd.sim.objects import random_object
    ball = random_object(np.random.default_rng(0), material="tennis_ball")     # soft felt: a round contact patch
    bench = Bench(Scene((PlacedObject(ball, (0.0, 0.0)),)), BenchConfig(gripper=GripperConfig(pad_grid=(24, 32))))
    radius = float(ball.size[0])
    record = run_grasp(bench, WorldGrasp(x=0.0, y=0.0, z=radius, yaw=0.0, opening=2 * radius + 0.015), force=8.0)
    return episode_figure(record, out)


def contact_area(out: Path, presses: Path) -> Path:
    sys.path.insert(0, str(REPO / "benchmarks"))
    from tactile import figure            # benchmarks/tactile.py draws the presses

    from tvgd.io.digit_presses import load_labelled_presses
    return figure(load_labelled_presses(presses), out)


def force_tradeoff(out: Path, trials: Path) -> Path:
    from tvgd.force_control.figures import tradeoff_figure
    from tvgd.force_control.trials import analyse, read_trials_csv
    return tradeoff_figure(analyse(read_trials_csv(trials)), out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    ap.add_argument("--sim-folder", type=Path, help="a simulated dataset folder (default: simulate --scenes)")
    ap.add_argument("--scenes", type=int, default=4, help="scenes to simulate without --sim-folder")
    ap.add_argument("--presses", type=Path, help="a labelled DIGIT press folder (qt_images/, csv/, base image)")
    ap.add_argument("--force-trials", type=Path, help="a force-control trials CSV (a run's trials.csv, or a merged "
                                                      "benchmarks/results/*_trials.csv)")
    a = ap.parse_args(argv)
    if a.scenes < 1:
        ap.error(f"--scenes must be at least 1, got {a.scenes}")
    a.out.mkdir(parents=True, exist_ok=True)
    made = [sim_dataset(a.out / "sim_dataset.png", a.sim_folder, a.scenes), episode(a.out / "episode.png")]
    if a.presses:
        made.append(contact_area(a.out / "contact_area.png", a.presses))
    if a.force_trials:
        made.append(force_tradeoff(a.out / "force_tradeoff.png", a.force_trials))
    for path in made:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
