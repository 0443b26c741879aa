"""Small Cornell-format datasets of boxes with known poses, for tests and for the demo when no
real data is present. The geometry is exact, so readers and metrics can be checked against it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..grasp import GraspRectangles, corners_from_params
from ..io import FSRModel, write_cornell_sample, write_text_atomic


def synthetic_box_scene(rng: np.random.Generator, shape=(480, 640), box=None):
    """One image: a box on a table. Returns rgb, depth, positives (with voltages), negatives, box."""
    h, w = shape
    if box is None:
        box = {"length": rng.uniform(80, 160), "breadth": rng.uniform(30, 60),
               "height": rng.uniform(0.02, 0.08), "colour": rng.integers(40, 255, 3)}
    center = np.array([rng.uniform(0.35, 0.65) * w, rng.uniform(0.35, 0.65) * h])
    axis = rng.uniform(-np.pi / 2, np.pi / 2)               # direction of the long side
    table = 0.65 + 0.02 * rng.standard_normal()
    yy, xx = np.mgrid[0:h, 0:w]
    depth = (table + 1e-5 * (yy - h / 2)).astype(np.float32)
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[:] = np.array([170, 160, 150]) + rng.integers(-10, 10, 3)
    outline = np.round(corners_from_params(center, axis, box["length"], box["breadth"]) * 16).astype(np.int32)
    mask = np.zeros((h, w), np.uint8)
    cv2.fillPoly(mask, [outline], 1, shift=4)
    rgb[mask > 0] = box["colour"]
    depth[mask > 0] -= box["height"]
    depth += rng.normal(0, 5e-4, depth.shape).astype(np.float32)
    # positives: across the box (opening perpendicular to the long side), along its middle
    n = int(rng.integers(3, 6))
    along = rng.uniform(-box["length"] / 3, box["length"] / 3, n)
    direction = np.array([np.cos(axis), -np.sin(axis)])
    centers = center + along[:, None] * direction
    pos_angle = axis + np.pi / 2 + np.radians(rng.uniform(-10, 10, n))
    # force label: heavier (taller) boxes need more force; the FSR model turns newtons into volts
    newtons = 3.0 + 60.0 * box["height"] + rng.uniform(-0.5, 0.5, (n, 2))
    volts = FSRModel().newtons_to_volts(newtons)
    positives = GraspRectangles.from_params(centers, pos_angle, box["breadth"] * rng.uniform(1.3, 1.6, n),
                                            rng.uniform(15, 25, n), volts=volts)
    # negatives: opening along the long side, which the gripper cannot span
    negatives = GraspRectangles.from_params(centers[:2], np.full(2, axis), np.full(2, box["length"] * 0.6),
                                            np.full(2, 20.0))
    return rgb, depth, positives, negatives, box


def write_synthetic_cornell(root, n_images: int = 6, seed: int = 0, views_per_object: int = 2,
                            with_force: bool = True, folder: str = "01") -> Path:
    """Write ``n_images`` Cornell-format images (``pcd0100`` on) under ``root/folder`` and an
    ``object_ids.txt`` mapping (each box is shown in ``views_per_object`` consecutive images)."""
    root = Path(root)
    rng = np.random.default_rng(seed)
    lines, box = [], None
    for i in range(n_images):
        if i % views_per_object == 0:
            box = None
        rgb, depth, pos, neg, box = synthetic_box_scene(rng, box=box)
        if not with_force:
            pos = GraspRectangles(pos.corners)
        number = 100 + i
        write_cornell_sample(root / folder, f"pcd{number:04d}", rgb, depth, pos, neg)
        lines.append(f"{number:04d} {i // views_per_object}")
    write_text_atomic(root / "object_ids.txt", "\n".join(lines) + "\n")
    return root
