"""``make demo``: the main job on the embedded default data, end to end, on a CPU.

1. Reads the real Cornell samples in ``../shared/data/cornell`` (or ``TVGD_DEMO_DATA``) when
   present, builds a dataset from them and draws a preview of samples, rectangles and target maps.
2. Trains a small UG-Net with its force block for a few minutes (``TVGD_DEMO_MINUTES``, default
   3) on the default dataset at 64 x 64 with lr 1e-3: scenes simulated on the MuJoCo bench (built and
   cached on first use, about a minute on two cores). Then it evaluates the best checkpoint on the test split.
3. Prints the metrics table and where the checkpoint, TensorBoard logs and PNGs are.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

from ..datasets import BuildSettings, build_grasp_dataset, save_dataset_preview

REPO = Path(__file__).resolve().parents[2]


def real_cornell() -> tuple[Path | None, str]:
    env = os.environ.get("TVGD_DEMO_DATA")
    if env:
        return Path(env), f"Cornell-format data from TVGD_DEMO_DATA={env}"
    shared = REPO.parent / "shared" / "data" / "cornell"
    if shared.is_dir():
        return shared, f"the real Cornell samples in {shared}"
    return None, "no real Cornell samples found (../shared/data/cornell)"


def main(out_dir: str | Path = REPO / "outputs" / "demo") -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    out_dir = Path(out_dir)
    root, what = real_cornell()
    if root is not None:
        print(f"[demo] 1/2 reading {what}")
        h5 = build_grasp_dataset(root, out_dir / "cornell_samples.h5", BuildSettings(output_size=336, augment_copies=1))
        png = save_dataset_preview(h5, out_dir / "cornell_preview.png", n=4)
        print(f"[demo]     dataset {h5}\n[demo]     preview {png}")
    else:
        from .default_data import default_grasp_dataset
        print(f"[demo] 1/2 {what}: previewing the simulated default dataset instead")
        h5 = default_grasp_dataset(336, REPO / "data" / "cache")
        png = save_dataset_preview(h5, out_dir / "sim_preview.png", n=4)
        print(f"[demo]     dataset {h5} (MuJoCo bench scenes with measured force labels)\n[demo]     preview {png}")
    minutes = float(os.environ.get("TVGD_DEMO_MINUTES", "3"))
    run_dir = out_dir / "train"
    print(f"[demo] 2/2 training UG-Net + force block for {minutes:g} min on the default dataset "
          "(MuJoCo bench scenes with measured force labels, 64x64), then evaluating it")
    seconds = int(minutes * 60)
    # 64 px, lr 1e-3, batch 4 (the paper: 336 px, lr 1e-4, batch 8) so that a few CPU minutes
    # show learning; at 64 px activation checkpointing only costs time
    cmd = [sys.executable, str(REPO / "train.py"), "+experiment=ugnet_force", "input_size=64", "model.lr=1e-3",
           "data.batch_size=4", "model.net.checkpointing=false",
           f"trainer.max_time=00:00:{seconds // 60:02d}:{seconds % 60:02d}", "trainer.max_epochs=1000",
           "trainer.log_every_n_steps=5", "trainer.enable_progress_bar=false", f"hydra.run.dir={run_dir}"]
    result = subprocess.run(cmd, cwd=REPO)
    if result.returncode != 0:
        print("[demo] training failed; see the messages above", file=sys.stderr)
        return result.returncode
    print(f"[demo] everything is in {run_dir}: checkpoints/, tensorboard/ (tensorboard --logdir {run_dir}), "
          f"test/metrics.json, test/table.md, test/predictions.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
