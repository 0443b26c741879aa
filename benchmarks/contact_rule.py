"""How the contact learner's recovery rule was chosen: its settings on validation seeds only.

    python benchmarks/contact_rule.py [--seeds 100 101] [--runs 3] [--attempts 300] [--workers N]

The experiment reports on seed 0; the rule (``policy=recover``) and its settings were chosen here,
on other seeds of the same task (other block poses, other sensor noise), by the stationary lifted
rate (attempts 101 on) averaged over both variants. The paper's rule is the first row. Each
configuration runs ``--runs`` runs x ``--attempts`` attempts per seed and variant.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from _machine import machine, recorded, run_main
from tvgd.contact_learning import experiment as ex
from tvgd.contact_learning.learner import InstanceLearner, RecoverySettings
from tvgd.contact_learning.task import ContactTaskSettings

# (policy, neighbours looked at after a failure, tries near a working correction)
CONFIGS = [("paper", None, None), ("recover", 4, 0), ("recover", 8, 0), ("recover", 16, 0), ("recover", 24, 0),
           ("recover", 8, 2), ("recover", 16, 2), ("recover", 24, 2)]


def one_run(task) -> tuple:
    variant, seed, run, (policy, neighbours, tries), runs, attempts = task
    s = ex.ExperimentSettings(attempts=attempts, runs=runs, seed=seed)
    ts = ContactTaskSettings()
    recovery = RecoverySettings() if neighbours is None else \
        replace(RecoverySettings(), recovery_neighbours=neighbours, local_tries=tries)
    learner = InstanceLearner(ex.N_FEATURES[variant], ts.correction_limits, s.k, policy=policy, recovery=recovery,
                              rng=np.random.default_rng(ex._task_seed(s, variant, run) + [1]))
    out, _ = ex.run_learner(variant, ts, s, run, learner)
    lifted = np.asarray(out["lifted"], float)
    return variant, (policy, neighbours, tries), lifted[:ex.EARLY].mean(), lifted[ex.EARLY:].mean()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[100, 101])
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--attempts", type=int, default=300)
    p.add_argument("--workers", type=int, default=os.cpu_count())
    a = p.parse_args()
    if 0 in a.seeds:
        p.error("seed 0 is the experiment's report seed: choose on other seeds")
    print(f"machine: {machine()}")
    tasks = [(v, seed, r, c, a.runs, a.attempts) for v in ("contact", "vision") for seed in a.seeds
             for r in range(a.runs) for c in CONFIGS]
    with Pool(a.workers) as pool:
        results = pool.map(one_run, tasks)
    print(f"seeds {a.seeds}, {a.runs} runs x {a.attempts} attempts per seed and variant: lifted rate over attempts "
          f"1-{ex.EARLY} (early) and {ex.EARLY + 1} on (stationary), mean over runs and seeds\n")
    print("| rule | neighbours after a failure | tries near a working correction | contact: early / stationary | "
          "vision: early / stationary | stationary, mean of both |\n|---|---|---|---|---|---|")
    for c in CONFIGS:
        cells, both = [], []
        for v in ("contact", "vision"):
            rows = np.array([(e, st) for var, cfg, e, st in results if var == v and cfg == c])
            cells.append(f"{rows[:, 0].mean():.3f} / {rows[:, 1].mean():.3f}")
            both.append(rows[:, 1].mean())
        policy, n, tries = c
        print(f"| {policy} | {'–' if n is None else n} | {'–' if tries is None else tries} | {cells[0]} | {cells[1]} | "
              f"{np.mean(both):.3f} |")


if __name__ == "__main__":
    with recorded("contact_rule"):
        run_main(main)
