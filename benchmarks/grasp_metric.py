"""Exact vectorised rectangle IoU (tvgd.grasp.rectangle_iou) against the standard rasterised
computation (fill both polygons on a pixel canvas, count shared pixels over union).

Pairs are Cornell-like: rectangles of 20-80 px opening and 10-40 px jaw, with a ground-truth
rectangle placed near each prediction. Prints agreement of the IoU > 0.25 decision and speed.

Then the per-image use, per prediction: one predicted grasp against its image's ground-truth
rectangles (real Cornell layouts from ``--cornell`` when given, else synthetic boxes), as
``grasp_match`` does it against the reference loop of the GG-CNN / GR-ConvNet code (skip a
rectangle whose angle differs by 30 degrees or more, else rasterise both and count).

    python benchmarks/grasp_metric.py [--pairs N] [--cornell PATH]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _machine import machine, recorded
from tvgd.grasp import (GraspRectangles, angle_difference, corners_from_params, grasp_match, rectangle_iou,
                        rectangle_iou_rasterised)


def pairs(n, seed=0):
    rng = np.random.default_rng(seed)
    c = rng.uniform(100, 380, (n, 2))
    a = corners_from_params(c, rng.uniform(-1.6, 1.6, n), rng.uniform(20, 80, n), rng.uniform(10, 40, n))
    b = corners_from_params(c + rng.normal(0, 12, (n, 2)), rng.uniform(-1.6, 1.6, n),
                            rng.uniform(20, 80, n), rng.uniform(10, 40, n))
    return a, b


def layouts(cornell: str | None):
    """Ground-truth rectangle sets of real Cornell images, or of synthetic box scenes."""
    if cornell:
        from tvgd.io import find_cornell_samples, read_cornell_rectangles
        return [read_cornell_rectangles(s.cpos)[0].corners for s in find_cornell_samples(cornell)], "real Cornell"
    from tvgd.datasets import synthetic_box_scene
    rng = np.random.default_rng(1)
    return [synthetic_box_scene(rng)[2].corners for _ in range(20)], "synthetic boxes"


def reference_match(pred, gt) -> bool:
    """The reference repositories' loop: angle first, then the rasterised IoU."""
    p = GraspRectangles(pred[None])
    best = 0.0
    for g in gt:
        if angle_difference(p.angles[0], GraspRectangles(g[None]).angles[0]) >= np.radians(30):
            continue
        best = max(best, rectangle_iou_rasterised(pred, g))
    return best > 0.25


def per_prediction(cornell: str | None, per_image: int = 25):
    sets, what = layouts(cornell)
    rng = np.random.default_rng(2)
    cases = []
    for gt in sets:
        r = GraspRectangles(gt)
        for _ in range(per_image):      # a prediction near one of the labels, as a trained network makes them
            k = rng.integers(len(gt))
            cases.append((corners_from_params(r.centers[k] + rng.normal(0, 6, 2), r.angles[k] + rng.normal(0, 0.3),
                                              r.openings[k] * rng.uniform(0.7, 1.3), r.jaws[k] * rng.uniform(0.7, 1.3)), gt))
    t0 = time.perf_counter()
    ref = [reference_match(p, g) for p, g in cases]
    t_ref = (time.perf_counter() - t0) / len(cases)
    t0 = time.perf_counter()
    ours = [bool(grasp_match(p[None], g)[0]) for p, g in cases]
    t_ours = (time.perf_counter() - t0) / len(cases)
    n_gt = np.mean([len(g) for _, g in cases])
    print(f"\n| per prediction, {what} ({len(cases)} predictions, {n_gt:.1f} labels per image) | "
          f"time (us) | speed-up | decisions agreeing |")
    print("|---|---|---|---|")
    print(f"| reference loop (angle, then rasterised IoU) | {t_ref * 1e6:.0f} | 1.0x | - |")
    print(f"| grasp_match (tvgd) | {t_ours * 1e6:.1f} | {t_ref / t_ours:.1f}x | "
          f"{np.mean(np.array(ref) == np.array(ours)) * 100:.2f}% |")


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
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=20000)
    ap.add_argument("--cornell", default=None, help="a Cornell folder: real label layouts for the per-prediction test")
    args = ap.parse_args()
    with recorded("grasp_metric"):
        main(args.pairs)
        per_prediction(args.cornell)
