"""Grasping with vs without the learnt height correction (the source paper's Table III).

New scenes of each object (a seed apart from the training data's): seen objects in new poses and
the difficult objects kept out of training. Each candidate is grasped on the bench at the
heuristic height z_i, at z_i + the predicted correction (clipped to the range of heights the
dataset tried) and, as the control, at z_i + the training data's median correction, which tells
how much of the gain a constant offset gives without looking at the patch; all with the dataset's
grip force. Kept = held or slipped (``kept_rate``), held = without slipping (``held_rate``).
"""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np
import torch

from ..sim.bench import Bench
from ..sim.episodes import WorldGrasp, held, kept, run_grasp
from .corrector import load_height_corrector
from .dataset import HeightDatasetSettings, candidate_grasps, heuristic_and_patch, make_scene, observe, settings_from_dict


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
    rows = []
    for grasp in candidate_grasps(bench, rng, s.candidates_per_scene):
        z_i, patch = heuristic_and_patch(bench, rgb, hmap, grasp, s)
        # clipped to the heights the dataset tried
        correction = float(np.clip(corrector.predict(patch[None])[0], min(s.offsets), max(s.offsets)))
        row = {"object": name, "scene": index, "z_initial": z_i, "correction": correction}
        for key, z in (("without", z_i), ("with", z_i + correction), ("constant", z_i + constant)):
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
        for key in ("without", "with", "constant"):
            out[f"kept_rate_{key}"] = float(np.mean([kept(r[key]) for r in sel])) if sel else None
            out[f"held_rate_{key}"] = float(np.mean([held(r[key]) for r in sel])) if sel else None
        out["mean_correction_m"] = float(np.mean([r["correction"] for r in sel])) if sel else None
        return out
    objects = {name: rates([r for r in rows if r["object"] == name]) for name in dict.fromkeys(r["object"] for r in rows)}
    groups = {"difficult": [n for n in objects if n in difficult], "seen": [n for n in objects if n not in difficult]}
    summary = {}
    for group, names in groups.items():
        if names:   # the mean over objects, so each object weighs the same
            summary[group] = {k: float(np.mean([objects[n][k] for n in names]))
                              for k in (f"{rate}_{key}" for rate in ("kept_rate", "held_rate")
                                        for key in ("without", "with", "constant"))}
    return {"objects": objects, "groups": summary}


def markdown(result: dict, difficult) -> str:
    lines = ["Kept (held or slipped) / held (%) at the heuristic height z_i (without), with the predicted correction "
             "(with), and with the training data's median correction (constant)", "",
             "| object | kind | grasps | kept without | kept with | kept constant | held without | "
             "held with | held constant | mean correction (cm) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, o in result["objects"].items():
        kind = "difficult, unseen" if name in difficult else "seen, new poses"
        lines.append(f"| {name} | {kind} | {o['grasps']} | " + " | ".join(
            f"{100 * o[f'{m}_{k}']:.0f}" for m in ("kept_rate", "held_rate") for k in ("without", "with", "constant"))
            + f" | {100 * o['mean_correction_m']:+.2f} |")
    for group, g in result["groups"].items():
        lines.append(f"| **mean, {group}** | | | " + " | ".join(
            f"{100 * g[f'{m}_{k}']:.1f}" for m in ("kept_rate", "held_rate") for k in ("without", "with", "constant"))
            + " | |")
    return "\n".join(lines) + "\n"
