"""Simulate grasps on the MuJoCo bench and write a tactile-augmented Cornell-format dataset.

    python data_tools/build_sim_grasp_dataset.py n_scenes=200 out=data/sim_cornell
    python data_tools/build_grasp_dataset.py root=data/sim_cornell out=data/sim_cornell.h5
    python data_tools/build_sim_grasp_dataset.py --help

An interrupted run resumes: run the same command again.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tvgd.pipelines.cli import clear_errors
from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset, dataset_summary

log = logging.getLogger(__name__)


def settings_from_config(cfg: DictConfig) -> SimDatasetSettings:
    return SimDatasetSettings(
        n_scenes=int(cfg.n_scenes), seed=int(cfg.seed), views_per_set=int(cfg.views_per_set),
        objects_per_scene=tuple(int(v) for v in cfg.objects_per_scene),
        candidates_per_object=int(cfg.candidates_per_object), test_force=float(cfg.test_force),
        force_margin=float(cfg.force_margin), force_tolerance=float(cfg.force_tolerance),
        grasp_depth=float(cfg.grasp_depth), depth_noise=float(cfg.depth_noise),
        voltage_noise=float(cfg.voltage_noise), image_size=tuple(int(v) for v in cfg.image_size),
        pad_grid=tuple(int(v) for v in cfg.pad_grid), fsr_k=float(cfg.fsr.k), fsr_b=float(cfg.fsr.b))


@hydra.main(version_base="1.3", config_path="../conf", config_name="build_sim_grasp_dataset")
@clear_errors
def main(cfg: DictConfig) -> None:
    try:
        settings = settings_from_config(cfg)
    except ValueError as e:
        log.error("bad setting: %s", e)
        sys.exit(2)
    out = build_sim_grasp_dataset(cfg.out, settings, workers=cfg.workers, shard=cfg.shard, progress=cfg.progress)
    print(json.dumps(dataset_summary(out), indent=1))
    print(f"dataset: {Path(out).resolve()}")
    if cfg.preview and (Path(out) / "object_ids.txt").read_text().strip():
        from tvgd.sim.figures import dataset_preview
        png = dataset_preview(out, Path(HydraConfig.get().runtime.output_dir) / "preview.png", int(cfg.preview))
        print(f"preview: {png.resolve()}")


if __name__ == "__main__":
    main()
