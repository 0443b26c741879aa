"""The grasp-height study end to end on the bench, with the commands a user runs, and its targets.

    python benchmarks/height_study.py --work data/height_study
    python benchmarks/height_study.py --work data/height_study --scenes 1000

Steps (each a documented command; a finished dataset or VAE in ``--work`` is reused):
0. the heuristic's calibration check: the ordinary objects swept in 2.5 mm steps from +2 down to
   -4 cm, deep enough that nearly every run of equally good heights ends at the table inside the
   sweep (84 scenes, seed 7, a stream of its own), whose median label above the floor, over the
   candidates whose run of best heights ends inside the sweep, the calibrated grasp depth should zero;
1. the study's dataset (``build_height_dataset.py``, ``data/height_bench``: ordinary and difficult objects);
2. the VAE's patches (``data@_global_=height_vae_bench``: other objects, another seed, no grasps);
3. the patch VAE (``train.py +experiment=height_vae``);
4. the regressor study, the corrections per object and Table III (``+experiment=height_regressor``).

Prints and records (``benchmarks/results/height_study.json``): the corrections per object, the
regressors' MAE, Table III with its control and oracle columns, the contact-area validation
(Tables I and II: ε against the grasp keeping the object), the targets and the step times.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine, record_results, run_main  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ORDINARY = "carton,brick,can,bottle_lying,fruit,egg,part"
# the calibration sweep: heights from TOP down to BOTTOM cm around z_i, in STEP mm steps
CALIBRATION_STEP_MM, CALIBRATION_TOP_CM, CALIBRATION_BOTTOM_CM = 2.5, 2, -4
CALIBRATION_OFFSETS = ",".join(f"{mm / 1000:.4f}" for mm in np.arange(10 * CALIBRATION_TOP_CM,
                                                                      10 * CALIBRATION_BOTTOM_CM - 1e-9,
                                                                      -CALIBRATION_STEP_MM))


def step(name: str, args: list[str], timings: dict, skip: bool = False) -> None:
    if skip:
        timings[name] = "reused"
        return
    start = time.perf_counter()
    r = subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{name} failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    timings[name] = f"{time.perf_counter() - start:.0f} s"


def targets_table(metrics: dict, evaluation: dict, calibration: dict) -> str:
    d, o = evaluation["groups"]["difficult"], evaluation["groups"]["ordinary"]
    # the regressor chosen inside each training fold, scored on that fold's test scenes (nested): the best
    # of the six by their outer-fold means would be a choice made on the figure it reports
    nested = metrics["nested_mae_m"]
    mae, base = nested["mean"], metrics["baseline_mae_m"]["mean"]
    best = "/".join(dict.fromkeys(c["chosen"] for c in nested["folds"]))
    rows = [("difficult: learnt − heuristic (kept, points)", "≥ +10", 100 * (d["kept_rate_with"] - d["kept_rate_without"]),
             d["kept_rate_with"] - d["kept_rate_without"] >= 0.10),
            ("difficult: learnt − constant (kept, points)", "≥ +5", 100 * (d["kept_rate_with"] - d["kept_rate_constant"]),
             d["kept_rate_with"] - d["kept_rate_constant"] >= 0.05),
            ("ordinary: learnt − heuristic (kept, points)", "≥ 0", 100 * (o["kept_rate_with"] - o["kept_rate_without"]),
             o["kept_rate_with"] >= o["kept_rate_without"]),
            (f"regressor chosen inside each training fold ({best}): MAE below the median baseline (%)", "≥ 20", 100 * (1 - mae / base),
             mae <= 0.8 * base),
            (f"ordinary objects' median label above the floor, {CALIBRATION_STEP_MM:g} mm sweep to {CALIBRATION_BOTTOM_CM} cm, runs inside it (mm)",
             "within ±2", 1000 * calibration["median_correction_m"], abs(calibration["median_correction_m"]) <= 0.002)]
    lines = ["| target | wanted | measured | met |", "|---|---|---|---|"]
    lines += [f"| {name} | {want} | {value:+.1f} | {'yes' if ok else 'no'} |" for name, want, value, ok in rows]
    lines += ["", f"On the sweep, z_i is itself one of the held heights the label averages for "
              f"{100 * calibration['z_initial_among_best_share']:.0f}% of the {calibration['grasps']} ordinary "
              f"candidates above the floor (median distance {1000 * calibration['median_distance_to_best_m']:.1f} mm). "
              f"Censored (a run of equally good held heights that reaches the sweep's end): "
              f"{calibration['censored']}; with them the median label is "
              f"{1000 * calibration['median_correction_with_censored_m']:+.1f} mm."]
    return "\n".join(lines) + "\n"


def calibration_table(swept, overall: dict) -> str:
    """The calibration sweep per ordinary object: which objects set the median label."""
    lines = [f"The calibration sweep ({CALIBRATION_STEP_MM:g} mm steps, {CALIBRATION_TOP_CM:+} … {CALIBRATION_BOTTOM_CM} cm, seed 7) per ordinary object, at a "
             f"{100 * overall['grasp_depth_m']:g} cm grasp depth: candidates above the floor, those censored, the median "
             "label of the rest, and how often z_i is one of the best held heights", "",
             "| object | candidates | censored | median label (mm) | z_i among the best (%) |", "|---|---|---|---|---|"]
    objects = ORDINARY.split(",")
    rows = [*((n, _calibrated(swept, [n])) for n in objects),
            ("all but the can", _calibrated(swept, [n for n in objects if n != "can"])), ("**all**", overall)]
    for name, c in rows:
        if c is None:
            lines.append(f"| {name} | 0 | – | – | – |")
            continue
        lines.append(f"| {name} | {c['grasps']} | {c['censored']} | {1000 * c['median_correction_m']:+.1f} | "
                     f"{100 * c['z_initial_among_best_share']:.0f} |")
    return "\n".join(lines) + "\n"


def _calibrated(swept, objects: list[str]):
    from tvgd.errors import SettingsError
    from tvgd.height.calibration import heuristic_calibration
    try:
        return heuristic_calibration(swept, objects)
    except SettingsError:                  # every candidate of it on the floor (or censored)
        return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, default=Path("data/height_study"))
    ap.add_argument("--scenes", type=int, default=300, help="scenes of the study's dataset")
    ap.add_argument("--vae-scenes", type=int, default=600, help="scenes of the VAE's patches")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--grasp-depth", type=float, default=None,
                    help="the heuristic's grasp depth (m) for every step; default: data.grasp_depth of "
                         "conf/data/height_bench.yaml")
    args = ap.parse_args()
    from omegaconf import OmegaConf
    depth = args.grasp_depth or float(OmegaConf.load(REPO / "conf" / "data" / "height_bench.yaml").grasp_depth)
    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    workers = [] if args.workers is None else [f"workers={args.workers}"]
    build = [*workers, f"grasp_depth={depth:g}"]          # the dataset builders' overrides
    study, patches, vae = work / "height.h5", work / "vae_patches.h5", work / "vae" / "vae.safetensors"
    sweep = work / f"calibration_sweep_{CALIBRATION_STEP_MM:g}mm_down_{-CALIBRATION_BOTTOM_CM}cm_depth_{100 * depth:g}cm.h5"
    timings: dict = {}
    step(f"calibration sweep ({CALIBRATION_STEP_MM:g} mm)", ["data_tools/build_height_dataset.py", f"out={sweep}",
                                      f"objects=[{ORDINARY}]", "n_scenes=84", f"offsets=[{CALIBRATION_OFFSETS}]",
                                      "seed=7", "progress=false",
                                      f"hydra.run.dir={work / 'build_sweep'}", *build], timings, sweep.is_file())
    step("study dataset", ["data_tools/build_height_dataset.py", f"out={study}", f"n_scenes={args.scenes}",
                           "progress=false", f"hydra.run.dir={work / 'build'}", *build], timings, study.is_file())
    step("VAE patches", ["data_tools/build_height_dataset.py", "data@_global_=height_vae_bench", f"out={patches}",
                         f"n_scenes={args.vae_scenes}", "progress=false", f"hydra.run.dir={work / 'build_vae'}",
                         *build], timings, patches.is_file())
    sys.path.insert(0, str(REPO))
    from tvgd.height.calibration import heuristic_calibration
    from tvgd.height.dataset import load_height_dataset
    swept, studied = load_height_dataset(sweep), load_height_dataset(study)
    for name, built in ((sweep, swept), (study, studied)):
        if not np.isclose(built.settings.get("grasp_depth", np.nan), depth):
            sys.exit(f"{name} was built at a grasp depth of {built.settings.get('grasp_depth')} m, not {depth:g} m: "
                     "move it away so that it is rebuilt, or give its --grasp-depth")
    step("VAE", ["train.py", "+experiment=height_vae", f"data.path={patches}", "trainer.enable_progress_bar=false",
                 f"hydra.run.dir={work / 'vae'}"], timings, vae.is_file())
    step("regressors + Table III", ["train.py", "+experiment=height_regressor", f"data.path={study}", f"vae_path={vae}",
                                    "progress=false", f"hydra.run.dir={work / 'reg'}", *workers], timings)
    reg = work / "reg"
    metrics = json.loads((reg / "metrics.json").read_text())
    evaluation = json.loads((reg / "evaluation.json").read_text())
    calibration = heuristic_calibration(swept, ORDINARY.split(","))
    steps = "| step | time |\n|---|---|\n" + "".join(f"| {k} | {v} |\n" for k, v in timings.items())
    tables = {"corrections": (reg / "corrections.md").read_text(), "regressors": (reg / "regressors.md").read_text(),
              "table3": (reg / "evaluation.md").read_text(), "epsilon": (reg / "epsilon_validation.md").read_text(),
              "targets": targets_table(metrics, evaluation, calibration),
              "calibration": calibration_table(swept, calibration), "steps": steps}
    print(f"{machine()}\n")
    for name, table in tables.items():
        print(f"## {name}\n\n{table}")
    print(f"calibration: {json.dumps(calibration)}")
    print(record_results("height_study", tables))


if __name__ == "__main__":
    run_main(main)
