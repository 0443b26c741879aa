"""Every pipeline behind ``train.py`` and ``evaluate.py``, by the name in the config's ``pipeline``
key. An entry is a function from the config to a results dict, whose ``report`` is what the
entry point prints. The names are the project's own: nothing read from a config file chooses
which code runs beyond picking one of these.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

from omegaconf import DictConfig

from ..errors import SettingsError

log = logging.getLogger(__name__)


def _lines(result: dict, keys) -> str:
    return "\n".join(str(result[k]).rstrip("\n") for k in keys if result.get(k))


def grasp_training(cfg: DictConfig) -> dict:
    from .train import train
    result = train(cfg)
    lines = [f"run directory: {result['output_dir']}"]
    lines += [f"{k.replace('_', ' ')}: {result[k]}" for k in ("best_checkpoint", "last_checkpoint") if result.get(k)]
    lines.append(f"tensorboard: tensorboard --logdir {result['output_dir']}/tensorboard")
    if result.get("metrics", {}).get("table"):          # written by the first process
        lines.append(result["metrics"]["table"].rstrip("\n"))
    return {**result, "report": "\n".join(lines)}


def stability(cfg: DictConfig) -> dict:
    from .stability import run_stability
    result = run_stability(cfg)
    head = f"run directory: {result['output_dir']}\nmodel: {result['model']}"
    return {**result, "report": "\n".join(filter(None, [head, _lines(result, ("cv_table", "table1", "table2",
                                                                               "closed_loop"))]))}


def contact_learning(cfg: DictConfig) -> dict:
    from .contact_learning import run_contact_learning
    result = run_contact_learning(cfg)
    return {**result, "report": f"run directory: {result['output_dir']}\n{result['table'].rstrip()}"}


def height_vae(cfg: DictConfig) -> dict:
    from .height import run_height_vae
    result = run_height_vae(cfg)
    return {**result, "report": f"run directory: {result['output_dir']}\nvae: {result['vae']}\n"
                                f"tensorboard: tensorboard --logdir {result['output_dir']}/tensorboard"}


def height_regressor(cfg: DictConfig) -> dict:
    from .height import run_height_regressor
    result = run_height_regressor(cfg)
    head = f"run directory: {result['output_dir']}\nheight corrector: {result['model']}"
    return {**result, "report": "\n".join(filter(None, [head, _lines(result, ("epsilon", "table", "evaluation"))]))}


def grasp_test(cfg: DictConfig) -> dict:
    from .evaluate import evaluate_checkpoint
    out_dir = Path(cfg.paths.output_dir)
    m = evaluate_checkpoint(cfg.ckpt_path, out_dir, cfg.data_path, cfg.split, cfg.n_figures, cfg.precision,
                            accelerator=cfg.accelerator, devices=cfg.devices, batch_size=cfg.batch_size,
                            test_time_rotations=cfg.test_time_rotations, test_fraction=cfg.test_fraction)
    return {**m, "report": f"{m['table'].rstrip()}\nmetrics: {out_dir / 'metrics.json'}\n"
                           f"predictions: {out_dir / 'predictions.png'}"}


def plan(cfg: DictConfig) -> dict:
    import json

    from .evaluate import plan_image
    if not cfg.image or not cfg.depth:
        raise SettingsError("planning needs image=RGB.png and depth=D.tiff")
    out_png = Path(cfg.paths.output_dir) / "plan.png"
    grasps = plan_image(cfg.ckpt_path, cfg.image, cfg.depth, out_png, cfg.n_grasps, cfg.precision,
                        test_time_rotations=cfg.test_time_rotations)
    lines = [json.dumps({"center_px": g.center, "angle_deg": round(float(g.angle) * 57.29578, 2),
                         "opening_px": round(g.opening, 1), "quality": round(g.quality, 3), "force_n": g.force})
             for g in grasps]
    unlike = forces_unlike_training(cfg.ckpt_path, grasps)
    if unlike:
        log.warning("%s", unlike)
    return {"grasps": grasps, "report": "\n".join(lines + ([unlike] if unlike else []) + [f"drawing: {out_png}"])}


def forces_unlike_training(ckpt_path, grasps) -> str | None:
    """A warning when a planned force is far (3x) above every force the network was trained on
    (the largest per-family median label the checkpoint records): the frame is unlike its
    training images, and its forces should not be executed as they are."""
    from ..models.checkpoints import load_checkpoint
    labels = (load_checkpoint(ckpt_path)["hyper_parameters"].get("training_data") or {}).get("label_force_n") or {}
    known = [*(labels.get("median_by_family") or {}).values(), labels.get("median")]
    known = [float(v) for v in known if v is not None]
    forces = [float(max(g.force)) for g in grasps if g.force is not None]
    if not known or not forces or max(forces) <= 3 * max(known):
        return None
    return (f"warning: a planned force of {max(forces):.1f} N is over 3x every force this network was trained on "
            f"(label medians up to {max(known):.1f} N): the image is unlike its training images; do not execute "
            "these forces as they are")


def force_control(cfg: DictConfig) -> dict:
    from .force_control import run_force_control
    out_dir = Path(cfg.paths.output_dir)
    result = run_force_control(cfg, out_dir)
    return {**result, "report": f"{result['table'].rstrip()}\nmetrics: {out_dir / 'metrics.json'}"}


PIPELINES: dict[str, Callable[[DictConfig], dict]] = {
    "grasp_training": grasp_training, "stability": stability, "contact_learning": contact_learning,
    "height_vae": height_vae, "height_regressor": height_regressor,
    "grasp_test": grasp_test, "plan": plan, "force_control": force_control,
}


def run_pipeline(cfg: DictConfig) -> dict:
    """The results of the pipeline the config names (``pipeline: <name>``)."""
    name = cfg.get("pipeline")
    if name not in PIPELINES:
        raise SettingsError(f"pipeline must be one of {', '.join(PIPELINES)}, got {name!r}")
    return PIPELINES[name](cfg)
