"""How well does the cheap antipodal rule label grasps, and how much cheaper is it? Every
candidate of ``--scenes`` scenes (Cornell camera, the sim-only recipe's objects) is judged by the
rule and executed on the bench too; the table gives the rule's agreement with the physics lift,
its precision and recall, and the seconds per scene of each way of labelling (one process).

    python benchmarks/label_rule.py --scenes 12
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from _machine import machine, record_results, run_main
from sim_only import sim_only_settings

from tvgd.sim.bench import Bench
from tvgd.sim.grasp_dataset import label_scene, label_scene_antipodal, make_scene
from tvgd.tactile import FSRModel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=12)
    a = ap.parse_args()
    every = dataclasses.replace(sim_only_settings(a.scenes), verify_share=1.0)
    rule, lift, seconds = [], [], {"antipodal, 10% executed": 0.0, "antipodal, all executed": 0.0, "force search": 0.0}
    for index in range(a.scenes):
        scene, rng = make_scene(every, index)
        bench = Bench(scene, every.bench_config())
        state = rng.bit_generator.state
        t0 = time.perf_counter()
        records = label_scene_antipodal(bench, rng, every)
        seconds["antipodal, all executed"] += time.perf_counter() - t0
        rule += [r["verdict"] == "antipodal" for r in records]
        lift += [r["positive"] for r in records]
        for name, s in (("antipodal, 10% executed", sim_only_settings(a.scenes)),
                        ("force search", dataclasses.replace(every, label_rule="force"))):
            rng.bit_generator.state = state
            t0 = time.perf_counter()
            (label_scene_antipodal(bench, rng, s) if s.label_rule == "antipodal"
             else label_scene(bench, rng, s, FSRModel()))
            seconds[name] += time.perf_counter() - t0
    rule, lift = np.array(rule), np.array(lift)
    table = "\n".join([
        f"Antipodal rule against the physics lift: {len(rule)} candidates of {a.scenes} scenes. {machine()}", "",
        "| candidates | agreement | precision | recall | rule positives | lift positives |", "|---|---|---|---|---|---|",
        f"| {len(rule)} | {np.mean(rule == lift):.3f} | {lift[rule].mean():.3f} | {rule[lift].mean():.3f} | "
        f"{int(rule.sum())} | {int(lift.sum())} |", "",
        "| labelling | s / scene (one process) |", "|---|---|",
        *[f"| {name} | {t / a.scenes:.3f} |" for name, t in seconds.items()]])
    print(table)
    print("results:", record_results("label_rule", {"table1": table}))


if __name__ == "__main__":
    run_main(main)
