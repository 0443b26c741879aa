"""Exact vectorised rectangle IoU (tvgd.grasp.rectangle_iou) against the standard rasterised
computation (fill both polygons on a pixel canvas, count shared pixels over union).

Pairs are Cornell-like: rectangles of 20-80 px opening and 10-40 px jaw, with a ground-truth
rectangle placed near each prediction. Prints agreement of the IoU > 0.25 decision and speed.

    python benchmarks/grasp_metric.py [n_pairs]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from _machine import machine
from tvgd.grasp import corners_from_params, grasp_match, rectangle_iou, rectangle_iou_rasterised


def pairs(n, seed=0):
    rng = np.random.default_rng(seed)
    c = rng.uniform(100, 380, (n, 2))
    a = corners_from_params(c, rng.uniform(-1.6, 1.6, n), rng.uniform(20, 80, n), rng.uniform(10, 40, n))
    b = corners_from_params(c + rng.normal(0, 12, (n, 2)), rng.uniform(-1.6, 1.6, n),
                            rng.uniform(20, 80, n), rng.uniform(10, 40, n))
    return a, b


def main(n: int = 20000):
    a, b = pairs(n)
    t0 = time.perf_counter()
    raster = np.array([rectangle_iou_rasterised(x, y) for x, y in zip(a, b)])
    t_raster = time.perf_counter() - t0
    t0 = time.perf_counter()
    exact = rectangle_iou(a, b)
    t_exact = time.perf_counter() - t0
    # the per-image use: 1 prediction against ~5 ground-truth rectangles, called once per image
    gt = b[:5]
    t0 = time.perf_counter()
    for i in range(2000):
        grasp_match(a[i:i + 1], gt)
    t_match = (time.perf_counter() - t0) / 2000
    agree = np.mean((exact > 0.25) == (raster > 0.25))
    print(f"machine: {machine()}; {n} rectangle pairs")
    print("| computation | time per pair (us) | speed-up | IoU>0.25 agreement | max abs IoU diff |")
    print("|---|---|---|---|---|")
    print(f"| rasterised (skimage polygon fill + count) | {t_raster / n * 1e6:.1f} | 1.0x | - | - |")
    print(f"| exact polygon, vectorised (tvgd) | {t_exact / n * 1e6:.2f} | {t_raster / t_exact:.0f}x | "
          f"{agree * 100:.2f}% | {np.abs(exact - raster).max():.3f} |")
    print(f"\ngrasp_match of 1 prediction vs 5 ground truths: {t_match * 1e6:.0f} us per call")
    return t_raster / t_exact, agree


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
