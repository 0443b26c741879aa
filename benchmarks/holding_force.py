"""The minimal holding force three ways, on the dataset builder's own candidate grasps:

    python benchmarks/holding_force.py [--scenes 60] [--seed 7] [--full-every 4] [--rate 0.1]

- search: the bracket search the labels use (``holding_force_bracket``: from the static estimate
  m g / (2 mu), doubling, then bisection to 2%), each try resumed from the moment the pads
  touched and ended when the object slips;
- ramp: one episode (``holding_force_ramp``): lifted at a secure force (8 x the static estimate,
  or the test force), then shaken again and again while the force falls by ``--rate`` per cycle;
- ramp + search: the search started at the ramp's estimate (``guess=``), which widens from it.

Every ``--full-every``-th grasp is also searched with full episodes (approach, close and the whole
episode for every try), the way the labels were made before; the two searches must give the same
bracket. Candidates are those of the builder (``sample_candidates``) that the first try at the
test force held. Scenes come from seed ``--seed``, one process per scene on all cores.

Tables: agreement of the ramp with the search (ratio ramp / search: median, 5-95%, share within
5%), overall, per material family and per shape; and the cost per grasp of each way.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from _machine import machine, recorded
from tvgd.sim import episodes
from tvgd.sim.bench import Bench
from tvgd.sim.episodes import holding_force_bracket, holding_force_ramp, run_grasp, static_holding_force
from tvgd.sim.grasp_dataset import SimDatasetSettings, make_scene, sample_candidates


class _Counted:
    """``run_grasp`` that counts its calls; ``full=True`` makes every call a full episode from the
    settled scene (no resume, no early end), as the search ran before it resumed."""

    def __init__(self):
        self.calls, self.full = 0, False

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if self.full:
            kwargs.update(resume=None, keep_contact_state=False, until_slip=False)
        return run_grasp(*args, **kwargs)


def measure_scene(task) -> list[dict]:
    index, seed, full_every, rate = task
    settings = replace(SimDatasetSettings(), seed=seed)
    scene, rng = make_scene(settings, index)
    bench = Bench(scene, settings.bench_config())
    counted = _Counted()
    episodes.run_grasp = counted                  # the search and the ramp call it by module name
    rows = []

    def timed(fn):
        counted.calls = 0
        t = time.perf_counter()
        out = fn()
        return out, time.perf_counter() - t, counted.calls

    for i in range(bench.n_objects):
        obj = scene.objects[i].obj
        for k, grasp in enumerate(sample_candidates(rng, bench, i, settings.candidates_per_object,
                                                    settings.grasp_depth, settings.opening_beyond_object)):
            first = run_grasp(bench, grasp, force=settings.test_force, object_index=i, record=False,
                              keep_contact_state=True)
            if first.outcome != "held":
                continue
            search = dict(tolerance=settings.force_tolerance, high=settings.test_force, object_index=i, high_holds=True)
            bracket, t_search, n_search = timed(lambda: holding_force_bracket(bench, grasp, resume=first.contact_state,
                                                                              **search))
            if bracket is None:
                continue

            def ramp():
                start = min(settings.test_force, 8 * static_holding_force(bench, i))
                r = holding_force_ramp(bench, grasp, start, rate, object_index=i, resume=first.contact_state)
                if r is None and start < settings.test_force:      # not secure there: from the test force
                    r = holding_force_ramp(bench, grasp, settings.test_force, rate, object_index=i,
                                           resume=first.contact_state)
                return r

            measured, t_ramp, _ = timed(ramp)
            row = {"family": obj.material, "shape": obj.shape, "search": bracket[1], "t_search": t_search,
                   "n_search": n_search, "ramp": None if measured is None else measured.force, "t_ramp": t_ramp}
            if measured is not None:
                guided, t_guided, n_guided = timed(lambda: holding_force_bracket(
                    bench, grasp, resume=first.contact_state, guess=measured.force, **search))
                row.update(guided=guided[1], t_guided=t_ramp + t_guided, n_guided=n_guided)
            if full_every and len(rows) % full_every == 0:
                counted.full = True
                full, t_full, n_full = timed(lambda: holding_force_bracket(bench, grasp, **search))
                counted.full = False
                row.update(full_same=full == bracket, t_full=t_full, n_full=n_full)
            rows.append(row)
    return rows


def agreement(rows: list[dict], key: str) -> str:
    groups = defaultdict(list)
    for r in rows:
        groups[r.get(key, "all")].append(r)
    lines = [f"| {key} | grasps | ramp measured | ratio ramp / search: median | 5-95% | within 5% |", "|---|---|---|---|---|---|"]
    for name in ["all"] * (key == "all") + sorted(g for g in groups if key != "all"):
        rs = rows if name == "all" else groups[name]
        q = np.array([r["ramp"] / r["search"] for r in rs if r["ramp"] is not None])
        if len(q) == 0:
            lines.append(f"| {name} | {len(rs)} | 0 | - | - | - |")
            continue
        lo, mid, hi = np.percentile(q, [5, 50, 95])
        lines.append(f"| {name} | {len(rs)} | {len(q)} | {mid:.3f} | {lo:.3f}-{hi:.3f} | "
                     f"{100 * np.mean(np.abs(q - 1) <= 0.05):.1f}% |")
    return "\n".join(lines)


def cost(rows: list[dict]) -> str:
    full = [r for r in rows if "t_full" in r]
    guided = [r for r in rows if "t_guided" in r]
    same = sum(r["full_same"] for r in full)

    def line(name, rs, t, n):
        return (f"| {name} | {len(rs)} | {np.mean([r[t] for r in rs]) * 1000:.0f} | "
                f"{'-' if n is None else f'{np.mean([r[n] for r in rs]):.1f}'} |")

    return "\n".join([
        "| way (one core per scene) | grasps | ms per grasp | episodes per grasp |", "|---|---|---|---|",
        line("search, full episodes (as before)", full, "t_full", "n_full"),
        line("search, resumed at contact, ends at slip (the labels)", rows, "t_search", "n_search"),
        line("ramp alone (one episode, or two when 8 x static slips)", rows, "t_ramp", None),
        line("ramp, then the search from its estimate", guided, "t_guided", "n_guided"),
        "",
        f"On the grasps searched both ways: resumed {np.mean([r['t_search'] for r in full]) * 1000:.0f} ms against full "
        f"{np.mean([r['t_full'] for r in full]) * 1000:.0f} ms "
        f"({np.mean([r['t_full'] for r in full]) / np.mean([r['t_search'] for r in full]):.2f}x faster); "
        f"the same bracket on {same} of {len(full)}.",
    ])


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", type=int, default=60)
    p.add_argument("--seed", type=int, default=7, help="scene seed (not the training data's 0)")
    p.add_argument("--full-every", type=int, default=4, help="also search every N-th grasp with full episodes (0: never)")
    p.add_argument("--rate", type=float, default=0.1, help="the ramp's force fall per shake cycle")
    a = p.parse_args()
    print(f"machine: {machine()}")
    t0 = time.perf_counter()
    with Pool(os.cpu_count()) as pool:
        rows = [r for scene in pool.imap_unordered(measure_scene, [(i, a.seed, a.full_every, a.rate)
                                                                   for i in range(a.scenes)]) for r in scene]
    print(f"{a.scenes} scenes, {len(rows)} held candidate grasps, {time.perf_counter() - t0:.0f} s on "
          f"{os.cpu_count()} processes; ramp rate {a.rate:g} per cycle\n")
    for key in ("all", "family", "shape"):
        print(agreement(rows, key) + "\n")
    print(cost(rows))


if __name__ == "__main__":
    with recorded("holding_force"):
        main()
