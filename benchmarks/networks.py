"""Network speed and memory: Lightning vs a plain PyTorch loop, inference settings
(fp32, channels_last, bf16 autocast, torch.compile), planning vs forward time, training memory,
planning with test-time rotations, and fp32 against bf16 (what ``precision=auto`` picks on CPUs with bf16 units).

    python benchmarks/networks.py                      # all sections, paper sizes
    python benchmarks/networks.py --sections train --models ggcnn grconvnet --batch 8
    python benchmarks/networks.py --sections memory    # UG-Net 336, batch 8, fp32 training step
    python benchmarks/networks.py --sections precision --steps 2   # fp32 vs bf16: train step, inference, planning
    python benchmarks/networks.py --sections rotations --models ggcnn_force   # planning with test-time rotations

Each comparison runs side by side in one process, so the ratios are meaningful on a noisy machine.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import subprocess
import sys
import time

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from _machine import machine, recorded
from tvgd.lit import GraspDetectionModule
from tvgd.models import GGCNN, GRConvNet, UGNet
from tvgd.planning import GraspPlanner

MODELS = {"ugnet_force": (lambda: UGNet(force_channels=1), 336),
          "ggcnn_force": (lambda: GGCNN(inputs="depth", force_channels=1), 300),
          "grconvnet_force": (lambda: GRConvNet(force_channels=1), 224)}


def fake_batch(b, s, seed=0):
    g = torch.Generator().manual_seed(seed)
    batch = {"rgb": torch.randn(b, 3, s, s, generator=g), "depth": torch.randn(b, 1, s, s, generator=g)}
    for k in ("q", "cos2", "sin2", "width", "force_mask"):
        batch[k] = torch.rand(b, 1, s, s, generator=g)
    batch["force"] = torch.rand(b, 2, s, s, generator=g)
    return batch


class Repeat(Dataset):
    def __init__(self, batch, n):
        self.batch, self.n = batch, n

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        return self.batch


class StepTimer(L.Callback):
    def __init__(self):
        self.times = []

    def on_train_batch_start(self, *a):
        self.t0 = time.perf_counter()

    def on_train_batch_end(self, *a):
        self.times.append(time.perf_counter() - self.t0)


def train_steps(name, batch_size, steps, rounds=1):
    """Median step times (ms) of a plain loop and of Lightning, ``rounds`` times in turn, so that a
    shared machine's drift falls on both alike."""
    plain, lightning = [], []
    for _ in range(rounds):
        p, lt = _train_round(name, batch_size, steps)
        plain += p
        lightning += lt
    return 1000 * float(np.median(plain)), 1000 * float(np.median(lightning))


def _train_round(name, batch_size, steps):
    make, s = MODELS[name]
    batch = fake_batch(batch_size, s)
    torch.manual_seed(0)
    module = GraspDetectionModule(make(), log_images=0)
    opt = module.configure_optimizers()
    plain = []
    for _ in range(steps + 1):
        t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        loss = module.losses(module(batch["rgb"], batch["depth"]), batch)["total"]
        loss.backward()
        opt.step()
        plain.append(time.perf_counter() - t0)
    torch.manual_seed(0)
    module = GraspDetectionModule(make(), log_images=0)
    timer = StepTimer()
    loader = DataLoader(Repeat(batch, steps + 1), batch_size=None)
    trainer = L.Trainer(accelerator="cpu", devices=1, max_steps=steps + 1, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0,
                        limit_val_batches=0, callbacks=[timer])
    trainer.fit(module, loader)
    return plain[1:], timer.times[1:]                     # the first step of each warms up


def inference_ms(net, s, bf16=False, channels_last=False, compiled=False, repeat=5):
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    net = copy.deepcopy(net).eval().to(memory_format=fmt)   # settings must not leak between runs
    fn = torch.compile(net) if compiled else net
    g = torch.Generator().manual_seed(0)   # the same inputs for every setting
    rgb = torch.randn(1, 3, s, s, generator=g).contiguous(memory_format=fmt)
    depth = torch.randn(1, 1, s, s, generator=g).contiguous(memory_format=fmt)
    ctx = torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()
    with torch.inference_mode(), ctx:
        ref = fn(rgb, depth)
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn(rgb, depth)
            times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1000, ref


def section_train(args):
    print(f"\n### Training step, batch {args.batch}: Lightning vs plain PyTorch loop (median of {args.steps} steps "
          f"x {args.rounds} rounds, in turn)\n")
    print("| model | input | plain loop (ms) | Lightning (ms) | overhead |\n|---|---|---|---|---|")
    for name in args.models:
        p, lt = train_steps(name, args.batch, args.steps, args.rounds)
        print(f"| {name} | {MODELS[name][1]} | {p:.0f} | {lt:.0f} | {100 * (lt / p - 1):+.1f}% |", flush=True)


def section_inference(args):
    print("\n### Batch-1 inference settings (median after a warm-up; max |diff| vs fp32 on the Q map, same inputs)\n")
    print("| model | fp32 (ms) | channels_last | bf16 autocast | bf16 + channels_last | torch.compile |\n"
          "|---|---|---|---|---|---|")
    for name in args.models:
        make, s = MODELS[name]
        torch.manual_seed(0)
        net = make()
        base, ref = inference_ms(net, s, repeat=args.repeat)
        cells = []
        for kw in ({"channels_last": True}, {"bf16": True}, {"bf16": True, "channels_last": True}, {"compiled": True}):
            if kw.get("compiled") and name not in args.compile:
                cells.append("not measured (--compile)")
                continue
            try:
                t, out = inference_ms(net, s, repeat=args.repeat, **kw)
                diff = float((out["q"].float() - ref["q"]).abs().max())
                cells.append(f"{t:.1f} ({base / t:.2f}x, diff {diff:.1e})")
            except Exception as e:  # torch.compile needs a C++ toolchain; report, do not hide
                cells.append(f"failed: {type(e).__name__}")
        print(f"| {name} | {base:.1f} | " + " | ".join(cells) + " |", flush=True)


def camera_frame():
    """A 480x640 uint8 RGB image and its depth in metres, as a Kinect-like camera gives them."""
    rng = np.random.default_rng(0)
    return (rng.integers(0, 255, (480, 640, 3), dtype=np.uint8),
            rng.uniform(0.5, 0.8, (480, 640)).astype(np.float32))


def section_planning(args):
    print("\n### Planning time (480x640 RGB-D in, grasps + force out) vs forward time, batch 1\n")
    print("| model | forward (ms) | planning (ms) | ratio |\n|---|---|---|---|")
    rgb, depth = camera_frame()
    for name in args.models:
        make, s = MODELS[name]
        planner = GraspPlanner(make(), output_size=s, device="cpu")   # default settings
        x = [torch.randn(1, c, s, s) for c in (3, 1)]
        planner.plan(rgb, depth)
        forward, plan = [], []
        # the forward pass the planner makes: its layout and, where it picks bf16, its autocast
        with torch.inference_mode(), planner._autocast():
            planner._forward(*x)
            # alternating, so that a shared machine's drift falls on both alike
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                planner._forward(*x)
                t1 = time.perf_counter()
                planner.plan(rgb, depth)
                forward.append(t1 - t0)
                plan.append(time.perf_counter() - t1)
        fwd, pl = 1000 * float(np.median(forward)), 1000 * float(np.median(plan))
        print(f"| {name} | {fwd:.1f} | {pl:.1f} | {pl / fwd:.3f} |", flush=True)


def section_rotations(args):
    print("\n### Planning with the maps averaged over turns of the crop (`test_time_rotations`), batch 1\n")
    print("| model | once (ms) | 2 turns (ms) | 4 turns (ms) | 4 turns / once |\n|---|---|---|---|---|")
    rgb, depth = camera_frame()
    for name in args.models:
        make, s = MODELS[name]
        net = make()
        planners = {n: GraspPlanner(net, output_size=s, device="cpu", test_time_rotations=n) for n in (1, 2, 4)}
        times = {n: [] for n in planners}
        for p in planners.values():
            p.plan(rgb, depth)
        for _ in range(5):              # interleaved: the three share the machine's drift
            for n, p in planners.items():
                t0 = time.perf_counter()
                p.plan(rgb, depth)
                times[n].append(time.perf_counter() - t0)
        ms = {n: float(np.median(t)) * 1000 for n, t in times.items()}
        print(f"| {name} | {ms[1]:.1f} | {ms[2]:.1f} | {ms[4]:.1f} | {ms[4] / ms[1]:.2f} |", flush=True)


def section_memory(args):
    print("\n### Peak memory of one UG-Net training step, 336x336, fp32, CPU (fresh process each)\n")
    print("| batch | activation checkpointing | peak RSS (GB) | step time (s) |\n|---|---|---|---|")
    for b in args.memory_batches:
        for ckpt in (False, True):
            code = MEMORY_STEP % (ckpt, b) + "import resource; print(time.perf_counter() - t0); " \
                "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
            if out.returncode:
                print(f"| {b} | {ckpt} | failed: {out.stderr.strip().splitlines()[-1]} | |", flush=True)
                continue
            secs, rss = out.stdout.strip().splitlines()[-2:]
            print(f"| {b} | {'on' if ckpt else 'off'} | {int(rss) / 1024 ** 2:.2f} | {float(secs):.1f} |", flush=True)


def plain_step_ms(name, batch_size, steps, bf16: bool) -> float:
    """Median plain-loop training step (ms); bf16 = autocast to bfloat16, as Lightning's bf16-mixed."""
    make, s = MODELS[name]
    batch = fake_batch(batch_size, s)
    torch.manual_seed(0)
    module = GraspDetectionModule(make(), log_images=0)
    opt = module.configure_optimizers()
    ctx = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if bf16 else contextlib.nullcontext
    times = []
    for _ in range(steps + 1):
        t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        with ctx():
            loss = module.losses(module(batch["rgb"], batch["depth"]), batch)["total"]
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    return float(np.median(times[1:])) * 1000


def section_precision(args):
    from tvgd.models.precision import choose_precision, resolve
    choice = choose_precision("cpu")
    print(f"\n### fp32 vs bf16 (this CPU's bf16 units: {choice.reason}; the auto column: what precision=auto "
          "picks for each network, training / inference, tvgd.models.precision.BF16_WINS)\n")
    print(f"| model | input | train step fp32, batch {args.batch} (ms) | bf16-mixed (ms) | speed-up | "
          "inference fp32 + channels_last, batch 1 (ms) | bf16 + channels_last (ms) | speed-up | "
          "planning fp32 (ms) | planning bf16 (ms) | auto |\n|---|---|---|---|---|---|---|---|---|---|---|")
    rgb, depth = camera_frame()
    for name in args.models:
        make, s = MODELS[name]
        t32, t16 = (plain_step_ms(name, args.batch, args.steps, bf16) for bf16 in (False, True))
        torch.manual_seed(0)
        net = make()
        i32, _ = inference_ms(net, s, channels_last=True, repeat=args.repeat)
        i16, _ = inference_ms(net, s, bf16=True, channels_last=True, repeat=args.repeat)
        plans = []
        for precision in ("32", "bf16"):
            planner = GraspPlanner(copy.deepcopy(net), output_size=s, device="cpu", precision=precision)
            planner.plan(rgb, depth)
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                planner.plan(rgb, depth)
                times.append(time.perf_counter() - t0)
            plans.append(float(np.median(times)) * 1000)
        network = name.split("_")[0]
        auto = f"{resolve('auto', 'cpu', 'training', network)} / {resolve('auto', 'cpu', 'inference', network)}"
        print(f"| {name} | {s}x{s} | {t32:.0f} | {t16:.0f} | {t32 / t16:.2f}x | {i32:.1f} | {i16:.1f} | "
              f"{i32 / i16:.2f}x | {plans[0]:.1f} | {plans[1]:.1f} | {auto} |", flush=True)


MEMORY_STEP = ("import sys, time; from tvgd.models import UGNet; from tvgd.lit import GraspDetectionModule; "
               "sys.path.insert(0, 'benchmarks'); from networks import fake_batch; "
               "m = GraspDetectionModule(UGNet(force_channels=1, checkpointing=%s)); b = fake_batch(%d, 336); "
               "t0 = time.perf_counter(); m.losses(m(b['rgb'], b['depth']), b)['total'].backward(); ")


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sections", nargs="+",
                    default=["inference", "planning", "train", "memory", "precision", "rotations"])
    ap.add_argument("--models", nargs="+", default=list(MODELS))
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3, help="train: plain loop and Lightning in turn, this many times")
    ap.add_argument("--repeat", type=int, default=5, help="timed inference calls per setting")
    ap.add_argument("--memory-batches", type=int, nargs="+", default=[1, 8])
    # compiling UG-Net with inductor on a 2-core CPU took over 10 minutes: opt in per model
    ap.add_argument("--compile", nargs="*", default=["ggcnn_force", "grconvnet_force"])
    ap.add_argument("--results-name", default="networks", help="benchmarks/results/NAME.json for this run's tables")
    return ap.parse_args()


def main(args: argparse.Namespace) -> None:
    print(f"machine: {machine()}; torch {torch.__version__}, {torch.get_num_threads()} threads")
    for s in args.sections:
        {"train": section_train, "inference": section_inference, "planning": section_planning,
         "memory": section_memory, "precision": section_precision, "rotations": section_rotations}[s](args)


if __name__ == "__main__":
    args = parse_args()
    with recorded(args.results_name):
        main(args)
