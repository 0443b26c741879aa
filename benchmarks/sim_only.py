"""Grasp detection learnt from simulated data alone, tested on real images: the recipe built for
it (stereo depth, procedural textures and objects, cheap antipodal labels at scale), the
ablation of each of those factors, and fine-tuning on a few real images against the same steps
from scratch.

    python benchmarks/sim_only.py --real ../data/cornell --jacquard ../data/jacquard
    python benchmarks/sim_only.py --real DIR --sections recipe --scenes 3000 --steps 2400 --seeds 0 1

The real Cornell images are split by sorted name: the first half is for development (every
choice here was made on it and on the simulated data: pcd0100-0109 of the 20 sample images),
the second half is reported only (pcd0110-0119); the Jacquard object is reported only. Each
checkpoint (the last, with the weights' moving average) is tested on every un-augmented image,
the network once and with its maps averaged over four quarter turns of each crop.

Sections (each prints a Markdown table; all go to WORK/results.md and benchmarks/results/NAME.json):
- recipe: ``--scenes`` simulated scenes of the ``full`` variant, GG-CNN on depth (height above
  the table, each crop in units of its tallest object) for ``--steps`` steps in fp32, for each
  seed; the wall time of simulating, building and training.
- ablation: the same at ``--ablation-scenes`` scenes and ``--ablation-steps`` steps for each
  variant, each leaving out one factor: the stereo camera (``noise_depth``: the rule-based
  Kinect errors instead), the procedural textures and border clutter (``builtin_looks``), the
  procedural objects (``primitives``); and the full variant at ``--scenes`` scenes for the scene
  count (same steps).
- finetune: the recipe's first seed fine-tuned ``--finetune-steps`` steps on the first 0, 5 and
  10 development images, against the same steps from scratch, on the report half.
- longer: each seed's recipe run continued to ``--longer-steps`` (resumed from its last
  checkpoint: the same run, trained longer), tested the same way; nothing is chosen from it.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import time
from pathlib import Path

import numpy as np
from _machine import machine, record_results
from sim_to_real import Results, cornell_halves, h5, iou_accuracy, sim_images, subset, table, train_run

from tvgd.io.atomic import write_text_atomic
from tvgd.sim.appearance import AppearanceRandomisation
from tvgd.sim.camera import camera_preset
from tvgd.sim.depth_noise import STRUCTURED_LIGHT
from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset

SIZE = 300                                       # GG-CNN's Cornell crop
# the network's settings of every run here: the height input normalised per crop, fp32 (on a
# bf16 CPU, bf16-mixed trained GG-CNN to far lower real accuracy), the weights' moving average
NET = ("model.net.depth_norm=peak", "trainer.precision=32-true")
FULL_LOOKS = AppearanceRandomisation(enabled=True, procedural_textures=0.7, border_distractors=(0, 3))


def sim_only_settings(n_scenes: int, variant: str = "full") -> SimDatasetSettings:
    """The recipe's simulated data (``full``) or an ablation variant of it. Cornell's camera,
    measured by the simulated stereo camera; tables, floors and walls of wood, paper, cloth and
    cardboard, clutter at the border; of the objects 40% long and low, 60% of the others
    procedural shapes, the rest primitives; labels by the antipodal rule (10% executed on the
    bench), 12 candidates per object, the rectangles 5.5 cm across as Cornell's labellers draw."""
    # depth_noise is camera=cornell's (the stereo camera does not use it; the command line's settings say it)
    full = SimDatasetSettings(n_scenes=n_scenes, objects_per_scene=(1, 2), camera=camera_preset("cornell"),
                              depth_noise=STRUCTURED_LIGHT, depth_camera="stereo", appearance=FULL_LOOKS, long_objects=0.4, procedural_objects=0.6,
                              label_rule="antipodal", verify_share=0.1, candidates_per_object=12, label_jaw=0.055)
    changes = {"full": {}, "noise_depth": {"depth_camera": "noise"},
               "builtin_looks": {"appearance": AppearanceRandomisation(enabled=True)},
               "primitives": {"procedural_objects": 0.0}}
    if variant not in changes:
        raise SystemExit(f"unknown variant {variant!r}; the variants are {sorted(changes)}")
    return dataclasses.replace(full, **changes[variant])


VARIANTS = ("full", "noise_depth", "builtin_looks", "primitives")


def mean_row(rows: list[dict], **labels) -> dict:
    """The seeds' mean ± sample standard deviation of every accuracy column of ``rows``."""
    keys = [k for k in rows[0] if k.startswith(("cornell", "jacquard"))]
    return {**labels, "seed": "mean ± std",
            **{k: f"{np.mean([r[k] for r in rows]):.1f} ± {np.std([r[k] for r in rows], ddof=1):.1f}" for k in keys}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real", required=True, help="a real Cornell folder (e.g. the 20 sample images of folder 01)")
    ap.add_argument("--jacquard", help="a real Jacquard folder, reported too")
    ap.add_argument("--work", default="data/sim_only")
    ap.add_argument("--sections", nargs="+", default=["recipe", "ablation", "finetune"],
                    choices=["recipe", "ablation", "finetune", "longer"])
    ap.add_argument("--scenes", type=int, default=3000)
    ap.add_argument("--steps", type=int, default=2400, help="training steps (batch 8) of the recipe")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--ablation-scenes", type=int, default=600)
    ap.add_argument("--ablation-steps", type=int, default=600)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--finetune-steps", type=int, default=300)
    ap.add_argument("--finetune-images", type=int, nargs="+", default=[0, 5, 10])
    ap.add_argument("--longer-steps", type=int, default=4000)
    ap.add_argument("--workers", type=int, help="simulation processes (default: all cores)")
    ap.add_argument("--results-name", default="sim_only")
    a = ap.parse_args()
    work = Path(a.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("MUJOCO_GL", "egl")
    results = Results(work)
    real = Path(a.real)
    dev_stems, report_stems = cornell_halves(real)
    dev_root, report_root = subset(real, dev_stems, work / "real_dev"), subset(real, report_stems, work / "real_report")
    tests = {"cornell_dev": h5(dev_root, work / "real_dev.h5", SIZE, depth_input="height"),
             "cornell_report": h5(report_root, work / "real_report.h5", SIZE, depth_input="height")}
    if a.jacquard:
        tests["jacquard"] = h5(Path(a.jacquard), work / "real_jacquard.h5", SIZE, "jacquard", 1024.0, depth_input="height")

    @functools.cache
    def sim_data(variant: str, n: int) -> tuple[Path, float, float]:
        """The HDF5 of the first ``n`` scenes of ``variant`` (its folder grows with larger
        counts), and the seconds simulating and building took (the first time they ran)."""
        root = work / "sim" / variant
        t0 = time.perf_counter()
        build_sim_grasp_dataset(root, sim_only_settings(n, variant), workers=a.workers, progress=False)
        simulate_s = results.get(f"time/{variant}/simulate/{n}", lambda: time.perf_counter() - t0)
        t0 = time.perf_counter()
        data = h5(subset(root, sim_images(root, n), work / "subsets" / f"{variant}_{n}"),
                  work / f"{variant}_{n}_{SIZE}_height.h5", SIZE, depth_input="height")
        return data, simulate_s, results.get(f"time/{variant}/build/{n}", lambda: time.perf_counter() - t0)

    def checkpoint(variant: str, n: int, steps: int, seed: int) -> tuple[str, float]:
        ckpt = train_run(work, f"{variant}_{n}_{steps}_s{seed}", "ggcnn", sim_data(variant, n)[0], steps, seed=seed,
                         ema=True, extra=NET)
        return ckpt, float((Path(ckpt).parents[1] / "done").read_text().split()[0])

    def tested(ckpt: str) -> dict:
        row = {}
        for name, data in tests.items():
            row[name] = iou_accuracy(ckpt, data)[0]
            row[f"{name}_rot4"] = iou_accuracy(ckpt, data, rotations=4)[0]
        return row

    def sim_row(variant: str, n: int, steps: int, seed: int) -> dict:
        def run():
            ckpt, seconds = checkpoint(variant, n, steps, seed)
            _, simulate_s, build_s = sim_data(variant, n)
            return {"variant": variant, "scenes": n, "steps": steps, "seed": seed,
                    "simulate_s": round(simulate_s), "build_s": round(build_s), "train_s": round(seconds), **tested(ckpt)}
        return results.get(f"row/{variant}/{n}/{steps}/s{seed}", run)

    def recipe() -> str:
        rows = [sim_row("full", a.scenes, a.steps, seed) for seed in a.seeds]
        if len(rows) > 1:
            rows.append(mean_row(rows, variant="full", scenes=a.scenes, steps=a.steps))
        return table(f"Simulated data only: {a.scenes} scenes, GG-CNN {a.steps} steps (fp32, weight averaging, last "
                     "checkpoint); IoU accuracy (%) on real images, once and with quarter turns (_rot4)", rows, "variant")

    def ablation() -> str:
        rows = [sim_row(v, a.ablation_scenes, a.ablation_steps, a.seeds[0]) for v in a.variants]
        if a.scenes != a.ablation_scenes:
            rows.append(sim_row("full", a.scenes, a.ablation_steps, a.seeds[0]))
        return table(f"Ablation: each variant leaves one factor out of the full recipe ({a.ablation_scenes} scenes, "
                     f"{a.ablation_steps} steps, seed {a.seeds[0]}; the last row: the full variant at {a.scenes} scenes); "
                     "IoU accuracy (%) on real images", rows, "variant")

    def finetune() -> str:
        pre = checkpoint("full", a.scenes, a.steps, a.seeds[0])[0]
        report = {"cornell_report": tests["cornell_report"]}
        rows = []
        for k in a.finetune_images:
            for start in ("scratch", "simulation"):
                if k == 0 and start == "scratch":
                    continue                  # an untrained network: nothing to measure
                def run(k=k, start=start):
                    ckpt = pre if k == 0 else train_run(
                        work, f"finetune_{k}real_{start}_{a.finetune_steps}_s{a.seeds[0]}", "ggcnn",
                        h5(subset(real, dev_stems[:k], work / f"real_dev_first{k}"), work / f"real_dev_first{k}.h5", SIZE,
                           depth_input="height"),
                        a.finetune_steps, init_from=pre if start == "simulation" else None, seed=a.seeds[0],
                        val_fraction=0.0, extra=NET)
                    return {"real_images": k, "start": start, **{f"{n}{s}": v for n, data in report.items()
                                                               for s, v in (("", iou_accuracy(ckpt, data)[0]),
                                                                            ("_rot4", iou_accuracy(ckpt, data, rotations=4)[0]))}}
                rows.append(results.get(f"finetune/{k}/{start}/{a.finetune_steps}/s{a.seeds[0]}", run))
        return table(f"Fine-tuning on the first k development images for {a.finetune_steps} steps, from scratch or from "
                     f"the simulated recipe ({a.scenes} scenes, {a.steps} steps); IoU accuracy (%) on the "
                     f"{len(report_stems)} report images", rows, "real_images")

    def longer() -> str:
        rows = []
        for seed in a.seeds:
            rows.append(sim_row("full", a.scenes, a.steps, seed))

            def run(seed=seed):
                recipe_ckpt = checkpoint("full", a.scenes, a.steps, seed)[0]
                ckpt = train_run(work, f"full_{a.scenes}_{a.longer_steps}_resumed_s{seed}", "ggcnn",
                                 sim_data("full", a.scenes)[0], a.longer_steps, seed=seed, ema=True,
                                 extra=NET + (f"ckpt_path={recipe_ckpt}",))
                return {"variant": "full", "scenes": a.scenes, "steps": a.longer_steps, "seed": seed,
                        "train_s": round(float((Path(ckpt).parents[1] / "done").read_text().split()[0])), **tested(ckpt)}
            rows.append(results.get(f"row/full/{a.scenes}/{a.longer_steps}/resumed/s{seed}", run))
        if len(a.seeds) > 1:
            for steps in (a.steps, a.longer_steps):
                rows.append(mean_row([r for r in rows if r["steps"] == steps], variant="full", scenes=a.scenes,
                                     steps=steps))
        return table(f"Training longer: each seed's recipe run ({a.scenes} scenes) continued from step {a.steps} to "
                     f"{a.longer_steps} (train_s: the added steps); IoU accuracy (%) on real images", rows, "steps")

    made = {}
    for name in a.sections:
        made[name] = {"recipe": recipe, "ablation": ablation, "finetune": finetune, "longer": longer}[name]()
        print(made[name], flush=True)
    text = "\n".join([f"machine: {machine()}\n", *made.values()])
    write_text_atomic(work / "results.md", text)
    print(text)
    print("results:", record_results(a.results_name, made))


if __name__ == "__main__":
    main()
