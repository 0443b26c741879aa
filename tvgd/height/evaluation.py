"""Grasping with vs without the learnt height correction (the source paper's Table III).

New scenes of each object (a seed apart from the training data's: new instances in new poses).
Each candidate is grasped on the bench at the heuristic height z_i (``without``), at z_i + the
predicted correction clipped to the range of heights the dataset tried (``with``), at z_i + the
training data's median correction (``constant``: how much of the gain a constant offset gives
without looking at the patch) and at the height of its own label (``oracle``: the candidate is
swept over the dataset's heights as in training, and grasped at the label's height, or at z_i
where no height held); all with the dataset's grip force. Kept = held or slipped
(``kept_rate``), held = without slipping (``held_rate``).
"""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np
import torch

from ..sim.bench import Bench
from ..sim.episodes import WorldGrasp, held, kept, run_grasp
from .corrector import load_height_corrector
from .dataset import (HeightDatasetSettings, contact_area, height_label, heuristic_and_patch, make_scene, observe,
                      scene_candidates, settings_from_dict, try_heights)

COLUMNS = ("without", "with", "constant", "oracle")


_CORRECTOR: dict = {}


def _corrector(path: str):
    """One corrector per process (workers load the file once)."""
    if path not in _CORRECTOR:
        torch.set_num_threads(1)
        _CORRECTOR[path] = load_height_corrector(path)
    return _CORRECTOR[path]


def evaluate_scene(task) -> list[dict]:
    """Every candidate of one evaluation scene, without and with the correction."""
    settings, index, corrector_path, constant = task
    s = settings_from_dict(settings)
    corrector = _corrector(corrector_path)
    scene, rng, name = make_scene(s, index)
    bench = Bench(scene, s.bench_config())
    rgb, hmap = observe(bench, s, rng)
    area = contact_area(s)
    rows = []
    for grasp in scene_candidates(bench, rng, rgb, hmap, s):
        z_i, patch = heuristic_and_patch(bench, rgb, hmap, grasp, s)
        # clipped to the heights the dataset tried
        correction = float(np.clip(corrector.predict(patch[None])[0], min(s.offsets), max(s.offsets)))
        swept = try_heights(bench, grasp, z_i + np.asarray(s.offsets), s, area)
        _, label = height_label(s.offsets, swept["outcome"], swept["epsilon"], s.label)
        label = float(label) if np.isfinite(label) else 0.0
        row = {"object": name, "scene": index, "z_initial": z_i, "correction": correction, "label": label}
        for key, z in (("without", z_i), ("with", z_i + correction), ("constant", z_i + constant),
                       ("oracle", z_i + label)):
            rec = run_grasp(bench, WorldGrasp(grasp.x, grasp.y, float(z), grasp.yaw, grasp.opening),
                            force=s.grip_force, object_index=0, record=False)
            row[key] = rec.outcome
        rows.append(row)
    return rows


def evaluation_tasks(s: HeightDatasetSettings, objects, scenes_per_object: int, seed: int, corrector_path,
                     constant: float):
    """One task per scene: ``scenes_per_object`` scenes of each object, seeded apart from training."""
    tasks = []
    for name in objects:
        per_object = replace(s, objects=(name,), seed=seed, n_scenes=scenes_per_object)
        tasks += [(asdict(per_object), i, str(corrector_path), float(constant))
                  for i in range(scenes_per_object)]
    return tasks


def summarise(rows: list[dict], difficult) -> dict:
    """``kept_rate`` (held or slipped) and ``held_rate`` per object, without and with the correction,
    and per group."""
    def rates(sel):
        out = {"grasps": len(sel)}
        for key in COLUMNS:
            out[f"kept_rate_{key}"] = float(np.mean([kept(r[key]) for r in sel])) if sel else None
            out[f"held_rate_{key}"] = float(np.mean([held(r[key]) for r in sel])) if sel else None
        out["mean_correction_m"] = float(np.mean([r["correction"] for r in sel])) if sel else None
        out["mean_label_m"] = float(np.mean([r["label"] for r in sel])) if sel else None
        return out
    objects = {name: rates([r for r in rows if r["object"] == name]) for name in dict.fromkeys(r["object"] for r in rows)}
    groups = {"difficult": [n for n in objects if n in difficult],
              "ordinary": [n for n in objects if n not in difficult]}
    summary = {}
    for group, names in groups.items():
        if names:   # the mean over objects, so each object weighs the same
            summary[group] = {k: float(np.mean([objects[n][k] for n in names]))
                              for k in (f"{rate}_{key}" for rate in ("kept_rate", "held_rate")
                                        for key in COLUMNS)}
    return {"objects": objects, "groups": summary}


def markdown(result: dict, difficult) -> str:
    lines = ["Kept (held or slipped) / held (%) on new scenes at the heuristic height z_i (without), with the predicted "
             "correction (with), with the training data's median correction (constant) and at the candidate's own "
             "label (oracle)", "",
             "| object | kind | grasps | kept without | kept with | kept constant | kept oracle | held without | "
             "held with | held constant | held oracle | mean correction (cm) | mean label (cm) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, o in result["objects"].items():
        kind = "difficult" if name in difficult else "ordinary"
        lines.append(f"| {name} | {kind} | {o['grasps']} | " + " | ".join(
            f"{100 * o[f'{m}_{k}']:.0f}" for m in ("kept_rate", "held_rate") for k in COLUMNS)
            + f" | {100 * o['mean_correction_m']:+.2f} | {100 * o['mean_label_m']:+.2f} |")
    for group, g in result["groups"].items():
        lines.append(f"| **mean, {group}** | | | " + " | ".join(
            f"{100 * g[f'{m}_{k}']:.1f}" for m in ("kept_rate", "held_rate") for k in COLUMNS) + " | | |")
    return "\n".join(lines) + "\n"
