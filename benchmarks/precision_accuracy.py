"""The accuracy guard of bf16 inference: a trained checkpoint's top-1 grasp decisions and forces
under bf16 against fp32, image by image, on a dataset it was not trained on.

    python benchmarks/precision_accuracy.py --ckpt CKPT --data FILE.h5

Targets: IoU accuracy within 1 point of fp32, the force at the top grasp within 0.2 N.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _machine import machine, recorded
from tvgd.datasets import GraspH5Dataset
from tvgd.evaluation import evaluate_prediction
from tvgd.planning import GraspPlanner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--data", required=True, help="a grasp HDF5 file; every un-augmented row is evaluated")
    a = ap.parse_args()
    ds = GraspH5Dataset(a.data)
    rows = [int(r) for r in ds.rows if ds.copy[r] == 0]
    planners = {p: GraspPlanner.from_checkpoint(a.ckpt, precision=p, device="cpu", crop_size=ds.output_size)
                for p in ("32", "bf16")}
    fsr = planners["32"].fsr
    results = {p: [] for p in planners}
    seconds = {p: 0.0 for p in planners}
    for row in rows:
        rgb, depth = ds.file["rgb"][row], ds.file["depth"][row]
        gt = ds.rectangles(row)
        for p, planner in planners.items():
            t0 = time.perf_counter()
            maps = planner.crop_maps(rgb, depth)          # a dataset row is already the input crop
            seconds[p] += time.perf_counter() - t0
            results[p].append(evaluate_prediction(maps, gt, width_scale=planner.width_scale, fsr=fsr))
    same, force_diff = 0, []
    for r32, r16 in zip(results["32"], results["bf16"]):
        g32, g16 = r32["grasp"], r16["grasp"]
        if g32 is not None and g16 is not None:
            same += int(np.hypot(*np.subtract(g32.center, g16.center)) <= 1.0 and r32["iou_ok"] == r16["iou_ok"])
            if g32.force is not None:
                force_diff.append(float(np.abs(np.subtract(g32.force, g16.force)).max()))
        else:
            same += int(g32 is None and g16 is None)

    def accuracy(p, key):
        judged = [r[key] for r in results[p] if r[key] is not None]
        return 100 * np.mean(judged) if judged else float("nan")

    print(f"machine: {machine()}; {a.ckpt} on {a.data}: {len(rows)} images")
    print("\n| precision | IoU accuracy (%) | force accuracy (%) | forward + maps per image (ms) |\n|---|---|---|---|")
    for p in planners:
        print(f"| {p} | {accuracy(p, 'iou_ok'):.1f} | {accuracy(p, 'force_ok'):.1f} | "
              f"{seconds[p] / len(rows) * 1000:.1f} |")
    print(f"\ntop grasp the same (within 1 px, same decision): {100 * same / len(rows):.1f}% of images; "
          f"force at the top grasp, bf16 vs fp32: mean {np.mean(force_diff):.3f} N, max {np.max(force_diff):.3f} N "
          f"({len(force_diff)} images)")


if __name__ == "__main__":
    with recorded("precision_accuracy"):
        main()
