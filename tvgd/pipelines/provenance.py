"""What a grasp + force model was trained on, recorded in its checkpoint.

The force-control experiment needs two things from the training data: which material families
and seed stream its scenes came from (a test object must be a new instance, never a training
scene), and the one fixed force a vision-only gripper would close with, the force that holds 95%
of the training grasps (the ``fixed95`` baseline).
"""

from __future__ import annotations

import json

import numpy as np

from ..datasets.hdf5 import label_forces, open_grasp_file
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
    with open_grasp_file(path) as f:
        text = f.attrs.get("simulation")
    if text is None:
        return None
    s = json.loads(text)
    excluded = s.get("exclude_families", [])
    return {"stream": s.get("stream", "train"), "seed": s.get("seed"), "n_scenes": s.get("n_scenes"),
            "families": training_families(excluded), "exclude_families": list(excluded),
            "safety_factor": s.get("safety_factor"), "appearance_enabled": bool(s.get("appearance", {}).get("enabled")),
            "dataset_version": s.get("dataset_version"), "depth_noise": s.get("depth_noise")}


def training_record(path, train_images, fsr: FSRModel) -> dict:
    """The record a checkpoint keeps of its training data: the file, the simulation's families,
    seed stream and safety factor (None for real images), the training split's label forces and
    the ``fixed95`` force computed from them."""
    labels = label_forces(path, train_images, fsr)
    return {"data": str(path), "simulation": simulation_record(path), "train_images": int(len(train_images)),
            "label_force_n": {"grasps": int(len(labels)),
                              "median": float(np.median(labels)) if len(labels) else None},
            "fixed95_force_n": fixed_force(labels)}
