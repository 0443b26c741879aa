"""``make demo``: run the main pipeline on the embedded default data and say where the results are.

Data: the real Cornell samples in ``../shared/data/cornell`` (beside the repository) when they
are there, or ``TVGD_DEMO_DATA`` when set; otherwise a small generated Cornell-format fixture.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

from .datasets import BuildSettings, build_grasp_dataset, save_dataset_preview, write_synthetic_cornell

REPO = Path(__file__).resolve().parents[1]


def demo_source(out_dir: Path) -> tuple[Path, str]:
    env = os.environ.get("TVGD_DEMO_DATA")
    if env:
        return Path(env), f"Cornell-format data from TVGD_DEMO_DATA={env}"
    shared = REPO.parent / "shared" / "data" / "cornell"
    if shared.is_dir():
        return shared, f"the real Cornell samples in {shared}"
    fixture = write_synthetic_cornell(out_dir / "fixture", n_images=12, seed=0)
    return fixture, f"generated fixture data (12 synthetic box images) in {fixture}"


def main(out_dir: str | Path = REPO / "outputs" / "demo") -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    out_dir = Path(out_dir)
    root, what = demo_source(out_dir)
    print(f"[demo] building a grasp dataset from {what}")
    h5 = build_grasp_dataset(root, out_dir / "dataset.h5", BuildSettings(output_size=336, augment_copies=1))
    png = save_dataset_preview(h5, out_dir / "preview.png", n=4)
    print(f"[demo] dataset : {h5}\n[demo] preview : {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
