"""Does simulated data teach grasping on real images? Train on the bench's simulated data only,
test on real Cornell (and Jacquard) images.

    python benchmarks/sim_to_real.py --real ../data/cornell --jacquard ../data/jacquard
    python benchmarks/sim_to_real.py --real DIR --sections scaling --scenes 200 1000 5000 --steps 3000

The real Cornell images are split in two halves, by sorted name: the first half is for
development (look at it, tune on it, choose on it: pcd0100-0109 of the 20 sample images), the
second is reported only (pcd0110-0119). Every table gives the two halves in their own columns,
``cornell_dev`` and ``cornell_report``; only ``cornell_report`` is a held-out figure.

Sections (each prints a Markdown table; all of them are written to WORK/results.md and .json):
- ablation: GG-CNN (depth) trained on ``--ablation-scenes`` simulated scenes of each data variant
  (``--variants``),
  each leaving out one factor of realism (the Cornell camera, the structured-light depth model,
  mesh objects, randomised looks, Cornell-wide openings), plus the plain bench data; IoU accuracy
  on both halves of the real images.
- scaling: GG-CNN and GR-ConvNet (RGB-D) on the full variant at each ``--scenes`` count.
- finetune: GG-CNN fine-tuned on the first 0, 5 and 10 development images, from scratch and from
  the recipe's simulated pre-training (the same steps and seeds), tested on the report half.
- curve: real accuracy on the development half after every epoch of the recipe's training (first
  seed), with and without the weights' moving average, and how much it varies over the last
  third of the epochs (a PNG beside the results).
- recipe: the CPU recipe of the README (primitives with a Cornell camera, structured-light depth
  and random looks, ``--recipe-scenes`` scenes, GG-CNN on depth for ``--recipe-steps`` steps with
  the weights' moving average; the README's recipe is ``--depth-inputs height --depth-norm peak``),
  for each ``--recipe-variants`` (the recipe's data, or the same
  without its long objects, its Cornell-wide label jaw, or both: an ablation), ``--depth-inputs``
  (range, height above the table) and ``--seeds``; the last checkpoint on both halves, with the
  mean and standard deviation over seeds and the wall time of each step. ``--net-inputs rgbd``
  trains the GG-CNNs on colour and depth; ``--test-time-rotations 4`` tests the recipe's and the
  fine-tuned checkpoints with their maps averaged over quarter turns of each crop (the same
  checkpoints: no training run repeats).

Every step is kept in ``--work`` (simulated folders, HDF5 files, runs, results), so an interrupted
benchmark resumes where it stopped, and a finished step is not repeated. Training runs in bf16
where the CPU has bf16 units (``trainer.precision=auto``); the last checkpoint of each run is
tested, and the one that did best on the simulated validation images (no real image is used to
choose). Targets: simulated-only >= 50% IoU accuracy on real Cornell images; simulated
pre-training + real images clearly better than the real images alone. For the CPU recipe, on
the report half (mean of 3 seeds, last checkpoint): >= 30% from simulation alone, and
pre-training + 10 real images >= 15 points above the same 10 images from scratch.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import time
from pathlib import Path

import numpy as np
from _machine import machine, record_results

from tvgd.datasets import BuildSettings, GraspH5Dataset, build_grasp_dataset
from tvgd.evaluation import evaluate_prediction
from tvgd.io.atomic import write_text_atomic
from tvgd.planning import GraspPlanner
from tvgd.sim.appearance import AppearanceRandomisation
from tvgd.sim.bench import CameraConfig, camera_preset
from tvgd.sim.depth_noise import STRUCTURED_LIGHT, DepthNoise
from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset, scene_paths

CONF = Path(__file__).resolve().parents[1] / "conf"
MODELS = {"ggcnn": 300, "grconvnet": 224}          # network -> input size (the papers' Cornell crops)
HELDOUT_SEED = 1000                                 # the recipe's held-out simulated scenes (training: seed 0)


def variants(mesh_library: str, n_scenes: int) -> dict[str, SimDatasetSettings]:
    """The full variant and one variant per factor left out (same seed: the same object sets)."""
    full = SimDatasetSettings(n_scenes=n_scenes, objects_per_scene=(1, 2), camera=camera_preset("cornell"),
                              depth_noise=STRUCTURED_LIGHT, appearance=AppearanceRandomisation(enabled=True),
                              mesh_library=mesh_library, mesh_objects=0.5)
    return {"full": full,
            "no_cornell_camera": dataclasses.replace(full, camera=CameraConfig()),
            "no_depth_model": dataclasses.replace(full, depth_noise=DepthNoise()),
            "no_meshes": dataclasses.replace(full, mesh_library=None, mesh_objects=0.0),
            "no_random_looks": dataclasses.replace(full, appearance=AppearanceRandomisation()),
            "narrow_openings": dataclasses.replace(full, opening_beyond_object=(0.01, 0.01)),
            # the bench's data before these factors: its own camera and depth, flat looks, primitives
            "plain_bench": SimDatasetSettings(n_scenes=n_scenes, objects_per_scene=(1, 2),
                                              opening_beyond_object=(0.01, 0.01))}


# the recipe's data (cornell_like) and the ablation's variants: what each leaves out of it
RECIPE_VARIANTS = {"cornell_like": {}, "pad_jaw": {"label_jaw": None}, "no_long_objects": {"long_objects": 0.0},
                   "compact": {"long_objects": 0.0, "label_jaw": None}, "all_long": {"long_objects": 1.0},
                   "narrow_side": {"label_positives": "narrow_side"},
                   # the ablation of the recipe's own factors: random looks (lights, textures,
                   # distractors, camera pose jitter) and the structured-light depth model
                   "no_random_looks": {"appearance": AppearanceRandomisation()},
                   # and the two of the looks a depth-only network sees, each left out alone
                   "no_distractors": {"appearance": AppearanceRandomisation(enabled=True, distractors=(0, 0))},
                   "no_camera_jitter": {"appearance": AppearanceRandomisation(
                       enabled=True, tilt_jitter=0.0, azimuth_jitter=0.0, roll_jitter=0.0, height_jitter=0.0,
                       target_jitter=0.0)},
                   "no_depth_model": {"depth_noise": DepthNoise()},
                   # and with mesh objects added (half the objects from the mesh library, given at run time)
                   "with_meshes": {"mesh_objects": 0.5}}


def needs_meshes(variant: str) -> bool:
    return RECIPE_VARIANTS[variant].get("mesh_objects", 0) > 0


def recipe_settings(n_scenes: int, variant: str = "cornell_like", mesh_library: str | None = None) -> SimDatasetSettings:
    """The README's CPU recipe (``cornell_like``): primitives (no extra install) with the Cornell
    camera, its depth model and random looks, half the objects long and low and the rectangles
    drawn 5.5 cm across, as Cornell's are (both measured on the development half: the median
    label is 4.6 cm across at the crop's range, the pads' 2 cm footprint 1.6 cm). The other
    variants leave one of the two out; ``compact`` leaves out both (the recipe before them);
    ``all_long`` makes every object long and low; ``narrow_side`` draws only the holds across each
    object's narrow side, one way per object as Cornell's labellers do (``SimDatasetSettings.label_positives``);
    ``no_random_looks`` and ``no_depth_model`` leave out the random looks and the structured-light
    depth model (ideal depth with the bench's plain noise), ``no_distractors`` and
    ``no_camera_jitter`` the two parts of the looks that show in depth, each alone;
    ``with_meshes`` makes half the objects meshes of ``mesh_library``."""
    cornell_like = SimDatasetSettings(n_scenes=n_scenes, objects_per_scene=(1, 2), camera=camera_preset("cornell"),
                                      depth_noise=STRUCTURED_LIGHT, appearance=AppearanceRandomisation(enabled=True),
                                      long_objects=0.5, label_jaw=0.055)
    changes = RECIPE_VARIANTS[variant]
    if needs_meshes(variant):
        if mesh_library is None:
            raise SystemExit(f"recipe variant {variant!r} needs a mesh library: --mesh-library, or the assets extra")
        changes = {**changes, "mesh_library": mesh_library}
    return dataclasses.replace(cornell_like, **changes)


def cornell_halves(real: Path) -> tuple[list[str], list[str]]:
    """The real Cornell images of ``real`` split by sorted name: the first half for development
    (every choice is made on it), the second reported only (pcd0100-0109 and pcd0110-0119 of the
    20 sample images)."""
    stems = sorted(p.name[:-len("cpos.txt")] for p in Path(real).rglob("pcd*cpos.txt"))
    if len(stems) < 2:
        raise SystemExit(f"{real}: fewer than 2 Cornell images (pcdXXXXcpos.txt)")
    return stems[:len(stems) // 2], stems[len(stems) // 2:]


def subset(root: Path, images: list[str], out: Path) -> Path:
    """A Cornell folder of some of ``root``'s images (symbolic links), e.g. the first N scenes."""
    if out.is_dir():
        return out
    tmp = out.with_name(out.name + ".tmp")
    for stem in images:
        for f in sorted(root.rglob(f"{stem}*")):
            target = tmp / f.relative_to(root)
            target.parent.mkdir(parents=True, exist_ok=True)
            if not target.exists():
                target.symlink_to(f.resolve())
    ids = root / "object_ids.txt"
    if ids.is_file():
        keep = {s[3:] for s in images}
        (tmp / "object_ids.txt").write_text("".join(line + "\n" for line in ids.read_text().split("\n")
                                                    if line.split(" ")[0] in keep))
    tmp.rename(out)
    return out


def sim_images(root: Path, n: int) -> list[str]:
    """Stems of the first ``n`` scenes that have an image (a scene with no positive has none)."""
    stems = []
    for i in range(n):
        folder, stem, _ = scene_paths(root, i)
        if (folder / f"{stem}r.png").is_file():
            stems.append(stem)
    return stems


def h5(root: Path, out: Path, size: int, source: str = "cornell", crop: float | None = None,
       depth_input: str = "range") -> Path:
    if not out.is_file():
        build_grasp_dataset(root, out, BuildSettings(source=source, output_size=size, crop_size=crop,
                                                     depth_input=depth_input), progress=False)
    return out


def train_run(work: Path, name: str, model: str, data: Path, steps: int, init_from: str | None = None,
              val_fraction: float = 0.1, seed: int = 0, ema: bool = False, every_epoch: bool = False,
              extra: tuple = ()) -> str:
    """Train ``model`` on ``data`` for ``steps`` (or reuse the run); the last checkpoint.
    ``every_epoch`` also keeps a checkpoint of every epoch (RUN/checkpoints/everyNNN.ckpt)."""
    from hydra import compose, initialize_config_dir

    from tvgd.pipelines.train import train
    run = work / "runs" / name
    ckpt = run / "checkpoints" / "last.ckpt"
    if (run / "done").is_file():
        return str(ckpt)
    overrides = [f"+experiment={model}", f"data.path={data}", f"paths.output_dir={run}", f"trainer.max_steps={steps}",
                 "trainer.max_epochs=-1", "trainer.enable_progress_bar=false", "test=false",
                 "data.test_fraction=0.0", f"data.val_fraction={val_fraction}", "trainer.log_every_n_steps=20"]
    overrides += list(extra)
    if init_from:
        overrides.append(f"init_from={init_from}")
    if seed:
        overrides.append(f"seed={seed}")
    if ema:
        overrides.append("callbacks=ema")
    if every_epoch:
        # the every-epoch checkpoint: every{epoch}.ckpt, besides last.ckpt
        overrides += ["callbacks.last_checkpoint.filename='every{epoch:03d}'", "callbacks.last_checkpoint.save_top_k=-1",
                      "+callbacks.last_checkpoint.save_last=true"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    t0 = time.perf_counter()
    train(cfg)
    write_text_atomic(run / "done", f"{time.perf_counter() - t0:.0f} s\n")
    return str(ckpt)


def best_checkpoint(last: str) -> str:
    """The run's checkpoint with the best validation IoU accuracy (the ``epochNNN-iouX`` file)."""
    found = sorted(Path(last).parent.glob("epoch*-iou*.ckpt"), key=lambda p: float(p.stem.split("iou")[1]))
    return str(found[-1]) if found else last


def iou_accuracy(ckpt: str, data: Path, rotations: int = 1) -> tuple[float, int]:
    """Top-1 IoU accuracy (%) of a checkpoint on every un-augmented image of ``data``, the maps
    averaged over ``rotations`` turns of each crop (1: the network once)."""
    ds = GraspH5Dataset(data)
    planner = GraspPlanner.from_checkpoint(ckpt, device="cpu", crop_size=ds.output_size, test_time_rotations=rotations)
    rows = [int(r) for r in ds.rows if ds.copy[r] == 0]
    hits = [evaluate_prediction(planner.crop_maps(ds.file["rgb"][r], ds.file["depth"][r]), ds.rectangles(r),
                                width_scale=planner.width_scale)["iou_ok"] for r in rows]
    return 100.0 * float(np.mean(hits)), len(rows)


class Results:
    """The rows measured so far, kept in WORK/results.json (a resumed run skips them)."""

    def __init__(self, work: Path):
        self.path = work / "results.json"
        self.rows = json.loads(self.path.read_text()) if self.path.is_file() else {}

    def get(self, key, compute):
        if key not in self.rows:
            self.rows[key] = compute()
            write_text_atomic(self.path, json.dumps(self.rows, indent=1))
        return self.rows[key]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real", required=True, help="a real Cornell folder (e.g. 20 images of folder 01)")
    ap.add_argument("--jacquard", help="a real Jacquard folder, tested too")
    ap.add_argument("--work", default="data/sim_to_real")
    ap.add_argument("--mesh-library", help="from data_tools/convert_mesh_assets.py (default: made in WORK)")
    ap.add_argument("--sections", nargs="+", default=["ablation", "scaling", "finetune"])
    ap.add_argument("--ablation-scenes", type=int, default=200)
    ap.add_argument("--scenes", type=int, nargs="+", default=[200, 400])
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS), help="for the scaling section")
    ap.add_argument("--steps", type=int, default=1500, help="training steps (batch 8) of the scaling runs")
    ap.add_argument("--ablation-steps", type=int, default=800)
    ap.add_argument("--variants", nargs="+", help="of the ablation (default: all)")
    ap.add_argument("--finetune-steps", type=int, default=150)
    ap.add_argument("--finetune-images", type=int, nargs="+", default=[0, 5, 10])
    ap.add_argument("--finetune-starts", nargs="+", default=["scratch", "simulation"], choices=["scratch", "simulation"],
                    help="from scratch, from the recipe's simulated pre-training, or both (default)")
    ap.add_argument("--finetune-depth-input", default="height", choices=["range", "height"])
    ap.add_argument("--depth-inputs", nargs="+", default=["range", "height"], choices=["range", "height"],
                    help="for the recipe section")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="for the recipe section")
    ap.add_argument("--recipe-scenes", type=int, default=200)
    ap.add_argument("--recipe-steps", type=int, default=600)
    ap.add_argument("--recipe-variants", nargs="+", default=["cornell_like"], choices=list(RECIPE_VARIANTS),
                    help="the simulated data of the recipe section (finetune and curve: the first)")
    ap.add_argument("--geometry-loss-pixels", default="all", choices=["all", "grasp"],
                    help="the recipe's pre-training: angle and width losses on every pixel (published) or on grasp pixels")
    ap.add_argument("--depth-gain", type=float, default=1.0,
                    help="model.net.depth_gain of every GG-CNN trained here (1: the published input, metres)")
    ap.add_argument("--depth-norm", default="none", choices=["none", "peak"],
                    help="model.net.depth_norm of every GG-CNN trained here (peak: each crop in units of its tallest object)")
    ap.add_argument("--net-inputs", default="depth", choices=["depth", "rgbd"],
                    help="model.net.inputs of every GG-CNN trained here (depth: as published; rgbd: colour too)")
    ap.add_argument("--test-time-rotations", type=int, default=1, choices=[1, 2, 4],
                    help="test the recipe and fine-tuned checkpoints with the maps averaged over this many turns "
                         "of each crop (GraspPlanner.test_time_rotations; 1: the network once)")
    ap.add_argument("--heldout-scenes", type=int, default=60,
                    help="simulated scenes of the recipe's variant with another seed, for the sim_heldout column")
    ap.add_argument("--results-name", default="sim_to_real", help="benchmarks/results/NAME.json for this run's tables")
    a = ap.parse_args()
    work = Path(a.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("MUJOCO_GL", "egl")
    library = a.mesh_library
    meshes_asked = set(a.sections) - {"recipe", "finetune", "curve"} or any(map(needs_meshes, a.recipe_variants))
    if library is None and meshes_asked:     # the recipe needs meshes only in a variant that adds them
        from tvgd.sim.assets import build_mesh_library
        library = work / "meshes.json"
        if not library.is_file():
            build_mesh_library(library, progress=False)
    library = library and str(Path(library).resolve())
    results = Results(work)
    # runs and rows of a recipe trained with the grasp-pixel loss are their own (the published loss: no tag)
    run_tag = "" if a.geometry_loss_pixels == "all" else f"_geo-{a.geometry_loss_pixels}"
    recipe_overrides = (f"model.geometry_loss_pixels={a.geometry_loss_pixels}",)
    # and so are those of another depth scaling (fine-tuning included: a checkpoint only starts a
    # network of its own); from-scratch runs depend on it too, not on the loss
    net_tag = (f"_gain{a.depth_gain:g}" if a.depth_gain != 1.0 else "") + (f"_{a.depth_norm}" if a.depth_norm != "none" else "")
    net_overrides = (f"model.net.depth_gain={a.depth_gain}", f"model.net.depth_norm={a.depth_norm}") if net_tag else ()
    if a.net_inputs != "depth":       # GG-CNN as published sees depth alone
        net_tag += f"_{a.net_inputs}"
        net_overrides += (f"model.net.inputs={a.net_inputs}",)
    run_tag += net_tag
    recipe_overrides += net_overrides
    # rows tested with rotation-averaged maps are their own; the checkpoints are the same
    eval_tag = f"_rot{a.test_time_rotations}" if a.test_time_rotations > 1 else ""
    accuracy = functools.partial(iou_accuracy, rotations=a.test_time_rotations)
    rotations_note = f", maps averaged over {a.test_time_rotations} turns of each crop" if eval_tag else ""
    real = Path(a.real)
    dev_stems, report_stems = cornell_halves(real)
    print(f"real Cornell images: development {dev_stems[0]}-{dev_stems[-1]} ({len(dev_stems)}), "
          f"report {report_stems[0]}-{report_stems[-1]} ({len(report_stems)})")
    dev_root, report_root = subset(real, dev_stems, work / "real_train"), subset(real, report_stems, work / "real_test")
    tests = {size: {"cornell_dev": h5(dev_root, work / f"real_train_{size}.h5", size),
                    "cornell_report": h5(report_root, work / f"real_test_{size}.h5", size)}
             for size in MODELS.values()}
    if a.jacquard:
        for size in MODELS.values():
            tests[size]["jacquard"] = h5(Path(a.jacquard), work / f"real_jacquard_{size}.h5", size, "jacquard", 1024.0)

    def sim_data(variant: str, n: int, size: int) -> Path:
        root = work / "sim" / variant          # grown as larger counts are asked for
        build_sim_grasp_dataset(root, variants(library, n)[variant], progress=False)
        part = subset(root, sim_images(root, n), work / "sim_subsets" / f"{variant}_{n}")
        return h5(part, work / f"{variant}_{n}_{size}.h5", size)

    def sim_row(variant: str, n: int, model: str, steps: int) -> dict:
        size = MODELS[model]
        ckpt = train_run(work, f"{model}_{variant}_{n}_{steps}", model, sim_data(variant, n, size), steps)
        row = {"variant": variant, "scenes": n, "model": model, "steps": steps}
        # the last checkpoint, and the best on the simulated validation images (no real image chooses)
        best = best_checkpoint(ckpt)
        for name, data in tests[size].items():
            row[name], row[f"{name}_images"] = iou_accuracy(ckpt, data)
            row[f"{name}_best_sim_val"] = iou_accuracy(best, data)[0]
        return row

    def ablation() -> str:
        n, steps = a.ablation_scenes, a.ablation_steps
        rows = [results.get(f"halves/ablation/{v}/{n}/{steps}", lambda v=v: sim_row(v, n, "ggcnn", steps))
                for v in (a.variants or variants(library, n))]
        return table(f"GG-CNN (depth), {n} simulated scenes, {steps} steps; IoU accuracy (%) on the real "
                     "development and report halves",
                     rows, "variant")

    def scaling() -> str:
        rows = [results.get(f"halves/scaling/{m}/{n}/{a.steps}", lambda m=m, n=n: sim_row("full", n, m, a.steps))
                for m in a.models for n in a.scenes]
        return table(f"The full variant, {a.steps} steps; IoU accuracy (%) on the real development and report "
                     "halves", rows, "model")

    @functools.cache                 # every run of the recipe and the fine-tuning asks for it: check the folder once
    def recipe_data(v: str, depth_input: str) -> tuple[Path, float, float]:
        """The simulated HDF5 of recipe variant ``v`` for ``depth_input``, and the seconds it took to simulate and build.
        The folder is shared by every scene count and grows: a count simulated after a smaller one
        times only the scenes it added."""
        n, root = a.recipe_scenes, work / "sim" / f"recipe_{v}"
        t0 = time.perf_counter()
        build_sim_grasp_dataset(root, recipe_settings(n, v, library), progress=False)
        simulate_s = results.get(f"recipe/{v}/simulate/{n}", lambda: time.perf_counter() - t0)
        t0 = time.perf_counter()
        data = scenes_h5(root, f"recipe_{v}", n, depth_input)
        return data, simulate_s, results.get(f"recipe/{v}/build/{n}/{depth_input}", lambda: time.perf_counter() - t0)

    def scenes_h5(root: Path, name: str, n: int, depth_input: str) -> Path:
        """GG-CNN's HDF5 of the first ``n`` scenes of simulated folder ``root`` that have an image."""
        size = MODELS["ggcnn"]
        return h5(subset(root, sim_images(root, n), work / "sim_subsets" / f"{name}_{n}"),
                  work / f"{name}_{n}_{size}_{depth_input}.h5", size, depth_input=depth_input)

    @functools.cache
    def heldout_data(v: str, depth_input: str) -> Path:
        """``--heldout-scenes`` scenes of recipe variant ``v`` drawn with another seed: simulated
        images no training run saw, to tell how well the simulated task itself was learnt."""
        n, root = a.heldout_scenes, work / "sim" / f"heldout_{v}"
        build_sim_grasp_dataset(root, dataclasses.replace(recipe_settings(n, v, library), seed=HELDOUT_SEED),
                                progress=False)
        return scenes_h5(root, f"heldout_{v}", n, depth_input)

    def recipe_checkpoint(v: str, depth_input: str, seed: int) -> tuple[str, float]:
        """The recipe's last checkpoint for ``depth_input`` and ``seed``, and its training seconds
        (as the run recorded them: a run trained before is not timed again)."""
        ckpt = train_run(work, f"recipe_{v}{run_tag}_ggcnn_{a.recipe_scenes}_{a.recipe_steps}_{depth_input}_s{seed}",
                         "ggcnn", recipe_data(v, depth_input)[0], a.recipe_steps, seed=seed, ema=True,
                         extra=recipe_overrides)
        return ckpt, float((Path(ckpt).parents[1] / "done").read_text().split()[0])

    def real_data(half: str, depth_input: str, k: int | None = None) -> Path:
        """A half of the real images (the first ``k`` of it) at GG-CNN's size, as ``depth_input``."""
        stems = dev_stems if half == "dev" else report_stems
        root = dev_root if half == "dev" else report_root
        if k is not None:
            root = subset(real, stems[:k], work / f"real_{half}_first{k}")
        return h5(root, work / f"real_{half}{'' if k is None else f'_first{k}'}_{MODELS['ggcnn']}_{depth_input}.h5",
                  MODELS["ggcnn"], depth_input=depth_input)

    def mean_std(rows: list[dict], key: str) -> str:
        v = np.array([r[key] for r in rows])
        return f"{v.mean():.1f} ± {v.std():.1f}"

    def finetune() -> str:
        """Fine-tuning on 0, 5 and 10 development images, from scratch and from the recipe's
        simulated pre-training (same steps, same seeds), tested on the report half."""
        depth_input, steps, variant = a.finetune_depth_input, a.finetune_steps, a.recipe_variants[0]
        test = real_data("report", depth_input)
        rows = []
        for k in a.finetune_images:
            for init in a.finetune_starts:
                # from scratch does not depend on the simulated data: those runs are shared by the variants
                start = init + net_tag if init == "scratch" else f"simulation_{variant}{run_tag}"
                def run(seed, k=k, init=init):
                    pre = recipe_checkpoint(variant, depth_input, seed)[0] if init == "simulation" else None
                    if k == 0:           # no real image: the pre-trained network as it is (scratch: untrained)
                        ckpt = pre or train_run(work, f"untrained_ggcnn{net_tag}_{depth_input}_s{seed}", "ggcnn",
                                                real_data("dev", depth_input, 1), 1, seed=seed, extra=net_overrides)
                    else:
                        ckpt = train_run(work, f"finetune_ggcnn_{depth_input}_{k}real_{start}_{steps}_s{seed}", "ggcnn",
                                         real_data("dev", depth_input, k), steps, init_from=pre, seed=seed,
                                         val_fraction=0.0, extra=net_overrides)
                    return {"real_images": k, "start": init, "seed": seed, "cornell_report": accuracy(ckpt, test)[0]}
                runs = [results.get(f"finetune/{depth_input}/{steps}/{k}/{start}{eval_tag}/s{seed}", lambda seed=seed: run(seed))
                        for seed in a.seeds]
                rows.append({"real_images": k, "start": init, "seeds": len(runs),
                             "cornell_report": mean_std(runs, "cornell_report"),
                             "per_seed": " ".join(f"{r['cornell_report']:.0f}" for r in runs)})
        counts = ", ".join(map(str, a.finetune_images))
        starts = {"scratch": "from scratch", "simulation": f"from the recipe's simulated pre-training ({variant}{run_tag}, "
                                                         f"{a.recipe_scenes} scenes, {a.recipe_steps} steps)"}
        return table(f"GG-CNN ({depth_input} input): fine-tuned {steps} steps on the first {counts} development "
                     f"images, {' or '.join(starts[s] for s in a.finetune_starts)}{rotations_note}; IoU accuracy (%) on the "
                     f"{len(report_stems)} report images, mean ± std over seeds", rows, "real_images")

    def recipe() -> str:
        rows = []
        for v in a.recipe_variants:
            for depth_input in a.depth_inputs:
                _, simulate_s, build_s = recipe_data(v, depth_input)
                real = {half: real_data(half, depth_input) for half in ("dev", "report")}

                def run(seed, v=v, depth_input=depth_input, real=real):
                    ckpt, seconds = recipe_checkpoint(v, depth_input, seed)
                    return {"depth_input": depth_input, "seed": seed, "train_s": round(seconds),
                            **{f"cornell_{half}": accuracy(ckpt, test)[0] for half, test in real.items()}}
                # a row is keyed by its variant; the variant column is added here, for cached rows too
                def heldout(seed, v=v, depth_input=depth_input):
                    return accuracy(recipe_checkpoint(v, depth_input, seed)[0], heldout_data(v, depth_input))[0]
                runs = []
                for seed in a.seeds:
                    key = f"recipe/{v}{run_tag}{eval_tag}/{a.recipe_scenes}/{a.recipe_steps}/{depth_input}/s{seed}"
                    row = {"variant": v + run_tag + eval_tag, **results.get(key, lambda seed=seed: run(seed))}
                    if a.heldout_scenes:         # its own key: rows measured before the column get it too
                        row["sim_heldout"] = results.get(f"{key}/sim_heldout{a.heldout_scenes}", lambda seed=seed: heldout(seed))
                    runs.append(row)
                rows += runs
                if len(runs) > 1:
                    rows.append({"variant": v + run_tag + eval_tag, "depth_input": depth_input, "seed": "mean ± std", "train_s":
                                 f"simulate {simulate_s:.0f} + build {build_s:.0f} + train "
                                 f"{np.mean([r['train_s'] for r in runs]):.0f}",
                                 "cornell_dev": mean_std(runs, "cornell_dev"),
                                 "cornell_report": mean_std(runs, "cornell_report"),
                                 **({"sim_heldout": mean_std(runs, "sim_heldout")} if a.heldout_scenes else {})})
        return table(f"The CPU recipe: {a.recipe_scenes} simulated scenes (primitives, Cornell camera, structured-light "
                     f"depth, random looks; variant: see recipe_settings), GG-CNN ({a.net_inputs}) {a.recipe_steps} steps with "
                     f"weight averaging, last checkpoint{rotations_note}; IoU accuracy (%) on the real development and report halves"
                     + (f" and on {a.heldout_scenes} held-out simulated scenes (sim_heldout)" if a.heldout_scenes else ""),
                     rows, "variant")

    def curve() -> str:
        depth_input, seed, variant = a.depth_inputs[0], a.seeds[0], a.recipe_variants[0]
        data = recipe_data(variant, depth_input)[0]
        dev = real_data("dev", depth_input)
        curves = {}
        for ema in (True, False):
            def run(ema=ema):
                name = (f"curve_{variant}{run_tag}_ggcnn_{a.recipe_scenes}_{a.recipe_steps}_{depth_input}_s{seed}_"
                        f"{'ema' if ema else 'plain'}")
                last = train_run(work, name, "ggcnn", data, a.recipe_steps, seed=seed, ema=ema, every_epoch=True,
                                 extra=recipe_overrides)
                epochs = sorted(Path(last).parent.glob("every*.ckpt"))
                return [iou_accuracy(str(c), dev)[0] for c in epochs]
            curves[ema] = results.get(f"curve/{variant}{run_tag}/{a.recipe_scenes}/{a.recipe_steps}/{depth_input}/s{seed}/"
                                      f"ema{ema}", run)
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for ema, label in ((True, "weight averaging (EMA)"), (False, "last weights")):
            ax.plot(np.arange(1, len(curves[ema]) + 1), curves[ema], marker=".", label=label)
        ax.set(xlabel="epoch", ylabel="IoU accuracy (%), real development half", ylim=(0, 100))
        ax.legend()
        fig.tight_layout()
        fig.savefig(work / "curve.png", dpi=120)
        rows = []
        for ema in (True, False):
            c = np.array(curves[ema])
            tail = c[-max(len(c) // 3, 1):]
            rows.append({"weights": "EMA" if ema else "last", "epochs": len(c), "last_third_min": float(tail.min()),
                         "last_third_max": float(tail.max()), "last_third_spread": float(tail.max() - tail.min()),
                         "per_epoch": " ".join(f"{v:.0f}" for v in c)})
        return table(f"Real accuracy (IoU %, development half) after every epoch of the recipe's training ({variant}, "
                     f"{depth_input} input, seed {seed}), with and without weight averaging; curve in {work.name}/curve.png",
                     rows, "weights")

    sections = {"curve": curve, "ablation": ablation, "scaling": scaling, "finetune": finetune, "recipe": recipe}
    unknown = set(a.sections) - set(sections)
    if unknown:
        ap.error(f"unknown sections {sorted(unknown)}; choose from {list(sections)}")
    made = {name: sections[name]() for name in a.sections}        # in the order asked
    text = "\n".join([f"machine: {machine()}\n", *made.values()])
    write_text_atomic(work / "results.md", text)
    print(text)
    print("results:", record_results(a.results_name, made))


def table(title: str, rows: list[dict], first: str) -> str:
    keys = [first] + [k for k in rows[0] if k != first]
    lines = [f"**{title}**\n", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(f"{r.get(k, ''):.1f}" if isinstance(r.get(k), float) else str(r.get(k, ""))
                                       for k in keys) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
