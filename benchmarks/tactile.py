"""Speed of the optical tactile sensor processing.

    python benchmarks/tactile.py [--images 300] [--digit <folder of the real DIGIT presses>]

``ContactArea`` on one 240 x 320 image (difference, blur, threshold, closing, erosion, contours,
ellipse fit), one core, on synthetic presses (and the real DIGIT frames when given). Target:
<= 5 ms per image.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from _machine import machine

from tvgd.tactile import ContactArea
from tvgd.tactile.optical import background_image


def _time(area, images, repeat: int) -> tuple[float, float]:
    times = []
    for k in range(repeat):
        img = images[k % len(images)]
        t0 = time.perf_counter()
        area(img)
        times.append(time.perf_counter() - t0)
    ms = np.asarray(times) * 1000
    return float(np.median(ms)), float(np.percentile(ms, 99))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", type=int, default=300)
    ap.add_argument("--digit", type=Path)
    a = ap.parse_args()
    cv2.setNumThreads(1)
    rng = np.random.default_rng(0)
    rows = []
    for size in ((240, 320), (320, 240)):
        base = (background_image(size) * 255).astype(np.uint8)
        images = []
        for _ in range(20):
            mask = np.zeros(size, np.uint8)
            centre = (int(rng.uniform(60, size[1] - 60)), int(rng.uniform(60, size[0] - 60)))
            cv2.ellipse(mask, centre, (int(rng.uniform(20, 50)), int(rng.uniform(15, 30))), rng.uniform(0, 180), 0, 360,
                        1, -1)
            img = base + 25.0 * mask[..., None] + rng.normal(0, 1.5, base.shape)
            images.append(np.clip(img, 0, 255).astype(np.uint8))
        rows.append((f"synthetic presses, {size[0]}x{size[1]}", *_time(ContactArea(base), images, a.images)))
    if a.digit is not None:
        base = cv2.imread(str(a.digit / "median_bg_DERIVED.png"))
        images = [cv2.imread(str(p)) for p in sorted((a.digit / "qt_images").glob("*.png"))]
        rows.append((f"real DIGIT frames, {base.shape[0]}x{base.shape[1]}", *_time(ContactArea(base), images, a.images)))
    print(f"Machine: {machine()}\n")
    print("| ContactArea, one core | median (ms) | p99 (ms) | target |\n|---|---|---|---|")
    for name, med, p99 in rows:
        print(f"| {name} | {med:.2f} | {p99:.2f} | <= 5 |")


if __name__ == "__main__":
    main()
