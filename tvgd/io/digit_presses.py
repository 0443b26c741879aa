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

from ._text import read_number_rows
from .errors import DataFormatError

BASE_NAMES = ("base.png", "median_bg_DERIVED.png")


@dataclass
class LabelledPresses:
    base: np.ndarray                   # (H, W, 3) uint8 no-contact image
    images: list                       # (H, W, 3) uint8 presses
    names: list                        # file names
    circles: np.ndarray                # (N, 3) labelled x, y, radius (pixels)


# a DIGIT frame is 320x240 or 640x480: a press image far beyond that is not one, and is not decoded
MAX_PRESS_PIXELS = 4096 * 4096
MIN_RADIUS_PX = 1.0                    # a labelled contact smaller than a pixel is a typing slip
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's header (its first chunk, IHDR), before anything is decoded."""
    with open(path, "rb") as f:
        head = f.read(24)
    if len(head) < 24 or head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise DataFormatError(path, "not a PNG image (no PNG header)")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _read_image(path: Path) -> np.ndarray:
    w, h = _png_size(path)
    if w * h > MAX_PRESS_PIXELS:
        raise DataFormatError(path, f"a {w}x{h} image is far larger than a tactile sensor's frame "
                                    f"(at most {MAX_PRESS_PIXELS} pixels read): not decoded")
    img = cv2.imread(str(path))
    if img is None:
        raise DataFormatError(path, "not a readable image")
    return img


def _read_circles(labels: Path, n_images: int) -> tuple[np.ndarray, list[int]]:
    """The labelled circles, one row per image, and the line each came from (a UTF-8 byte-order
    mark and Windows line ends are accepted; a NaN is refused naming its line)."""
    rows = read_number_rows(labels, 3)
    if len(rows) != n_images:
        raise DataFormatError(labels, f"expected {n_images} rows of center_x,center_y,radius, one per image "
                                      f"in file-name order, got {len(rows)}")
    for line, values in rows:
        if any(np.isnan(v) for v in values):
            raise DataFormatError(labels, f"not a number in center_x,center_y,radius = {values}", line)
    return np.array([v for _, v in rows], dtype=np.float64).reshape(-1, 3), [line for line, _ in rows]


def _check_circles(labels: Path, circles: np.ndarray, lines: list[int], names: list[str], shape) -> None:
    """Each circle's centre inside its image and its radius between a pixel and the image's size."""
    h, w = shape[:2]
    for (x, y, r), line, name in zip(circles, lines, names):
        if not (0 <= x < w and 0 <= y < h):
            raise DataFormatError(labels, f"centre ({x:g}, {y:g}) of {name} lies outside its {w}x{h} image", line)
        if not MIN_RADIUS_PX <= r <= max(h, w):
            raise DataFormatError(labels, f"radius {r:g} of {name} must be between {MIN_RADIUS_PX:g} px and the "
                                          f"image's size ({max(h, w)} px)", line)


def load_labelled_presses(folder) -> LabelledPresses:
    folder = Path(folder)
    base_path = next((folder / n for n in BASE_NAMES if (folder / n).is_file()), None)
    if base_path is None:
        raise DataFormatError(folder, f"no base image ({' or '.join(BASE_NAMES)})")
    paths = sorted((folder / "qt_images").glob("*.png"))
    labels = folder / "csv" / "annotate.csv"
    if not paths or not labels.is_file():
        raise DataFormatError(folder, "expected qt_images/*.png and csv/annotate.csv")
    circles, lines = _read_circles(labels, len(paths))
    base = _read_image(base_path)
    images = [_read_image(p) for p in paths]
    wrong = [p.name for p, img in zip(paths, images) if img.shape != base.shape]
    if wrong:
        raise DataFormatError(folder, f"images {wrong} differ in size from the base image {base.shape[:2]}")
    names = [p.name for p in paths]
    _check_circles(labels, circles, lines, names, base.shape)
    return LabelledPresses(base, images, names, circles)
