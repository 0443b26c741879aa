"""Speed of the grasp-stability method.

    python benchmarks/stability.py [--data data/stability.h5] [--workers 2] [--decisions 3000]

Sections (each prints a Markdown table):
- study: the whole accuracy-vs-training-ratio study (9 ratios x 10 repeats x 4 models, on all
  grasps and on each object's alone, plus the unnormalised runs of Table 2) on all cores.
  Target: <= 2 minutes on 2 cores for the six-object bench dataset.
- decision: one control-loop decision (both pads' pressure maps read from the bench, features,
  p(stable) of the paper's ensemble) on one core, side by side: scikit-learn's ``predict_proba``,
  the compiled predictor the loop uses, and onnxruntime running the exported graph of the
  ensemble and of each member alone. Target: p99 <= 1 ms.

Without ``--data`` the default bench dataset (300 grasps x 6 objects) is simulated once into
data/cache, as ``train.py +experiment=stability_ensemble`` does.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _machine import machine, record_results
from sklearn.pipeline import Pipeline
from threadpoolctl import threadpool_limits

from tvgd.stability.closed_loop import tactile_features
from tvgd.stability.dataset import (STABILITY_OBJECTS, StabilityDatasetSettings, build_stability_dataset,
                                    default_dataset_path, trial_bench, trial_grasp)
from tvgd.stability.deploy import onnx_predictor
from tvgd.stability.fast import compile_predictor
from tvgd.stability.models import MEMBERS, make_model
from tvgd.stability.studies import StudySettings, ratio_study
from tvgd.stability.table import read_tactile_table


def study_section(table, workers: int) -> str:
    s = StudySettings(workers=workers, progress=False)
    t0 = time.perf_counter()
    rows = ratio_study(table, s)
    seconds = time.perf_counter() - t0
    fits = len(rows) // len(s.models)
    return (f"| ratio study | grasps | objects | splits | time (s) | target |\n|---|---|---|---|---|---|\n"
            f"| 9 ratios x {s.repeats} repeats x {len(s.models)} models, all + per object, + Table 2 raw, "
            f"{workers} workers | {len(table)} | {len(table.group_names)} | {fits} | {seconds:.1f} | <= 120 |\n")


def _percentiles(times) -> tuple[float, float]:
    ms = np.asarray(times) * 1000
    return float(np.median(ms)), float(np.percentile(ms, 99))


def decision_section(table, n: int) -> str:
    model = make_model("ensemble").fit(table.features, table.stable)
    fast = compile_predictor(model)
    runtimes = {"ensemble": onnx_predictor(model, table.features[:256])}
    for name, member in zip(MEMBERS, model.named_steps["model"].estimators_):
        runtimes[name] = onnx_predictor(Pipeline([("scale", model.named_steps["scale"]), ("model", member)]),
                                        table.features[:256])

    def sklearn_p(x):
        return float(model.predict_proba(x.reshape(1, -1))[0, 1])

    # a grip in progress on the bench: the decision reads the pads as the loop does
    rng = np.random.default_rng(0)
    bench = trial_bench(rng, STABILITY_OBJECTS["orange"], StabilityDatasetSettings().bench_config())
    grasp = trial_grasp(bench, 0)
    from tvgd.sim.episodes import run_grasp
    run_grasp(bench, grasp, force=2.0, object_index=0, record=False)
    rows = []
    with threadpool_limits(1):
        candidates = [("scikit-learn predict_proba", sklearn_p),
                      ("compiled predictor (reads private attributes; the reference)", fast)]
        candidates += [(f"onnxruntime, {name}" + (" (the whole ensemble: the loop's)" if name == "ensemble"
                                                  else " member only"), runtime) for name, runtime in runtimes.items()]
        for name, predict in candidates:
            times = []
            for _ in range(n):
                t0 = time.perf_counter()
                predict(tactile_features(bench, rng, 0.3))
                times.append(time.perf_counter() - t0)
            rows.append((name, *_percentiles(times)))
    base = rows[0][2]
    lines = ["| one decision: pads read + features + ensemble p(stable), one core | median (ms) | p99 (ms) | "
             "speed-up of p99 |", "|---|---|---|---|"]
    lines += [f"| {name} | {med:.3f} | {p99:.3f} | {base / p99:.1f}x |" for name, med, p99 in rows]
    return "\n".join(lines) + (f"\n\n(ensemble fitted on {len(table)} grasps x {table.features.shape[1]} taxels; "
                               "target p99 <= 1 ms)\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--decisions", type=int, default=3000)
    ap.add_argument("--sections", default="study,decision")
    a = ap.parse_args()
    path = a.data
    if path is None:
        s = StabilityDatasetSettings()
        path = default_dataset_path("data/cache", s)
        build_stability_dataset(path, s)
    table = read_tactile_table(path, "stable", "object")
    print(f"Machine: {machine()}\n")
    tables = {}
    if "study" in a.sections:
        tables["study_speed"] = study_section(table, a.workers)
        print(tables["study_speed"])
    if "decision" in a.sections:
        tables["decision"] = decision_section(table, a.decisions)
        print(tables["decision"])
    print("results:", record_results("stability_speed", tables))


if __name__ == "__main__":
    main()
