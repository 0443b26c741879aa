"""Simulate the grasp-stability dataset on the MuJoCo bench (HDF5, optionally CSV too).

    python data_tools/build_stability_dataset.py out=data/stability.h5
    python data_tools/build_stability_dataset.py out=data/stability.h5 grasps_per_object=100 csv=data/stability.csv
    python data_tools/build_stability_dataset.py out=data/stability.h5 shard=0/4     (one of 4 machines)
    python data_tools/build_stability_dataset.py --help

An interrupted run resumes: run the same command again. With shards, the run that finds every
part done joins them into ``out``.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tvgd.parallel import check_output_file, cluster, own_hdf5
from tvgd.pipelines.cli import check_command_line, clear_errors
from tvgd.pipelines.stability import stability_data_settings
from tvgd.stability.dataset import build_stability_dataset, dataset_summary
from tvgd.stability.table import read_tactile_table, write_tactile_csv, written_tactile_csv


@hydra.main(version_base="1.3", config_path="../conf", config_name="build_stability_dataset")
@clear_errors
def main(cfg: DictConfig) -> None:
    settings = stability_data_settings(cfg)
    check_output_file(cfg.out, ours=own_hdf5, kind="an HDF5 dataset with its build settings")   # before the simulation
    if cfg.csv:
        check_output_file(cfg.csv, "csv", ours=written_tactile_csv, kind="a tactile table this builder wrote")
    with cluster(cfg.executor):
        out = build_stability_dataset(cfg.out, settings, workers=cfg.workers, shard=cfg.shard,
                                      progress=cfg.progress)
    if out is None:
        print("this shard is done; the dataset is joined once every shard has run")
        return
    table = read_tactile_table(out, "stable", "object")
    print(json.dumps(dataset_summary(table, out), indent=1))
    print(f"dataset: {Path(out).resolve()}")
    if cfg.csv:
        print(f"csv: {write_tactile_csv(table, cfg.csv).resolve()}")
    if cfg.preview:
        from tvgd.stability.figures import dataset_preview
        png = dataset_preview(table, Path(HydraConfig.get().runtime.output_dir) / "preview.png")
        print(f"preview: {png.resolve()}")


if __name__ == "__main__":
    check_command_line("build_stability_dataset")
    main()
