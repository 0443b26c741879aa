"""The contact area of optical tactile images: its size against labels and the bench, and its speed.

    python benchmarks/tactile.py [--images 300] [--digit FOLDER] [--calibrate] [--figure PNG] [--bench]
                                 [--out RESULTS.json]

Sections (each prints a Markdown table; ``--out`` also writes them as JSON):

- speed: ``ContactArea`` on one 240 x 320 image, one core, on synthetic presses (and the real
  DIGIT frames with ``--digit``), for the region ellipse and the ring boundary. Target: <= 5 ms.
- ``--digit FOLDER`` (labelled presses, see ``tvgd.io.digit_presses``): per press, the IoU of
  the ellipse with the labelled circle, the area ratio and the confidence, for the region
  ellipse and the ring boundary; summaries over presses 1-3 (calibration), 4-5 (report) and all.
- ``--calibrate`` (with ``--digit``): the grid of ``ring_fall`` x ``ring_sigma`` scored on
  presses 1-3 only (mean IoU), and the setting it chooses.
- ``--figure PNG`` (with ``--digit``): each press with the labelled circle (green), the region
  ellipse (blue) and the ring boundary (red).
- ``--bench``: spheres, a box and a cylinder pressed into the bench's pads (5 N, 32 x 24 taxels,
  grasped at the object's middle): the ellipse's area against the pad's true contact area (taxels
  with pressure), with the grasp-height dataset's ``ContactArea`` settings.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import cv2
import numpy as np
from _machine import machine, recorded, run_main

from tvgd.tactile import ContactArea
from tvgd.tactile.optical import background_image
from tvgd.io.digit_presses import LabelledPresses, load_labelled_presses
from tvgd.tactile.contact import area_ratio, iou_with_circle

CALIBRATION, REPORT = slice(0, 3), slice(3, 5)      # presses 1-3 choose, 4-5 only report
METHODS = {"region": {"boundary": "region"}, "ring": {}}


def _time(area, images, repeat: int) -> tuple[float, float]:
    times = []
    for k in range(repeat):
        img = images[k % len(images)]
        t0 = time.perf_counter()
        area(img)
        times.append(time.perf_counter() - t0)
    ms = np.asarray(times) * 1000
    return float(np.median(ms)), float(np.percentile(ms, 99))


def speed(a, presses) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    sets = []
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
        sets.append((f"synthetic presses, {size[0]}x{size[1]}", base, images))
    if presses is not None:
        sets.append((f"real DIGIT frames, {presses.base.shape[0]}x{presses.base.shape[1]}", presses.base,
                     presses.images))
    for (name, base, images), (method, kw) in itertools.product(sets, METHODS.items()):
        med, p99 = _time(ContactArea(base, **kw), images, a.images)
        rows.append({"images": name, "method": method, "median_ms": med, "p99_ms": p99})
    print("| ContactArea, one core | method | median (ms) | p99 (ms) | target |\n|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['images']} | {r['method']} | {r['median_ms']:.2f} | {r['p99_ms']:.2f} | <= 5 |")
    return rows


def _scores(presses, **kw) -> list[dict]:
    area = ContactArea(presses.base, **kw)
    out = []
    for name, img, circle in zip(presses.names, presses.images, presses.circles):
        e = area(img)
        out.append({"press": name, "found": e is not None, "iou": iou_with_circle(e, circle, img.shape),
                    "area_ratio": area_ratio(e, circle), "confidence": None if e is None else e.confidence})
    return out


def _summary(rows) -> dict:
    iou = [r["iou"] for r in rows]
    within = [0.8 <= r["area_ratio"] <= 1.25 for r in rows]
    return {"median_iou": float(np.median(iou)), "area_ratio_within_0.8_1.25": float(np.mean(within)),
            "found": int(sum(r["found"] for r in rows)), "n": len(rows)}


def labelled(presses) -> dict:
    result = {}
    print("\n| press | " + " | ".join(f"{m}: IoU | area ratio | confidence" for m in METHODS) + " |")
    print("|---|" + "---|---|---|" * len(METHODS))
    per = {m: _scores(presses, **kw) for m, kw in METHODS.items()}
    for i, name in enumerate(presses.names):
        cells = [f"{per[m][i]['iou']:.2f} | {per[m][i]['area_ratio']:.2f} | "
                 + ("–" if m == "region" else f"{per[m][i]['confidence']:.2f}")
                 for m in METHODS]
        print(f"| {i + 1} ({name}) | " + " | ".join(cells) + " |")
    print("\n| presses | method | median IoU | area ratio in 0.8-1.25 | found |\n|---|---|---|---|---|")
    for label, part in (("1-3 (calibration)", CALIBRATION), ("4-5 (report)", REPORT), ("all 5", slice(None))):
        for m in METHODS:
            s = _summary(per[m][part])
            result.setdefault(label, {})[m] = s
            print(f"| {label} | {m} | {s['median_iou']:.2f} | {100 * s['area_ratio_within_0.8_1.25']:.0f}% | "
                  f"{s['found']}/{s['n']} |")
    result["per_press"] = per
    # the headline on presses that chose nothing, with a no-contact image that did not see them
    # either: the per-pixel median of the calibration presses (the folder's derived base is the
    # median of all five, report presses included)
    own = LabelledPresses(np.median(np.stack(presses.images[CALIBRATION]), axis=0).astype(np.uint8),
                          presses.images, presses.names, presses.circles)
    print("\n| presses (base: median of presses 1-3) | method | median IoU | area ratio in 0.8-1.25 | found |")
    print("|---|---|---|---|---|")
    for m, kw in METHODS.items():
        s = _summary(_scores(own, **kw)[REPORT])
        result.setdefault("4-5 (report), base from 1-3", {})[m] = s
        print(f"| 4-5 (report) | {m} | {s['median_iou']:.2f} | {100 * s['area_ratio_within_0.8_1.25']:.0f}% | "
              f"{s['found']}/{s['n']} |")
    return result


def calibrate(presses) -> dict:
    """The grid scored on presses 1-3 only; the best mean IoU is chosen."""
    calib = load_subset(presses, CALIBRATION)
    rows = []
    for fall, sigma in itertools.product((0.7, 0.75, 0.8, 0.85, 0.9, 0.95), (0.5, 1.0, 2.0)):
        scores = _scores(calib, ring_fall=fall, ring_sigma=sigma)
        rows.append({"ring_fall": fall, "ring_sigma": sigma, "mean_iou_1_3": float(np.mean([s["iou"] for s in scores])),
                     "mean_abs_log_area_ratio_1_3": float(np.mean([abs(np.log(max(s["area_ratio"], 1e-6)))
                                                                   for s in scores]))})
    best = max(rows, key=lambda r: (round(r["mean_iou_1_3"], 3), -r["mean_abs_log_area_ratio_1_3"]))
    print("\n| ring_fall | ring_sigma | mean IoU, presses 1-3 | mean abs log area ratio, 1-3 |\n|---|---|---|---|")
    for r in rows:
        mark = " **chosen**" if r is best else ""
        print(f"| {r['ring_fall']} | {r['ring_sigma']} | {r['mean_iou_1_3']:.3f}{mark} | "
              f"{r['mean_abs_log_area_ratio_1_3']:.3f} |")
    return {"grid": rows, "chosen": best}


def load_subset(presses, part: slice):
    from tvgd.io.digit_presses import LabelledPresses
    return LabelledPresses(presses.base, presses.images[part], presses.names[part], presses.circles[part])


def figure(presses, out_png: Path) -> Path:
    """Each press cropped around its label, with the circle and both ellipses drawn over it."""
    from tvgd.io.figures import save_figure
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Ellipse as EllipsePatch

    found = {m: [ContactArea(presses.base, **kw)(img) for img in presses.images] for m, kw in METHODS.items()}
    n = len(presses.images)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 3.0))
    for i, ax in enumerate(np.atleast_1d(axes)):
        x, y, r = presses.circles[i]
        ax.imshow(presses.images[i][..., ::-1])
        ax.add_patch(Circle((x, y), r, fill=False, color="lime", lw=1.2, label="labelled circle"))
        for (m, colour) in zip(METHODS, ("deepskyblue", "red")):
            e = found[m][i]
            if e is not None:
                ax.add_patch(EllipsePatch(e.center, 2 * e.axes[0], 2 * e.axes[1], angle=float(np.degrees(e.angle)),
                                          fill=False, color=colour, lw=1.2, label=m))
        e = found["ring"][i]
        iou = iou_with_circle(e, presses.circles[i], presses.images[i].shape)
        ax.set_xlim(x - 2.2 * r, x + 2.2 * r)
        ax.set_ylim(y + 2.2 * r, y - 2.2 * r)
        ax.set_title(f"{i + 1} ({'calibration' if i < 3 else 'report'}): ring IoU {iou:.2f}, "
                     f"area x{area_ratio(e, presses.circles[i]):.2f}", fontsize=7)
        ax.axis("off")
    handles, names = np.atleast_1d(axes)[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return save_figure(fig, out_png)


def bench_presses() -> list[dict]:
    """Objects pressed into the bench's pads: the ring ellipse's area against the true contact."""
    from tvgd.sim.bench import Bench, BenchConfig, GripperConfig, PlacedObject, Scene
    from tvgd.sim.episodes import WorldGrasp, run_grasp
    from tvgd.sim.objects import SimObject
    size, grid = (240, 320), (32, 24)
    cases = [("sphere r 3 cm", SimObject("sphere", (0.03,), 0.1, 0.8), 0.0),
             ("sphere r 2 cm", SimObject("sphere", (0.02,), 0.1, 0.8), 0.0),
             ("box, grasped across its diagonal (edge)", SimObject("box", (0.02, 0.02, 0.03), 0.1, 0.8), np.pi / 4),
             ("cylinder side (standing, r 2.5 cm)", SimObject("cylinder", (0.025, 0.03), 0.1, 0.8), 0.0)]
    base = (background_image(size) * 255).astype(np.uint8)
    rows = []
    for name, obj, yaw in cases:
        bench = Bench(Scene((PlacedObject(obj, (0.0, 0.0)),)), BenchConfig(gripper=GripperConfig(pad_grid=grid)))
        centre = obj.size[0] if obj.shape == "sphere" else obj.size[-1]      # the pads at the object's middle
        rec = run_grasp(bench, WorldGrasp(0.0, 0.0, centre, yaw, 0.08), force=5.0, object_index=0, record=False)
        pressure = rec.grip_pressure
        images = bench.optical_images(size, pressure=pressure)
        pixel = size[0] * size[1] / (grid[0] * grid[1])
        for m, kw in METHODS.items():
            area = ContactArea(base, relative=0.15, **kw)      # the grasp-height dataset's settings
            ratios = []
            for pad in range(2):
                true = float((pressure[pad] > 0.02 * pressure[pad].max()).sum() * pixel)
                e = area(images[pad])
                ratios.append(0.0 if e is None else e.area / true)
            rows.append({"object": name, "method": m, "outcome": rec.outcome, "area_over_true": ratios,
                         "true_contact_px": true})
    print("\n| pressed into the bench's pads (5 N) | method | true contact (px) | ellipse / true, left / right pad |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['object']} | {r['method']} | {r['true_contact_px']:.0f} | "
              f"{r['area_over_true'][0]:.2f} / {r['area_over_true'][1]:.2f} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", type=int, default=300)
    ap.add_argument("--digit", type=Path, help="folder of labelled DIGIT presses")
    ap.add_argument("--calibrate", action="store_true")
    ap.add_argument("--figure", type=Path)
    ap.add_argument("--bench", action="store_true")
    ap.add_argument("--out", type=Path, help="write every table as JSON here")
    a = ap.parse_args()
    if (a.calibrate or a.figure) and a.digit is None:
        ap.error("--calibrate and --figure need --digit FOLDER")
    cv2.setNumThreads(1)
    presses = load_labelled_presses(a.digit) if a.digit is not None else None
    print(f"Machine: {machine()}\n")
    results = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "speed": speed(a, presses)}
    if presses is not None:
        results["labelled"] = labelled(presses)
    if a.calibrate:
        results["calibration"] = calibrate(presses)
    if a.figure:
        print(f"\nfigure: {figure(presses, a.figure)}")
    if a.bench:
        results["bench"] = bench_presses()
    if a.out:
        from tvgd.io.atomic import write_text_atomic
        write_text_atomic(a.out, json.dumps(results, indent=1))
        print(f"results: {a.out}")


if __name__ == "__main__":
    with recorded("tactile"):
        run_main(main)
