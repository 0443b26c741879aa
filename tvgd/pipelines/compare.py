"""Train and evaluate several experiments on the same data and split; one combined table.

    python compare.py data.path=data/cornell336.h5 split=object
    python compare.py experiments=[ggcnn,ggcnn_force] train_overrides="['trainer.max_epochs=5']"
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from hydra import compose
from omegaconf import DictConfig

from ..io import write_text_atomic
from .evaluate import markdown_table
from .train import train

log = logging.getLogger(__name__)


def compare(cfg: DictConfig, out_dir: Path) -> list[dict]:
    rows = []
    shared = [f"split={cfg.split}", f"seed={cfg.seed}", *cfg.train_overrides]
    if cfg.data.path:
        shared.append(f"data.path={cfg.data.path}")
    for name in cfg.experiments:
        run_dir = out_dir / name
        exp_cfg = compose("train", overrides=[f"+experiment={name}", f"paths.output_dir={run_dir}", "test=true",
                                              *shared])
        log.info("comparison: training %s in %s", name, run_dir)
        result = train(exp_cfg)
        rows.append({**result["metrics"], "experiment": name})
        # rewrite after each model: an interrupted comparison keeps what it finished
        write_text_atomic(out_dir / "comparison.md", markdown_table(rows))
        write_text_atomic(out_dir / "comparison.json",
                          json.dumps([{k: v for k, v in r.items() if k != "table"} for r in rows], indent=2) + "\n")
    return rows
