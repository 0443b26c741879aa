"""The grasp-height experiments.

``python train.py +experiment=height_vae``: trains the grasp-patch VAE on a height dataset
(simulated into the cache once when ``data.path`` is null). Writes ``vae.safetensors`` (weights +
architecture as plain metadata), Lightning checkpoints and TensorBoard logs with reconstructions.

``python train.py +experiment=height_regressor vae_path=...``: on the same dataset,

- the contact-area validation: ``epsilon_validation.md`` / ``.json`` (Tables I and II) and
  ``epsilon_boxplot.png`` (Figure 10);
- the regressor study on the VAE's latent means: ``regressors.md``, ``regressor_folds.png``
  (Figure 11) and ``metrics.json`` (each regressor's MAE per fold and mean, in cm);
- the height corrector (patch -> correction in m: the VAE encoder and the chosen regressor refit on all
  grasps, one scikit-learn Pipeline), ``height_corrector.skops``;
- grasping with vs without the correction on new scenes: ``evaluation.md`` / ``.json`` (Table III).
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from ..io.atomic import write_text_atomic
from .cli import flag, route_lightning_logs, setting
from ..errors import SettingsError

log = logging.getLogger(__name__)


def height_data_settings(d: DictConfig):
    """The simulated dataset's settings from a ``data/height_bench`` config node."""
    from ..height.dataset import HeightDatasetSettings
    area = OmegaConf.to_container(d.contact_area, resolve=True) if d.get("contact_area") else {}
    return HeightDatasetSettings(objects=tuple(d.objects), n_scenes=setting(d, "n_scenes", int),
                                 candidates_per_scene=setting(d, "candidates_per_scene", int),
                                 offsets=setting(d, "offsets", (tuple, float)),
                                 grip_force=setting(d, "grip_force", float),
                                 grasp_depth=setting(d, "grasp_depth", float), clearance=setting(d, "clearance", float),
                                 depth_noise=setting(d, "depth_noise", float),
                                 image_size=setting(d, "image_size", (tuple, int)),
                                 patch_size=setting(d, "patch_size", int), patch_metres=setting(d, "patch_metres", float),
                                 pad_grid=setting(d, "pad_grid", (tuple, int)), contact_area=area,
                                 transparent_seen=setting(d, "transparent_seen", float),
                                 label=str(d.get("label", "held")), sweep=flag(d, "sweep") if "sweep" in d else True,
                                 candidates=str(d.get("candidates", "ground_truth")),
                                 ckpt_path=str(d.ckpt_path) if d.get("ckpt_path") else None,
                                 seed=setting(d, "seed", int))


def default_dataset_path(cache_dir, s) -> Path:
    """Where the experiments cache the dataset of these settings (the name carries a digest of
    them, the bench's physics version and the objects' presets' version, so other settings,
    physics or presets never reuse it)."""
    import hashlib

    from ..height.objects import OBJECTS_VERSION
    from ..sim.bench import PHYSICS_VERSION
    # the label is computed from the stored outcomes on loading: files of either label are the same
    recorded = {k: v for k, v in asdict(s).items() if k != "label"}
    digest = hashlib.sha1(json.dumps(recorded, sort_keys=True, default=list).encode()).hexdigest()[:10]
    return Path(cache_dir) / f"height_{s.n_scenes}x{s.candidates_per_scene}_{digest}_p{PHYSICS_VERSION}_o{OBJECTS_VERSION}.h5"


def load_dataset(cfg: DictConfig):
    from ..height.dataset import build_height_dataset, load_height_dataset
    d = cfg.data
    label = str(d.get("label", "held"))
    if d.get("path"):
        return load_height_dataset(d.path, label=label)
    s = height_data_settings(d)
    path = default_dataset_path(cfg.paths.cache_dir, s)
    if not path.is_file():
        log.info("simulating the height dataset (%d scenes) into %s; this happens once", s.n_scenes, path)
    build_height_dataset(path, s, workers=cfg.get("workers"), progress=cfg.get("progress", True))
    return load_height_dataset(path, label=label)


def scene_split(scenes: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Training and validation rows, whole scenes on either side."""
    unique = np.unique(scenes)
    rng = np.random.default_rng(seed)
    n_val = max(1, int(round(val_fraction * len(unique)))) if len(unique) > 1 else 0
    val = rng.choice(unique, n_val, replace=False) if n_val else np.array([], dtype=unique.dtype)
    is_val = np.isin(scenes, val)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def run_height_vae(cfg: DictConfig) -> dict:
    import hydra
    import lightning as L
    import torch

    from ..datasets.patches import PatchDataModule
    from ..lit.height_vae import PatchVAEModule
    from ..models.patch_vae import PatchVAE, save_patch_vae
    from .train import check_trainer, compile_choice, instantiate_all
    check_config_vae(cfg)
    check_trainer(cfg)
    L.seed_everything(int(cfg.seed), workers=True)
    data = load_dataset(cfg)
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    train_rows, val_rows = scene_split(data.scene, float(cfg.val_fraction), int(cfg.seed))
    datamodule = PatchDataModule(data.patch, train_rows, val_rows, setting(cfg, "batch_size", int))
    vae = PatchVAE(channels=data.patch.shape[1], size=data.patch.shape[2], latent=setting(cfg, "vae.latent", int),
                   width=setting(cfg, "vae.width", int))
    module = PatchVAEModule(vae, lr=setting(cfg, "lr", float), beta=setting(cfg, "beta", float),
                            log_images=setting(cfg, "log_images", int))
    if compile_choice(cfg, "patch_vae"):
        vae.compile()                            # in place: the saved weights keep their names
    route_lightning_logs()
    trainer = hydra.utils.instantiate(cfg.trainer, callbacks=instantiate_all(cfg.get("callbacks")),
                                      logger=instantiate_all(cfg.get("logger")) or False)
    if len(val_rows):
        trainer.fit(module, datamodule=datamodule)
    else:                                        # no validation split: Lightning would still ask for it
        trainer.fit(module, datamodule.train_dataloader())
    best = getattr(trainer.checkpoint_callback, "best_model_path", "") if trainer.checkpoint_callback else ""
    if best:
        state = torch.load(best, map_location="cpu", weights_only=True)["state_dict"]
        module.load_state_dict(state)
    path = save_patch_vae(module.vae, out_dir / "vae.safetensors", training_data=vae_training_data(data))
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    summary = {"vae": str(path), "best_checkpoint": best or None, "train_patches": len(train_rows),
               "val_patches": len(val_rows), "metrics": metrics}
    write_text_atomic(out_dir / "metrics.json", json.dumps(summary, indent=1))
    return {"output_dir": str(out_dir), **summary}


def vae_training_data(data) -> dict:
    """What a VAE records of its training data: the dataset's seed and its objects."""
    return {"seed": data.settings.get("seed"), "objects": sorted(set(data.object.tolist())),
            "scenes": int(len(np.unique(data.scene)))}


def check_vae_apart(vae_path, study_objects, study_seeds) -> None:
    """Refuse a VAE that was trained on any of the study's objects or on its seed streams (the
    scenes of a seed are the same for every run): the study's patches must be new to the VAE."""
    from ..models.patch_vae import patch_vae_training_data
    trained = patch_vae_training_data(vae_path)
    if trained is None:
        raise SettingsError(f"{vae_path}: the VAE does not record what it was trained on, so it cannot be shown to be "
                            "apart from the study's scenes; train it again with python train.py +experiment=height_vae")
    shared = sorted(set(trained.get("objects", [])) & set(study_objects))
    if shared:
        raise SettingsError(f"{vae_path}: the VAE was trained on objects of this study ({', '.join(shared)}); train it on "
                            "other objects (data/height_vae_bench)")
    if trained.get("seed") is not None and trained["seed"] in set(study_seeds):
        raise SettingsError(f"{vae_path}: the VAE was trained on seed {trained['seed']}, one of this study's seed "
                            f"streams {sorted(set(study_seeds))}; give its data another seed")


def check_config_vae(cfg: DictConfig) -> None:
    for key, kind in (("batch_size", int), ("vae.latent", int), ("vae.width", int), ("lr", float), ("beta", float)):
        if setting(cfg, key, kind) <= 0:
            raise SettingsError(f"{key} must be positive, got {setting(cfg, key, kind)!r}")
    if not 0 <= float(cfg.val_fraction) < 1:
        raise SettingsError(f"val_fraction must be in [0, 1), got {cfg.val_fraction!r}")


def run_height_regressor(cfg: DictConfig) -> dict:
    from ..height import evaluation, regression, validation
    from ..height.dataset import settings_from_dict
    from ..height.objects import ALL_OBJECTS
    from ..models.patch_vae import load_patch_vae
    from ..parallel import ordered_map
    from ..height.corrector import encode, make_height_corrector, save_height_corrector
    names = tuple(cfg.regressors)
    unknown = [n for n in names if n not in regression.REGRESSOR_NAMES]
    if unknown or not names:
        raise SettingsError(f"regressors must be among {list(regression.REGRESSOR_NAMES)}, got {list(names)}")
    final = str(cfg.final_regressor)
    if final != "best" and final not in names:
        raise SettingsError(f"final_regressor must be 'best' or one of {list(names)}, got {final!r}")
    ev = cfg.evaluation
    for name in list(ev.seen) + list(ev.difficult):
        if name not in ALL_OBJECTS:
            raise SettingsError(f"evaluation object {name!r} is unknown; the height objects are "
                                f"{sorted(ALL_OBJECTS)}")
    vae = load_patch_vae(cfg.vae_path)
    data = load_dataset(cfg)
    if not data.settings.get("sweep", True):
        raise SettingsError("the height dataset holds patches only (sweep=false: the VAE's data); the regressor study "
                            "needs a dataset whose candidates were grasped at every height")
    eval_objects = list(ev.seen) + list(ev.difficult)
    check_vae_apart(cfg.vae_path, set(data.object.tolist()) | set(eval_objects),
                    {data.settings.get("seed"), setting(ev, "seed", int)} - {None})
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    progress, workers, seed = cfg.get("progress", True), cfg.get("workers"), int(cfg.seed)
    difficult = set(ev.difficult)

    # how far the heuristic is from the labels, per object, and the grasp depth that removes its bias
    from ..height import calibration
    per_object = calibration.corrections(data)
    ordinary = [n for n in dict.fromkeys(data.object.tolist()) if n not in difficult]
    try:
        calibrated = calibration.heuristic_calibration(data, ordinary) if ordinary else None
    except SettingsError as e:                   # every candidate on the floor: nothing to calibrate on
        log.warning("no heuristic calibration: %s", e)
        calibrated = None
    write_text_atomic(out_dir / "corrections.md", calibration.markdown(per_object, difficult))
    write_text_atomic(out_dir / "corrections.json", json.dumps({**per_object, "calibration": calibrated}, indent=1))

    # Tables I, II and Figure 10: does the contact area predict whether a grasp keeps the object?
    t = validation.grasp_table(data)
    conf, objects = validation.confusion(t), validation.per_object(t)
    write_text_atomic(out_dir / "epsilon_validation.md", validation.markdown(conf, objects))
    write_text_atomic(out_dir / "epsilon_validation.json", json.dumps({"confusion": conf, "objects": objects}, indent=1))
    validation.epsilon_boxplot(t, out_dir / "epsilon_boxplot.png")

    # Figure 11: the regressors on the VAE's latent means, target in cm
    usable = np.isfinite(data.target)                  # candidates with no held height are not regressed on
    x = encode(vae, data.patch[usable])
    y = data.target[usable]                                           # m
    study = regression.regressor_study(x, y, data.scene[usable], names, setting(cfg, "folds", int), seed, workers,
                                       progress)
    table = regression.markdown(study)
    write_text_atomic(out_dir / "regressors.md", table)
    regression.fold_figure(study, out_dir / "regressor_folds.png")
    chosen = min(study["mean"], key=study["mean"].get) if final == "best" else final
    best = regression.in_metres(regression.make_regressor(chosen, random_state=seed, groups=data.scene[usable])
                                ).fit(x, y).regressor_.best_estimator_
    # the whole patch -> correction (m) estimator, its regressor refit with the chosen settings
    corrector = make_height_corrector(vae, best).fit(data.patch[usable], data.target[usable])
    model_path = save_height_corrector(corrector, out_dir / "height_corrector.skops")
    # metres throughout (the regressors learn in cm inside their estimator); the tables show cm
    metrics = {"regressors": {n: {"mae_m_per_fold": [r["mae"] for r in study["folds"] if r["regressor"] == n],
                                  "mae_m_mean": study["mean"][n],
                                  "best_params_per_fold": [r["best_params"] for r in study["folds"]
                                                           if r["regressor"] == n]} for n in names},
               "nested_mae_m": study["nested"],
               "baseline_mae_m": {"folds": study["baseline"]["folds"],
                                  "mean": study["baseline"]["mean"]}, "grasps": int(usable.sum()),
               "label": data.settings.get("label", "argmax"), "no_label": int((~usable).sum()),
               "final_regressor": chosen, "epsilon_confusion": conf, "heuristic_calibration": calibrated,
               "correction_spread_m": per_object["spread_of_medians_m"]}

    # Table III: with vs without the correction, on new scenes
    result = {"output_dir": str(out_dir), "table": table, "epsilon": validation.markdown(conf, objects),
              "corrections": calibration.markdown(per_object, difficult), "model": str(model_path)}
    n_eval = setting(ev, "scenes_per_object", int)
    if n_eval > 0:
        s = settings_from_dict({**data.settings, "candidates_per_scene": setting(ev, "candidates_per_scene", int)})
        tasks = evaluation.evaluation_tasks(s, eval_objects, n_eval, setting(ev, "seed", int),
                                            model_path.resolve(), float(np.median(y)))
        rows = [r for scene in ordered_map(evaluation.evaluate_scene, tasks, workers, desc="with / without correction",
                                           unit="scene", progress=progress) for r in scene]
        summary = evaluation.summarise(rows, difficult)
        result["evaluation"] = evaluation.markdown(summary, difficult)
        write_text_atomic(out_dir / "evaluation.md", result["evaluation"])
        write_text_atomic(out_dir / "evaluation.json", json.dumps({**summary, "grasps": rows}, indent=1))
        metrics["evaluation"] = summary["groups"]
    write_text_atomic(out_dir / "metrics.json", json.dumps(metrics, indent=1))
    return result
