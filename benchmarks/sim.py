"""Speed of the MuJoCo bench: episodes per second, scene rendering, dataset building.

    python benchmarks/sim.py [--scenes 885] [--episodes 60] [--build 16]

Sections (each prints a Markdown table):
- episodes: grasp-lift-shake episodes on one core, on a light box (8x8 and 9x16 pads) and on
  random scenes, without and with the time series recorded, each with its cost over bare
  ``mj_step`` for the same simulated time; plus physics steps per second with and without the
  sensors.
- render: ``--scenes`` random scenes at 336x336, each compiled and rendered (RGB + depth),
  labelling excluded; against a fresh ``mujoco.Renderer`` per scene, and the ray-cast fallback.
- build: the full simulated dataset (``--build`` scenes, labelling included) on all cores.
- profile: where a held try of the label search spends its time (``--profile-scenes`` scenes of
  the builder's seed 7, one core): MuJoCo's own timers per phase of ``mj_step``, and the Python
  of the episode around it; with the contacts, constraint rows and solver iterations per step.

``--results-name`` names the results file (default ``sim``), so one section can be recorded
without replacing another's tables.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from dataclasses import replace

import numpy as np

from _machine import machine, recorded
from tvgd.sim import mujoco
from tvgd.sim.bench import Bench, BenchConfig, CameraConfig, GripperConfig, PlacedObject, Scene
from tvgd.sim.episodes import WorldGrasp, run_grasp
from tvgd.sim.grasp_dataset import SimDatasetSettings, build_sim_grasp_dataset, make_scene, sample_candidates
from tvgd.sim.objects import SimObject
from tvgd.sim.render import SceneRenderer


def _episode_rate(bench, grasp, n: int, repeats: int = 3, **kwargs) -> tuple[float, float]:
    """Episodes per second (best of ``repeats`` runs of ``n``), and the episode's cost over the bare
    ``mj_step`` calls it makes: the physics of the same simulated time, without the episode's
    control and sensing in Python (measured in one more run, with each step timed)."""
    run_grasp(bench, grasp, **kwargs)                     # warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            run_grasp(bench, grasp, **kwargs)
        best = min(best, time.perf_counter() - t0)
    step, roll, physics = mujoco.mj_step, Bench.roll, [0.0]

    def timed(function):
        def call(*args, **kw):
            t = time.perf_counter()
            out = function(*args, **kw)
            physics[0] += time.perf_counter() - t
            return out
        return call

    # the physics: every mj_step call, and the rollouts of the lift, shake and hold (Bench.roll)
    mujoco.mj_step, Bench.roll = timed(step), timed(roll)
    try:
        t0 = time.perf_counter()
        for _ in range(n):
            run_grasp(bench, grasp, **kwargs)
        elapsed = time.perf_counter() - t0
    finally:
        mujoco.mj_step, Bench.roll = step, roll
    return n / best, elapsed / physics[0]


def episodes(n: int) -> None:
    box = SimObject("box", (0.02, 0.03, 0.03), 0.1, 0.6)
    grasp = WorldGrasp(0.0, 0.0, 0.03, 0.0, 0.04)
    settings = SimDatasetSettings()
    rows = []
    for grid in ((8, 8), (9, 16)):
        bench = Bench(Scene((PlacedObject(box, (0.0, 0.0)),)), BenchConfig(gripper=GripperConfig(pad_grid=grid)))
        for record in (False, True):
            rate, ratio = _episode_rate(bench, grasp, n, force=10.0, record=record)
            rows.append((f"light box, held, pads {grid[0]}x{grid[1]}", record, rate, ratio))
    # random scenes: the candidates of the dataset builder (some drop or collide, which ends them early)
    benches = []
    for i in range(6):
        scene, rng = make_scene(settings, i)
        bench = Bench(scene, settings.bench_config())
        benches += [(bench, g) for k in range(bench.n_objects) for g in sample_candidates(rng, bench, k, 4, 0.015)]
    for record in (False, True):
        t0 = time.perf_counter()
        outcomes = [run_grasp(b, g, force=20.0, record=record).outcome for b, g in benches]
        counts = ", ".join(f"{outcomes.count(o)} {o}" for o in ("held", "slipped", "dropped", "collided"))
        rows.append((f"random scenes, pads 8x8 ({counts})", record, len(benches) / (time.perf_counter() - t0),
                     None))
    print("\n| episodes (grasp-lift-shake, one core) | time series recorded | episodes / s | cost vs bare mj_step |")
    print("|---|---|---|---|")
    for what, record, rate, ratio in rows:
        print(f"| {what} | {'yes' if record else 'no'} | {rate:.1f} | {'-' if ratio is None else f'{ratio:.2f}x'} |")
    # what the tactile sensors cost per physics step
    m, d = bench.model, bench.data
    bench.reset()
    rates = []
    for disable in (False, True):
        if disable:
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=2000)
        rates.append(2000 / (time.perf_counter() - t0))
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    print(f"\nphysics steps / s (object on the table, hand parked): sensors on {rates[0]:.0f}, "
          f"off {rates[1]:.0f} (ratio {rates[1] / rates[0]:.2f})")


def render(n: int) -> None:
    settings = SimDatasetSettings(camera=CameraConfig(image_size=(336, 336)))
    cam = CameraConfig(image_size=(336, 336))
    scenes = [make_scene(settings, i)[0] for i in range(n)]
    rows = []
    with SceneRenderer(cam.image_size) as renderer:
        t0 = time.perf_counter()
        for scene in scenes:
            renderer.render(Bench(scene, settings.bench_config()))
        rows.append((f"one context per process, per-scene model ({renderer.name})", n, time.perf_counter() - t0))
        # the views of one object set share their objects: re-pose instead of recompiling
        t0 = time.perf_counter()
        bench = None
        for i, scene in enumerate(scenes):
            if i % settings.views_per_set == 0:
                bench = Bench(scene, settings.bench_config())
            else:
                bench.rearrange(scene)
            renderer.render(bench)
        rows.append((f"the same, re-posing the {settings.views_per_set} views of each object set", n,
                     time.perf_counter() - t0))
    # the naive way: a new mujoco.Renderer for every scene (only a few: it is slow)
    k = min(n, 40)
    t0 = time.perf_counter()
    for scene in scenes[:k]:
        bench = Bench(scene, settings.bench_config())
        with mujoco.Renderer(bench.model, *cam.image_size) as r:
            r.update_scene(bench.data, "top")
            r.render()
            r.enable_depth_rendering()
            r.render()
    rows.append(("a new mujoco.Renderer per scene", k, time.perf_counter() - t0))
    with SceneRenderer(cam.image_size, backend="raycast") as rays:
        t0 = time.perf_counter()
        for scene in scenes[:k]:
            rays.render(Bench(scene, settings.bench_config()))
        rows.append(("ray-cast fallback (no OpenGL)", k, time.perf_counter() - t0))
    base = rows[0][2] / rows[0][1]
    print("\n| rendering 336x336 RGB + depth, scene compile + settle included | scenes | total (s) | ms / scene | "
          "vs first row |")
    print("|---|---|---|---|---|")
    for what, count, total in rows:
        per = total / count
        print(f"| {what} | {count} | {total:.1f} | {per * 1000:.1f} | {per / base:.2f}x |")
    if rows[0][1] != 885:
        print(f"(885 scenes at this rate: {rows[0][2] / rows[0][1] * 885:.1f} s)")


def build(n: int) -> None:
    out = tempfile.mkdtemp(prefix="tvgd_sim_bench_")
    try:
        t0 = time.perf_counter()
        build_sim_grasp_dataset(os.path.join(out, "d"), SimDatasetSettings(n_scenes=n), progress=False)
        total = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    print("\n| full dataset build (render + label, defaults) | scenes | workers | total (s) | s / scene |")
    print("|---|---|---|---|---|")
    print(f"| build_sim_grasp_dataset | {n} | {os.cpu_count()} | {total:.1f} | {total / n:.2f} |")


# MuJoCo's timers, nested as mj_step runs them; what is left of a parent is shown as "other"
_PHASES = (("collision: broad phase", ("COL_BROAD",)), ("collision: narrow phase", ("COL_NARROW",)),
           ("constraints made (Jacobians, rows)", ("POS_MAKE",)), ("kinematics + inertia", ("POS_KINEMATICS", "POS_INERTIA")),
           ("velocity", ("VELOCITY",)), ("actuation", ("ACTUATION",)), ("constraint solver", ("CONSTRAINT",)),
           ("integration (advance)", ("ADVANCE",)))


def profile(n_scenes: int) -> None:
    settings = replace(SimDatasetSettings(), seed=7)
    names = [n for n in mujoco.mjtTimer.__members__ if n != "mjNTIMER"]      # mjTIMER_STEP, ...
    timer = lambda d, name: d.timer[int(getattr(mujoco.mjtTimer, name))]   # noqa: E731
    total = dict.fromkeys(names, 0.0)
    wall, tries, contacts, rows, iterations = 0.0, 0, [], [], []
    step = mujoco.mj_step

    def counted_step(m, d, *args):
        step(m, d, *args)
        contacts.append(d.ncon)
        rows.append(d.nefc)
        iterations.append(d.solver_niter[0])

    for index in range(n_scenes):
        scene, rng = make_scene(settings, index)
        bench = Bench(scene, settings.bench_config())
        d = bench.data
        for i in range(bench.n_objects):
            for grasp in sample_candidates(rng, bench, i, settings.candidates_per_object, settings.grasp_depth,
                                           settings.opening_beyond_object):
                first = run_grasp(bench, grasp, force=settings.test_force, object_index=i, record=False,
                                  keep_contact_state=True)
                if first.outcome != "held":
                    continue
                # the search's held try: resumed at contact, ended at a slip (it holds, so it runs to the end)
                for name in names:
                    timer(d, name).duration, timer(d, name).number = 0.0, 0
                t0 = time.perf_counter()
                run_grasp(bench, grasp, force=settings.test_force, object_index=i, record=False,
                          resume=first.contact_state, until_slip=True)
                wall += time.perf_counter() - t0
                tries += 1
                for name in names:
                    total[name] += timer(d, name).duration
                mujoco.mj_step = counted_step             # once more, to count contacts and iterations:
                try:                                      # recorded, so that every step is an mj_step call
                    run_grasp(bench, grasp, force=settings.test_force, object_index=i, record=True,
                              resume=first.contact_state, until_slip=True)
                finally:
                    mujoco.mj_step = step
    n = len(contacts)
    if not n:
        raise SystemExit("profile: no candidate held at the test force in these scenes; use more --profile-scenes")
    us = lambda seconds: 1e6 * seconds / n            # noqa: E731
    print(f"\n| a held try of the label search (one core; {tries} tries, {n} steps) | us / step | share of the try |")
    print("|---|---|---|")
    for label, keys in _PHASES:
        t = sum(total[f"mjTIMER_{k}"] for k in keys)
        print(f"| {label} | {us(t):.1f} | {100 * t / wall:.0f}% |")
    inner = sum(total[f"mjTIMER_{k}"] for _, keys in _PHASES for k in keys)
    other = total["mjTIMER_STEP"] - inner
    print(f"| other parts of mj_step | {us(other):.1f} | {100 * other / wall:.0f}% |")
    print(f"| **mj_step** | **{us(total['mjTIMER_STEP']):.1f}** | **{100 * total['mjTIMER_STEP'] / wall:.0f}%** |")
    python = wall - total["mjTIMER_STEP"]
    print(f"| the rest: the episode's Python (control, slip checks, read-outs, rollout calls) | {us(python):.1f} | "
          f"{100 * python / wall:.0f}% |")
    print(f"| **held try** | **{us(wall):.1f}** | 100% |")
    print(f"\nper step: {np.mean(contacts):.1f} contacts, {np.mean(rows):.1f} constraint rows, "
          f"{np.mean(iterations):.2f} solver iterations (median {np.median(iterations):.0f}, "
          f"99th percentile {np.percentile(iterations, 99):.0f})")


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sections", default="episodes,render,build")
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--scenes", type=int, default=885)
    p.add_argument("--build", type=int, default=16)
    p.add_argument("--profile-scenes", type=int, default=6)
    p.add_argument("--results-name", default="sim")
    return p.parse_args()


def run(a) -> None:
    print(f"machine: {machine()}; mujoco {mujoco.__version__}; MUJOCO_GL={os.environ.get('MUJOCO_GL')}")
    for section in a.sections.split(","):
        {"episodes": lambda: episodes(a.episodes), "render": lambda: render(a.scenes),
         "build": lambda: build(a.build), "profile": lambda: profile(a.profile_scenes)}[section]()


if __name__ == "__main__":
    args = parse_args()
    with recorded(args.results_name):
        run(args)
