"""``make demo``: the main job on the embedded default data, end to end, on a CPU.

1. Reads the real Cornell samples in ``../shared/data/cornell`` (or ``TVGD_DEMO_DATA``) when
   present, builds a dataset from them and draws a preview of samples, rectangles and target maps.
2. Trains a small UG-Net with its force block for a fixed number of steps (``TVGD_DEMO_STEPS``,
   default ``DEMO_STEPS``: about 3 minutes on 2 cores) on the default dataset at 64 x 64 with lr
   1e-3: scenes simulated on the MuJoCo bench (built and cached on first use, about a minute on two
   cores). A number of steps, not of minutes, so that the same seed gives the same metrics on a
   slower or busier machine. Then it evaluates the best checkpoint on the test split.
3. Prints the metrics table, how long training took, and where the checkpoint, TensorBoard logs
   and PNGs are.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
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


DEMO_STEPS = 150         # about 3 minutes of training on 2 cores (AMD EPYC, fp32): 0.8 steps per second


def demo_steps() -> int:
    """``TVGD_DEMO_STEPS`` (a positive integer), else ``DEMO_STEPS``."""
    from ..errors import SettingsError
    text = os.environ.get("TVGD_DEMO_STEPS", str(DEMO_STEPS))
    if not text.isdigit() or int(text) < 1:
        raise SettingsError(f"TVGD_DEMO_STEPS must be a positive number of training steps, got {text!r}")
    return int(text)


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
    try:
        steps = demo_steps()
    except ValueError as e:
        print(f"[demo] bad setting: {e}", file=sys.stderr)
        return 2
    run_dir = out_dir / "train"
    print(f"[demo] 2/2 training UG-Net + force block for {steps} steps on the default dataset "
          "(MuJoCo bench scenes with measured force labels, 64x64), then evaluating it")
    # 64 px, lr 1e-3, batch 4 (the paper: 336 px, lr 1e-4, batch 8) so that a few CPU minutes
    # show learning; at 64 px activation checkpointing only costs time
    cmd = [sys.executable, str(REPO / "train.py"), "+experiment=ugnet_force", "input_size=64", "model.lr=1e-3",
           "data.batch_size=4", "model.net.checkpointing=false",
           f"trainer.max_steps={steps}", "trainer.max_epochs=100000", "trainer.max_time=null",
           "trainer.log_every_n_steps=5", "trainer.enable_progress_bar=false", f"hydra.run.dir={run_dir}"]
    started = time.perf_counter()
    result = subprocess.run(cmd, cwd=REPO)
    took = time.perf_counter() - started
    if result.returncode != 0:
        print("[demo] training failed; see the messages above", file=sys.stderr)
        return result.returncode
    print(f"[demo] training and evaluation took {took / 60:.1f} min ({steps} steps)")
    print(f"[demo] everything is in {run_dir}: checkpoints/, tensorboard/ (tensorboard --logdir {run_dir}), "
          f"test/metrics.json, test/table.md, test/predictions.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
