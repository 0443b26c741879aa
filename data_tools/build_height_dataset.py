"""Simulate the best-height dataset on the MuJoCo bench (HDF5).

    python data_tools/build_height_dataset.py out=data/height.h5
    python data_tools/build_height_dataset.py out=data/height.h5 n_scenes=1000 candidates_per_scene=4
    python data_tools/build_height_dataset.py out=data/height.h5 shard=0/4     (one of 4 machines)
    python data_tools/build_height_dataset.py data@_global_=height_vae_bench out=data/height_vae.h5
                                                      (the patch VAE's patches: other objects, no grasps)
    python data_tools/build_height_dataset.py --help

An interrupted run resumes: run the same command again. With shards, the run that finds every
part done joins them into ``out``.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig

from tvgd.height.calibration import corrections
from tvgd.height.dataset import build_height_dataset, load_height_dataset
from tvgd.height.validation import confusion, grasp_table
from tvgd.parallel import check_output_file, cluster, own_hdf5
from tvgd.pipelines.cli import check_command_line, clear_errors
from tvgd.pipelines.height import height_data_settings


@hydra.main(version_base="1.3", config_path="../conf", config_name="build_height_dataset")
@clear_errors
def main(cfg: DictConfig) -> None:
    settings = height_data_settings(cfg)
    check_output_file(cfg.out, ours=own_hdf5, kind="an HDF5 dataset with its build settings")   # before the simulation
    with cluster(cfg.executor):
        out = build_height_dataset(cfg.out, settings, workers=cfg.workers, shard=cfg.shard,
                                   progress=cfg.progress)
    if out is None:
        print("this shard is done; the dataset is joined once every shard has run")
        return
    data = load_height_dataset(out)
    if not settings.sweep:                          # the VAE's patches: nothing was grasped
        print(json.dumps({"grasps": len(data), "patches_only": True, "objects": sorted(set(data.object)),
                          "seed": settings.seed}, indent=1))
    else:
        per_object = corrections(data)
        print(json.dumps({"grasps": len(data), "label": settings.label,
                          "no_label": int((~np.isfinite(data.target)).sum()), **per_object,
                          "epsilon_vs_kept": confusion(grasp_table(data))}, indent=1))
    print(f"dataset: {Path(out).resolve()}")


if __name__ == "__main__":
    check_command_line("build_height_dataset")
    main()
