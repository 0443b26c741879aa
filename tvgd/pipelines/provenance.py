"""What a grasp + force model was trained on, recorded in its checkpoint.

The force-control experiment needs two things from the training data: which material families
and seed stream its scenes came from (a test object must be a new instance, never a training
scene), and the one fixed force a vision-only gripper would close with, the force that holds 95%
of the training grasps (the ``fixed95`` baseline).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..datasets.hdf5 import label_forces, open_grasp_file
from ..errors import DataFormatError
from ..io.records import SimulationRecord, checked_record, checked_training_record
from ..sim.families import check_record_names
from ..sim.grasp_dataset import training_families
from ..tactile import FSRModel

FIXED_FORCE_SHARE = 0.95


def fixed_force(labels, share: float = FIXED_FORCE_SHARE) -> float | None:
    """The smallest label force with at least ``share`` of ``labels`` at or below it (N)."""
    labels = np.asarray(labels, dtype=float)
    if not len(labels):
        return None
    return float(np.quantile(labels, share, method="inverted_cdf"))


def simulation_record(path) -> dict | None:
    """The simulated source's settings that matter downstream, or None for a dataset of real images."""
    with open_grasp_file(path, arrays=False) as f:
        text = f.attrs.get("simulation")
    if text is None:
        return None
    try:
        s = json.loads(text)
    except (TypeError, json.JSONDecodeError) as e:
        raise DataFormatError(path, f"attribute 'simulation' is not the JSON of a simulated source's settings ({e})") \
            from None
    appearance = s.get("appearance", {}) if isinstance(s, dict) else None
    if not isinstance(appearance, dict):
        raise DataFormatError(path, f"attribute 'simulation' must be the JSON object of sim_settings.json, got {text[:60]!r}")
    excluded = s.get("exclude_families", [])
    if not isinstance(excluded, list):
        raise DataFormatError(path, f"simulation.exclude_families: must be a list of family names, got {excluded!r}")
    record = {"stream": s.get("stream", "train"), "seed": s.get("seed"), "n_scenes": s.get("n_scenes"),
              "families": training_families(excluded), "exclude_families": list(excluded),
              "safety_factor": s.get("safety_factor"), "appearance_enabled": appearance.get("enabled", False),
              "dataset_version": s.get("dataset_version"), "depth_noise": s.get("depth_noise")}
    check_record_names(path, {"simulation": record}, field="")
    # the schema, not bool(): "no" is refused, never read as True
    return checked_record(SimulationRecord, record, path, "simulation").model_dump(exclude_unset=True)


def training_scene_records(path, train_images) -> list[dict] | None:
    """The simulated source folder's per-scene records (``meta/*.json``) of the training images,
    or None for real images, or where the source folder is no longer beside the file."""
    with open_grasp_file(path) as f:
        root = f.attrs.get("root")
        if "simulation" not in f.attrs or root is None:
            return None
        keep = np.isin(f["image_index"][:], train_images) & (f["copy"][:] == 0)
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["name"][:][keep]]
    metas = [Path(root, "meta", Path(name).name + ".json") for name in names]
    if not metas or not all(m.is_file() for m in metas):
        return None
    return [json.loads(m.read_text()) for m in metas]


def training_label_facts(path, train_images) -> dict:
    """Of the training images' labelled grasps: the median label force (N) of each material
    family (what a gripper that knows only an object's material would close with) and the label
    learnability (the cross-validated R^2 of log label force on family and log volume: the
    ceiling on what a force read from the image can explain). Empty for real images."""
    from ..sim.grasp_dataset import label_learnability
    metas = training_scene_records(path, train_images)
    if metas is None:
        return {"median_by_family": None, "learnability_r2": None}
    by_family: dict[str, list[float]] = {}
    for m in metas:
        for g in m["grasps"]:
            if "label_force" in g:
                by_family.setdefault(m["objects"][g["object"]]["family"], []).append(float(g["label_force"]))
    return {"median_by_family": {fam: float(np.median(v)) for fam, v in sorted(by_family.items())} or None,
            "learnability_r2": label_learnability(metas)["r2_log_force"]}


def training_record(path, train_images, fsr: FSRModel) -> dict:
    """The record a checkpoint keeps of its training data: the file, the simulation's families,
    seed stream and safety factor (None for real images), the training split's label forces (their
    median overall and per material family) and the ``fixed95`` force computed from them."""
    labels = label_forces(path, train_images, fsr)
    record = {"data": str(path), "simulation": simulation_record(path), "train_images": int(len(train_images)),
              "label_force_n": {"grasps": int(len(labels)),
                                "median": float(np.median(labels)) if len(labels) else None,
                                **training_label_facts(path, train_images)},
              "fixed95_force_n": fixed_force(labels)}
    return checked_training_record(record, path)        # checked as a checkpoint's load will check it
