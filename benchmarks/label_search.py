"""What searching the force labels with the force loop costs, and what it changes:

    python benchmarks/label_search.py [--scenes 20] [--seed 7] [--workers N]

The simulated dataset's labeller (``tvgd.sim.grasp_dataset.label_scene``) searches each held
grasp's minimal holding force with the controller the force-control trials run: set-points of the
fingertip force loop, each try a whole episode ended at the slip. Before, it searched force limits
of force-limited closes, each try resumed from the moment the pads touched. On the builder's own
scenes (seed ``--seed``, not the training data's 0), this runs both labellers per scene and, per
held candidate grasp, both searches, and reports:

- the cost per scene of each labeller (one core per scene, wall time);
- the ratio of the two minimal forces (loop set-point / force limit) per grasp;
- what the mismatch did: the force loop at 1.5 x the force-limited minimal (the old label and
  oracle) against 1.5 x the loop's own minimal, each run as a trial runs it.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from _machine import machine, recorded
from tvgd.sim.bench import Bench
from tvgd.sim.episodes import EpisodeSettings, holding_force_bracket, run_grasp
from tvgd.sim.grasp_dataset import SimDatasetSettings, label_scene, make_scene, sample_candidates
from tvgd.tactile import FSRModel


def force_limited_labels(bench, rng, s: SimDatasetSettings, fsr: FSRModel) -> int:
    """The labeller as it was: force-limited closes, the search resumed at contact. Returns the
    number of positives (its cost is what is measured)."""
    settings, positives = EpisodeSettings(), 0
    for i in range(bench.n_objects):
        for grasp in sample_candidates(rng, bench, i, s.candidates_per_object, s.grasp_depth, s.opening_beyond_object):
            first = run_grasp(bench, grasp, force=s.test_force, object_index=i, settings=settings, record=False,
                              keep_contact_state=True)
            if not first.kept:
                continue
            bracket = holding_force_bracket(bench, grasp, s.force_tolerance, high=s.test_force, settings=settings,
                                            object_index=i, high_holds=first.outcome == "held",
                                            resume=first.contact_state)
            f_label = s.test_force if bracket is None else min(bracket[1] * s.safety_factor, 40.0)
            measured = run_grasp(bench, grasp, force=f_label, object_index=i, settings=settings, record=False,
                                 resume=first.contact_state)
            fsr.newtons_to_volts(measured.grip_force) + rng.normal(0, s.voltage_noise, 2)
            positives += 1
    return positives


def measure_scene(task) -> dict:
    index, seed = task
    s = replace(SimDatasetSettings(), seed=seed)
    fsr = FSRModel(k=s.fsr_k, b=s.fsr_b)
    out = {}
    for name, labeller in (("loop", label_scene), ("limit", force_limited_labels)):
        scene, rng = make_scene(s, index)
        bench = Bench(scene, s.bench_config())
        t = time.perf_counter()
        labeller(bench, rng, s, fsr)
        out[f"t_{name}"] = time.perf_counter() - t
    # per held grasp: both searches, and each 1.5 x minimal run through the force loop as a trial would
    scene, rng = make_scene(s, index)
    bench = Bench(scene, s.bench_config())
    grasps = []
    for i in range(bench.n_objects):
        for k, grasp in enumerate(sample_candidates(rng, bench, i, s.candidates_per_object, s.grasp_depth,
                                                    s.opening_beyond_object)):
            noise = [seed, index, i, k]
            if run_grasp(bench, grasp, force_setpoint=s.test_force, object_index=i, record=False,
                         rng=np.random.default_rng(noise)).outcome != "held":
                continue
            common = dict(tolerance=s.force_tolerance, high=s.test_force, object_index=i)
            loop = holding_force_bracket(bench, grasp, loop_noise=noise, high_holds=True, **common)
            limit = holding_force_bracket(bench, grasp, **common)
            if loop is None or limit is None:
                continue

            def trial(setpoint):
                return run_grasp(bench, grasp, force_setpoint=min(setpoint, 40.0), object_index=i, record=False,
                                 rng=np.random.default_rng(noise)).kept
            grasps.append({"loop": loop[1], "limit": limit[1], "kept_at_loop_label": trial(1.5 * loop[1]),
                           "kept_at_limit_label": trial(1.5 * limit[1])})
    return {**out, "grasps": grasps}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", type=int, default=20)
    p.add_argument("--seed", type=int, default=7, help="scene seed (not the training data's 0)")
    p.add_argument("--workers", type=int, default=os.cpu_count())
    a = p.parse_args()
    print(f"machine: {machine()}")
    with Pool(a.workers) as pool:
        scenes = list(pool.imap_unordered(measure_scene, [(i, a.seed) for i in range(a.scenes)]))
    t_loop, t_limit = (np.array([r[f"t_{k}"] for r in scenes]) for k in ("loop", "limit"))
    g = [x for r in scenes for x in r["grasps"]]
    ratio = np.array([x["loop"] / x["limit"] for x in g])
    lo, mid, hi = np.percentile(ratio, [5, 50, 95])
    print("| labeller (one core per scene) | scenes | s per scene | loop / force-limited |\n|---|---|---|---|")
    print(f"| force-limited closes, resumed at contact (before) | {len(scenes)} | {t_limit.mean():.2f} | |")
    print(f"| force-loop set-points, whole episodes (the labels now) | {len(scenes)} | {t_loop.mean():.2f} | "
          f"{t_loop.sum() / t_limit.sum():.2f} |\n")
    print("| held candidate grasps | minimal force, loop set-point / force limit: median | 5-95% | "
          "kept by the force loop at 1.5 x the force-limited minimal | at 1.5 x the loop's minimal |\n|---|---|---|---|---|")
    print(f"| {len(g)} | {mid:.2f} | {lo:.2f}-{hi:.2f} | "
          f"{np.mean([x['kept_at_limit_label'] for x in g]):.1%} | {np.mean([x['kept_at_loop_label'] for x in g]):.1%} |")


if __name__ == "__main__":
    with recorded("label_search"):
        main()
