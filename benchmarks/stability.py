"""Speed of the grasp-stability method.

    python benchmarks/stability.py [--data data/stability.h5] [--workers 2] [--decisions 3000]

Sections (each prints a Markdown table):
- study: the whole accuracy-vs-training-ratio study (9 ratios x 10 repeats x 4 models, on all
  grasps and on each object's alone, plus the unnormalised runs of Table 2) on all cores.
  Target: <= 2 minutes on 2 cores for the six-object bench dataset.
- decision: one control-loop decision (both pads' pressure maps read from the bench, features,
  p(stable) of the paper's ensemble) on one core, side by side: scikit-learn's ``predict_proba``,
  the compiled predictor that reads private scikit-learn attributes (the reference), and
  onnxruntime running the exported graph of the ensemble (what the closed loop runs) and of each
  member alone, one decision of each in turn. Target: p99 <= 1 ms.

Without ``--data`` the default bench dataset (300 grasps x 6 objects) is simulated once into
data/cache, as ``train.py +experiment=stability_ensemble`` does.
"""

from __future__ import annotations

import argparse
import time
from unittest import mock
from pathlib import Path

import mujoco
import numpy as np
from _machine import machine, record_results, run_main
from sklearn.pipeline import Pipeline
from threadpoolctl import threadpool_limits

from tvgd.stability.closed_loop import tactile_features
from tvgd.stability.dataset import (STABILITY_OBJECTS, StabilityDatasetSettings, build_stability_dataset,
                                    default_dataset_path, trial_bench, trial_grasp)
from tvgd.stability import deploy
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


ROUND = 500                 # decisions of one way in a row
GRIP_DECISIONS = 25         # decisions on one grip before it is restored (0.5 s of holding)
CONTROL_CYCLE = 0.02        # s, the closed loop's: one decision per cycle


def decision_section(table, n: int) -> str:
    model = make_model("ensemble").fit(table.features, table.stable)
    fast = compile_predictor(model)
    runtimes = {"ensemble": onnx_predictor(model, table.features[:256])}
    # the earlier graph, for the ratio: the k-NN's distances in one broadcast, skl2onnx's float32 SVC
    with mock.patch.object(deploy, "_BLOCK_BYTES", 1 << 40), mock.patch.object(deploy, "_MATMUL_SVC", False):
        runtimes["ensemble, the earlier graph (k-NN in one broadcast, skl2onnx's SVC)"] = onnx_predictor(
            model, table.features[:256])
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
    with threadpool_limits(1):
        candidates = [("scikit-learn predict_proba", sklearn_p),
                      ("compiled predictor (reads private attributes; the reference)", fast)]
        suffix = {"ensemble": " (the whole ensemble: the loop's)", **{m: " member only" for m in MEMBERS}}
        candidates += [(f"onnxruntime, {name}{suffix.get(name, '')}", runtime) for name, runtime in runtimes.items()]
        ways = [(name, predict, False) for name, predict in candidates]
        # as in the closed loop: one 20 ms control cycle of physics (untimed) before each decision
        ways += [(f"{name}, a control cycle of physics between decisions", predict, True)
                 for name, predict in candidates[1:3]]
        start, cycle_steps = bench.save_state(), int(round(CONTROL_CYCLE / bench.config.timestep))

        def one_round(predict, physics: bool) -> np.ndarray:
            """ROUND decisions in a row (the grip restored every GRIP_DECISIONS), after one untimed
            decision that finds the caches holding the other ways' data; their times in ms."""
            spent = []
            predict(tactile_features(bench, rng, 0.3))
            for i in range(ROUND):
                if i % GRIP_DECISIONS == 0:
                    bench.restore_state(start)
                if physics:
                    mujoco.mj_step(bench.model, bench.data, nstep=cycle_steps)
                t0 = time.perf_counter()
                predict(tactile_features(bench, rng, 0.3))
                spent.append(time.perf_counter() - t0)
            return np.asarray(spent) * 1000

        # the ways take turns, a round each, so that a burst of load from other tenants of this
        # shared machine falls on one round of one way; the median over the rounds of each
        # round's p99 is what the target is read on (all decisions' p99 beside it)
        rounds = {name: [] for name, _, _ in ways}
        for _ in range(max(1, n // ROUND)):
            for name, predict, physics in ways:
                rounds[name].append(one_round(predict, physics))
        rows = [(name, float(np.median(np.concatenate(r))), float(np.median([np.percentile(x, 99) for x in r])),
                 float(np.percentile(np.concatenate(r), 99))) for name, r in rounds.items()]
    base = rows[0][2]
    lines = ["| one decision: pads read + features + ensemble p(stable), one core | median (ms) | "
             "p99 (ms), median of rounds | p99 (ms), all decisions | speed-up of p99 |", "|---|---|---|---|---|"]
    lines += [f"| {name} | {med:.3f} | {p99:.3f} | {p99_all:.3f} | {base / p99:.1f}x |"
              for name, med, p99, p99_all in rows]
    return "\n".join(lines) + (f"\n\n(ensemble fitted on {len(table)} grasps x {table.features.shape[1]} taxels; "
                               f"{len(next(iter(rounds.values())))} rounds of {ROUND} decisions per way; "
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
    run_main(main)
