"""``python evaluate.py +experiment=force_control ckpt_path=...``: the config to
``tvgd.force_control.run_force_experiment``."""

from __future__ import annotations

from omegaconf import DictConfig

from ..force_control import ForceExperimentSettings, run_force_experiment
from .cli import flag, setting


def force_settings(cfg: DictConfig) -> ForceExperimentSettings:
    fc = cfg.force_control
    return ForceExperimentSettings(objects=tuple(fc.objects), trials_per_object=setting(fc, "trials_per_object", int),
                                   calibration_trials_per_object=setting(fc, "calibration_trials_per_object", int),
                                   grasp_depth=setting(fc, "grasp_depth", float),
                                   opening_beyond_prediction=setting(fc, "opening_beyond_prediction", float),
                                   force_tolerance=setting(fc, "force_tolerance", float),
                                   novel_materials=flag(cfg, "test.novel_materials"),
                                   alphas=setting(fc, "alphas", (tuple, float)),
                                   precision=str(cfg.precision), seed=setting(fc, "seed", int),
                                   calibration_seed=setting(fc, "calibration_seed", int))

def run_force_control(cfg: DictConfig, out_dir) -> dict:
    return run_force_experiment(cfg.ckpt_path, out_dir, force_settings(cfg), cfg.get("workers"),
                                cfg.get("progress", True), cfg.force_control.get("figure_object"))
