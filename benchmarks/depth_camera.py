"""How like a real Kinect's are the simulated depth images? The same statistics measured on real
Cornell depth images (the development half, pcd0100-0109) and on simulated scenes under the
Cornell camera, with each depth model: the rule-based errors (``camera.depth=noise``, the Cornell
preset's structured-light errors) and the simulated stereo camera (``camera.depth=stereo``).

    python benchmarks/depth_camera.py --real ../data/cornell --scenes 20

Statistics, each measured by the same code on every image (metres as stored: Cornell's ranges,
holes inpainted), in the part of the image the grasp crops come from (``CROP``):
- ``step_mm`` by range: the depth quantisation, the median jump between neighbouring pixels of a
  smooth surface among the jumps of 0.3-6 mm (a Kinect reports depth in disparity steps);
- ``noise_mm`` by range: the root mean square of depth minus its 5 x 5 median on smooth surfaces;
- ``toggle``: share of neighbouring smooth-surface pixels one step or more apart (how often the
  noise crosses a step);
- ``edge_px``: share of the image within 2 px of a depth jump of over 1 cm, and ``mixed``: the
  share of those whose depth lies between both sides' (mixed or "flying" pixels);
- ``filled``: share of the image in 9 x 9 windows without one quantisation jump, the trace an
  inpainted hole leaves (on simulated images beside ``holes``, the share really lost before
  inpainting, which says how well ``filled`` finds them).

Writes ``benchmarks/results/depth_camera.json`` and ``docs/figures/depth_camera.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import cv2
import numpy as np
from _machine import machine, record_results, run_main

from tvgd.io.images import read_depth
from tvgd.sim.appearance import AppearanceRandomisation
from tvgd.sim.camera import camera_preset
from tvgd.sim.depth_noise import STRUCTURED_LIGHT
from tvgd.sim.grasp_dataset import SimDatasetSettings, build_scene, make_scene, scene_paths

RANGE_BINS = (0.6, 0.9, 1.1, 1.3, 1.6, 2.2)       # m: the Cornell camera's table and objects
FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"


def neighbour_jumps(depth: np.ndarray) -> np.ndarray:
    """|depth difference| to the right-hand neighbour (m), the last column 0."""
    jumps = np.zeros_like(depth, dtype=np.float64)
    jumps[:, :-1] = np.abs(np.diff(depth.astype(np.float64), axis=1))
    return jumps


# the part of a 640 x 480 Cornell image its grasp crops come from (the objects and the table round them)
CROP = (slice(90, 430), slice(150, 490))


def depth_statistics(depth: np.ndarray, holes: np.ndarray | None = None) -> dict:
    """The statistics of one depth image, measured in ``CROP``."""
    d = depth[CROP].astype(np.float32)
    holes = None if holes is None else holes[CROP]
    jumps = neighbour_jumps(d)
    median = cv2.medianBlur(d, 5).astype(np.float64)
    # a depth edge: a jump of over 1 cm between neighbours (the table's own slope under the oblique
    # camera is 2-3 mm per pixel), and the pixels within 2 px of it
    vertical = np.zeros_like(jumps)
    vertical[:-1] = np.abs(np.diff(d.astype(np.float64), axis=0))
    edge = cv2.dilate((np.maximum(jumps, vertical) > 0.01).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    smooth = ~edge & (d > 0.3)
    quantum = (jumps > 0.0003) & (jumps < 0.006) & smooth
    out = {"step_mm": {}, "noise_mm": {}}
    for lo, hi in zip(RANGE_BINS[:-1], RANGE_BINS[1:]):
        band = (d >= lo) & (d < hi)
        label = f"{lo:.1f}-{hi:.1f} m"
        steps = jumps[quantum & band]
        out["step_mm"][label] = round(float(np.median(steps)) * 1000, 2) if steps.size > 50 else None
        residual = (d - median)[smooth & band]
        out["noise_mm"][label] = round(float(np.sqrt(np.mean(residual ** 2))) * 1000, 2) if residual.size > 200 else None
    out["toggle"] = round(float(quantum.sum() / max(smooth.sum(), 1)), 4)
    lo_side, hi_side = cv2.erode(d, np.ones((5, 5))), cv2.dilate(d, np.ones((5, 5)))
    between = (d > lo_side + 0.25 * (hi_side - lo_side)) & (d < hi_side - 0.25 * (hi_side - lo_side))
    out["edge_px"] = round(float(edge.mean()), 4)
    out["mixed"] = round(float(between[edge].mean()), 4) if edge.any() else None
    stepped = cv2.dilate((quantum | edge).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    out["filled"] = round(float((~stepped & (d > 0.3)).mean()), 4)
    if holes is not None:
        out["holes"] = round(float(holes.mean()), 4)
    return out


def mean_statistics(rows: list[dict]) -> dict:
    """The per-image statistics averaged (the by-range ones bin by bin, over the images that have the bin)."""
    out = {}
    for key in rows[0]:
        if isinstance(rows[0][key], dict):
            out[key] = {b: (round(float(np.mean(v)), 2) if (v := [r[key][b] for r in rows if r[key][b] is not None])
                            else None) for b in rows[0][key]}
        else:
            v = [r[key] for r in rows if r[key] is not None]
            out[key] = round(float(np.mean(v)), 4) if v else None
    return out


def simulated(settings: SimDatasetSettings, n: int) -> tuple[list[dict], np.ndarray]:
    """Statistics of ``n`` simulated scenes' depth images (and the first image), with the true
    hole share of the stereo camera (its depth measured again without inpainting)."""
    rows, first = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            build_scene((tmp, i, dataclasses.asdict(settings)))
            folder, stem, _ = scene_paths(Path(tmp), i)
            path = folder / f"{stem}d.tiff"
            if not path.is_file():           # a scene with no positive grasp writes no image
                continue
            depth = read_depth(path)
            holes = None
            if settings.depth_camera == "stereo":
                holes = _stereo_holes(settings, i)
            rows.append(depth_statistics(depth, holes))
            first = depth if first is None else first
    return rows, first


def _stereo_holes(settings: SimDatasetSettings, index: int) -> np.ndarray:
    """The pixels the stereo camera lost in scene ``index`` (before inpainting), re-rendered with
    the builder's own draws."""
    from tvgd.sim.appearance import jitter_camera, random_appearance
    from tvgd.sim.bench import Bench
    from tvgd.sim.render import process_renderer
    scene, rng = make_scene(settings, index)
    camera = settings.camera
    if settings.appearance.enabled:
        scene = dataclasses.replace(scene, appearance=random_appearance(rng, scene.objects, settings.appearance))
        camera = jitter_camera(rng, camera, settings.appearance)
    bench = Bench(scene, settings.bench_config(camera))
    rgb, depth = process_renderer(camera.image_size).render(bench)
    return settings.stereo.measure(depth, camera.intrinsics[0, 0], rng, rgb) <= 0


def figure(real: np.ndarray, noise: np.ndarray, stereo: np.ndarray, stats: dict, out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    for ax, (title, d) in zip(axes, (("real Cornell (pcd0100)", real), ("simulated: camera.depth=noise", noise),
                                     ("simulated: camera.depth=stereo", stereo))):
        crop = d[120:420, 170:470]
        ax.imshow(crop, cmap="viridis", vmin=np.quantile(crop, 0.02), vmax=np.quantile(crop, 0.98))
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    ax = axes[3]
    for name, style in (("real", "k-o"), ("noise", "b--s"), ("stereo", "r-^")):
        bins = stats[name]["step_mm"]
        x = [np.mean([float(v) for v in b.split(" ")[0].split("-")]) for b in bins]
        ax.plot(x, [bins[b] if bins[b] is not None else np.nan for b in bins], style, label=f"{name}: step")
        noise_bins = stats[name]["noise_mm"]
        ax.plot(x, [noise_bins[b] if noise_bins[b] is not None else np.nan for b in noise_bins], style, alpha=0.4,
                label=f"{name}: noise")
    ax.set_xlabel("range, m")
    ax.set_ylabel("mm")
    ax.set_title("depth step (solid) and noise (faint) against range", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--real", required=True, help="a real Cornell folder (its pcd0100-0109 are used)")
    ap.add_argument("--scenes", type=int, default=20, help="simulated scenes per depth model")
    a = ap.parse_args()
    real_paths = sorted(Path(a.real).rglob("pcd01[0][0-9]d.tiff"))
    if not real_paths:
        raise SystemExit(f"{a.real}: no development images pcd0100d.tiff ... pcd0109d.tiff found")
    real = [read_depth(p) for p in real_paths]
    base = SimDatasetSettings(n_scenes=a.scenes, objects_per_scene=(1, 2), camera=camera_preset("cornell"),
                              appearance=AppearanceRandomisation(enabled=True), long_objects=0.5,
                              label_rule="antipodal", verify_share=0.0)
    noise_rows, noise_first = simulated(dataclasses.replace(base, depth_noise=STRUCTURED_LIGHT), a.scenes)
    stereo_rows, stereo_first = simulated(dataclasses.replace(base, depth_camera="stereo"), a.scenes)
    stats = {"real": mean_statistics([depth_statistics(d) for d in real]), "noise": mean_statistics(noise_rows),
             "stereo": mean_statistics(stereo_rows)}
    png = figure(real[0], noise_first, stereo_first, stats, FIGURES / "depth_camera.png")
    lines = [f"Depth images: real Cornell development half ({len(real)} images) against {a.scenes} simulated "
             f"scenes per depth model (Cornell camera). {machine()}", "",
             "| statistic | real | camera.depth=noise | camera.depth=stereo |", "|---|---|---|---|"]
    for key in ("step_mm", "noise_mm"):
        for b in stats["real"][key]:
            lines.append(f"| {key} {b} | " + " | ".join(str(stats[n][key][b]) for n in ("real", "noise", "stereo")) + " |")
    for key in ("toggle", "edge_px", "mixed", "filled", "holes"):
        lines.append(f"| {key} | " + " | ".join(str(stats[n].get(key, "")) for n in ("real", "noise", "stereo")) + " |")
    table = "\n".join(lines)
    print(table)
    print(f"figure: {png}")
    print("results:", record_results("depth_camera", {"table1": table}))


if __name__ == "__main__":
    run_main(main)
