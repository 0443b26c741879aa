"""Labelled optical-tactile presses, to measure a contact-area method against hand labels
(``tvgd.tactile.contact.iou_with_circle``, ``area_ratio``).

Layout (as the digit-depth project publishes its DIGIT calibration presses): a folder with
``qt_images/*.png`` (one press per image), ``csv/annotate.csv`` (no header; ``center_x,
center_y,radius`` in pixels, one row per image in file-name order) and a no-contact base image
(``base.png``, or ``median_bg_DERIVED.png``: the per-pixel median of the presses, a stand-in
where no empty frame was recorded).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .errors import DataFormatError

BASE_NAMES = ("base.png", "median_bg_DERIVED.png")


@dataclass
class LabelledPresses:
    base: np.ndarray                   # (H, W, 3) uint8 no-contact image
    images: list                       # (H, W, 3) uint8 presses
    names: list                        # file names
    circles: np.ndarray                # (N, 3) labelled x, y, radius (pixels)


def _read_image(path: Path) -> np.ndarray:
    img = cv2.imread(str(path))
    if img is None:
        raise DataFormatError(path, "not a readable image")
    return img


def load_labelled_presses(folder) -> LabelledPresses:
    folder = Path(folder)
    base_path = next((folder / n for n in BASE_NAMES if (folder / n).is_file()), None)
    if base_path is None:
        raise DataFormatError(folder, f"no base image ({' or '.join(BASE_NAMES)})")
    paths = sorted((folder / "qt_images").glob("*.png"))
    labels = folder / "csv" / "annotate.csv"
    if not paths or not labels.is_file():
        raise DataFormatError(folder, "expected qt_images/*.png and csv/annotate.csv")
    try:
        circles = np.loadtxt(labels, delimiter=",", ndmin=2)
    except ValueError as e:
        raise DataFormatError(labels, f"not rows of center_x,center_y,radius ({e})") from None
    if circles.shape != (len(paths), 3) or not np.isfinite(circles).all() or (circles[:, 2] <= 0).any():
        raise DataFormatError(labels, f"expected {len(paths)} rows of center_x,center_y,radius (radius > 0), "
                                      f"one per image, got shape {circles.shape}")
    base = _read_image(base_path)
    images = [_read_image(p) for p in paths]
    wrong = [p.name for p, img in zip(paths, images) if img.shape != base.shape]
    if wrong:
        raise DataFormatError(folder, f"images {wrong} differ in size from the base image {base.shape[:2]}")
    return LabelledPresses(base, images, [p.name for p in paths], circles)
