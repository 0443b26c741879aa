"""``python train.py +experiment=stability_ensemble``: the grasp-stability studies on a tactile
table (simulated on the bench, or a real one with ``data=tactile_table``), the final model saved
with skops, and, on bench data, the closed loop that tightens until the model says stable.

Outputs in the run directory: ``metrics.json``, ``cross_validation.md``, ``ratio_study.csv`` /
``.png``, ``table1.md`` / ``.json``, ``table2.md`` / ``.json``, ``model.skops``, ``model.onnx`` (the
same model for onnxruntime, when it exports exactly), and for bench data
``dataset_preview.png``, ``closed_loop.md`` / ``.json`` / ``.png`` and, when thresholds are swept,
``closed_loop_thresholds.md`` / ``.json`` / ``.png`` (on the validation trials).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from ..io.atomic import write_text_atomic
from ..stability.models import PAPER_MODELS, TUNED_MODELS, make_model, save_model
from ..stability.table import read_tactile_table
from .cli import setting
from ..errors import SettingsError

log = logging.getLogger(__name__)


def stability_data_settings(d: DictConfig):
    """The simulated dataset's settings from a ``data/stability_bench`` config node."""
    from ..stability.dataset import StabilityDatasetSettings
    return StabilityDatasetSettings(objects=tuple(d.objects), grasps_per_object=setting(d, "grasps_per_object", int),
                                    force_spread=setting(d, "force_spread", float),
                                    force_tolerance=setting(d, "force_tolerance", float),
                                    pressure_noise=setting(d, "pressure_noise", float),
                                    pad_grid=setting(d, "pad_grid", (tuple, int)), seed=setting(d, "seed", int))


def load_table(cfg: DictConfig):
    """The tactile table of ``cfg.data``; for the bench, the dataset is simulated once into the cache."""
    d = cfg.data
    if d.kind == "table":
        if not d.get("path"):
            raise SettingsError("data.path must name the tactile table (.csv or .h5)")
        columns = d.get("feature_columns")
        columns = OmegaConf.to_container(columns) if OmegaConf.is_list(columns) else columns
        return read_tactile_table(d.path, d.label_column, d.get("group_column"), columns, d.positive_label), None
    if d.kind != "bench":
        raise SettingsError(f"data.kind must be 'bench' or 'table', got {d.kind!r}")
    from ..stability.dataset import build_stability_dataset, default_dataset_path
    s = stability_data_settings(d)
    path = Path(d.path) if d.get("path") else default_dataset_path(cfg.paths.cache_dir, s)
    if not path.is_file():
        log.info("simulating the stability dataset (%d grasps) into %s; this happens once", s.n_grasps, path)
    out = build_stability_dataset(path, s, workers=cfg.get("workers"), progress=cfg.get("progress", True))
    return read_tactile_table(out, "stable", "object"), s


def _study_settings(cfg: DictConfig, n_groups: int):
    from ..stability.studies import StudySettings
    st = cfg.study
    # the per-object ratio study makes sense for a handful of objects, not for dozens
    per_object = 0 < n_groups <= setting(st, "per_object_max_groups", int)
    return StudySettings(models=tuple(PAPER_MODELS), folds=setting(st, "folds", int),
                         object_folds=setting(st, "object_folds", int), ratios=setting(st, "ratios", (tuple, float)),
                         repeats=setting(st, "repeats", int), table1_ratio=setting(st, "table1_ratio", float),
                         table2_ratio=setting(st, "table2_ratio", float), scale=bool(st.scale),
                         per_object=per_object, seed=setting(cfg, "seed", int), workers=cfg.get("workers"),
                         progress=cfg.get("progress", True))


def _loop_settings(cfg: DictConfig, objects: tuple):
    from ..stability.closed_loop import ClosedLoopSettings
    c = cfg.closed_loop
    # "validation": chosen from the candidate thresholds on the validation trials
    threshold = None if c.threshold in (None, "validation") else setting(cfg, "closed_loop.threshold", float)
    return ClosedLoopSettings(objects=objects, trials_per_object=setting(c, "trials_per_object", int),
                              start_force=setting(c, "start_force", float), growth=setting(c, "growth", float),
                              cycle_time=setting(c, "cycle_time", float), threshold=threshold,
                              thresholds=setting(cfg, "closed_loop.thresholds", (tuple, float)),
                              validation_trials_per_object=setting(c, "validation_trials_per_object", int),
                              validation_seed=setting(c, "validation_seed", int),
                              fixed_force=setting(c, "fixed_force", float), seed=setting(c, "seed", int))


def run_stability(cfg: DictConfig) -> dict:
    from ..stability import figures, studies
    from ..stability.dataset import STABILITY_OBJECTS
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    final_name = str(cfg.final_model)
    if final_name not in PAPER_MODELS + TUNED_MODELS:
        raise SettingsError(f"final_model must be one of {PAPER_MODELS + TUNED_MODELS}, got {final_name!r}")
    _study_settings(cfg, 0)                     # bad study and loop settings fail before any simulation
    trials = setting(cfg, "closed_loop.trials_per_object", int)
    loop = _loop_settings(cfg, tuple(STABILITY_OBJECTS)) if trials > 0 else None
    table, bench_settings = load_table(cfg)
    s = _study_settings(cfg, len(table.group_names))
    log.info("%s", table.summary())
    if table.map_shape is not None and table.group_names:
        figures.dataset_preview(table, out_dir / "dataset_preview.png")

    models = PAPER_MODELS + (TUNED_MODELS if cfg.study.tuned else ())
    cv = studies.cross_validated_accuracy(table, s, models)
    rows = studies.ratio_study(table, s)
    summary = studies.summarise_ratio_study(rows)
    write_text_atomic(out_dir / "cross_validation.md", studies.cv_table(cv))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, ["dataset", "scale", "ratio", "model", "mean", "std", "n"])
    writer.writeheader()
    writer.writerows(summary)
    write_text_atomic(out_dir / "ratio_study.csv", buffer.getvalue())
    figures.ratio_figure(summary, s.models, s.scale, out_dir / "ratio_study.png")
    t1, t1_json = studies.table1(summary, s)
    t2, t2_json = studies.table2(summary, s)
    for name, text, data in (("table1", t1, t1_json), ("table2", t2, t2_json)):
        write_text_atomic(out_dir / f"{name}.md", text)
        write_text_atomic(out_dir / f"{name}.json", json.dumps(data, indent=1))

    final = make_model(final_name, scale=s.scale, random_state=s.seed, groups=table.groups).fit(table.features,
                                                                                              table.stable)
    model_path = save_model(final, out_dir / "model.skops")
    from ..stability.deploy import DeployedModel
    runtime = DeployedModel(final, table.features[:256])     # exported and checked once: the file and the loop's
    onnx_path, why = runtime.write_onnx(out_dir / "model.onnx")
    if onnx_path is None:
        log.warning("model.onnx not written: %s", why)
    metrics = {**cv, "data": table.summary(), "final_model": final_name}
    metrics["onnx"] = {"written": onnx_path is not None, "why_not": why or None}
    result = {"output_dir": str(out_dir), "model": str(model_path), "cv_table": studies.cv_table(cv),
              "table1": t1, "table2": t2}

    if bench_settings is not None and trials > 0:
        from ..stability import closed_loop as cl
        loop = dataclasses.replace(loop, objects=tuple(bench_settings.objects))
        metrics["closed_loop_runtime"] = {"onnxruntime_parts": runtime.on_runtime[0], "parts": runtime.on_runtime[1]}
        if loop.thresholds:
            _, sweep = cl.threshold_sweep(runtime, loop, bench_settings, cfg.get("workers"), cfg.get("progress", True))
            chosen = cl.choose_threshold(sweep) if loop.threshold is None else None
            write_text_atomic(out_dir / "closed_loop_thresholds.md", cl.sweep_table(sweep, chosen))
            write_text_atomic(out_dir / "closed_loop_thresholds.json",
                              json.dumps({"validation_seed": loop.validation_seed, "chosen": chosen, "sweep": sweep},
                                         indent=1))
            figures.threshold_figure(sweep, loop.threshold or chosen, out_dir / "closed_loop_thresholds.png")
            metrics["closed_loop_thresholds"] = {"chosen": chosen, "sweep": sweep}
            if chosen is not None:
                log.info("closed loop: threshold %.2f chosen on %d validation trials", chosen, sweep[0]["trials"])
                loop = dataclasses.replace(loop, threshold=chosen)
        trial_rows = cl.closed_loop_study(runtime, loop, bench_settings, cfg.get("workers"), cfg.get("progress", True))
        loop_summary = cl.summarise_closed_loop(trial_rows)
        write_text_atomic(out_dir / "closed_loop.md", cl.closed_loop_table(loop_summary))
        write_text_atomic(out_dir / "closed_loop.json", json.dumps({"summary": loop_summary, "trials": trial_rows}))
        figures.closed_loop_figure(trial_rows, out_dir / "closed_loop.png")
        metrics["closed_loop"] = loop_summary
        result["closed_loop"] = cl.closed_loop_table(loop_summary)
    elif trials > 0:
        log.info("closed loop skipped: it runs on the bench, whose pads the model must have been trained on "
                 "(data.kind=bench)")
    write_text_atomic(out_dir / "metrics.json", json.dumps(metrics, indent=1))
    result["metrics"] = metrics
    return result
