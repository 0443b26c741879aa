"""Does torch.compile (inductor) or channels_last speed up a training step? GG-CNN + F and
GR-ConvNet + F at the papers' sizes, side by side in one run.

    python benchmarks/compile.py [--steps 50] [--models ggcnn_force grconvnet_force] [--batch 8] [--results-name compile]

Each variant trains the same network from the same seed on the same sequence of batches: eager
fp32, channels_last fp32, torch.compile fp32, both together, and, where the CPU has bf16 units (AMX or
AVX-512 bf16), the same in bf16 autocast. Per variant: the median step after the first
(compiling happens in the first), the first step's time, the speed-up over eager, and how far
its loss curve strays from eager's (largest relative difference over the steps). A variant is
worth adopting where it is >= 1.3x faster with the same curve (within 1e-3 in fp32, bf16 noise
in bf16). The last table is where an eager step's time goes (torch.profiler, top five operators
by self CPU time).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from _machine import cpu_flags, machine, recorded
from networks import MODELS, fake_batch      # the networks, sizes and batches of the other network benchmarks

from tvgd.lit import GraspDetectionModule


def batches(n: int, batch: int, size: int):
    """``n`` seeded random training batches of the right shapes (the step's cost does not depend
    on the values; the loss curves compare like with like)."""
    return [fake_batch(batch, size, seed=k) for k in range(n)]


def run(name: str, data: list, channels_last: bool, compiled: bool, bf16: bool) -> dict:
    torch.manual_seed(0)
    module = GraspDetectionModule(MODELS[name][0](), log_images=0, channels_last=channels_last)
    if compiled:
        module.net.compile()                     # in place, as trainer.compile does
    opt = module.configure_optimizers()
    times, losses = [], []
    for b in data:
        t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = module.losses(module(b["rgb"], b["depth"]), b)["total"]
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
        losses.append(float(loss))
    return {"first_s": times[0], "step_ms": 1000 * float(np.median(times[1:])), "losses": np.array(losses)}


def profile(name: str, data: list) -> list[tuple[str, float]]:
    from torch.profiler import ProfilerActivity, profile as torch_profile
    torch.manual_seed(0)
    module = GraspDetectionModule(MODELS[name][0](), log_images=0)
    opt = module.configure_optimizers()
    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        for b in data[:3]:
            opt.zero_grad(set_to_none=True)
            module.losses(module(b["rgb"], b["depth"]), b)["total"].backward()
            opt.step()
    events = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)[:5]
    total = sum(e.self_cpu_time_total for e in prof.key_averages())
    return [(e.key, 100 * e.self_cpu_time_total / total) for e in events]


def arguments() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="+", default=["ggcnn_force", "grconvnet_force"])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--results-name", default="compile",
                    help="benchmarks/results/NAME.json for this run's tables (one per machine kept)")
    return ap.parse_args()


def main(a: argparse.Namespace) -> None:
    bf16_units = bool({"amx_bf16", "avx512_bf16"} & cpu_flags())
    print(f"Machine: {machine()}; torch {torch.__version__}, {torch.get_num_threads()} threads; "
          f"{a.steps} steps, batch {a.batch}\n")
    variants = [("eager fp32", False, False, False), ("channels_last fp32", True, False, False),
                ("torch.compile fp32", False, True, False), ("channels_last + torch.compile fp32", True, True, False)]
    if bf16_units:
        variants += [("eager bf16", False, False, True), ("torch.compile bf16", False, True, True)]
    lines = ["| network (px) | variant | median step (ms) | first step (s) | speed-up | loss curve vs eager (max rel. diff) |",
             "|---|---|---|---|---|---|"]
    for name in a.models:
        size = MODELS[name][1]
        data = batches(a.steps, a.batch, size)
        results = {label: run(name, data, cl, comp, bf) for label, cl, comp, bf in variants}
        base = results["eager fp32"]
        for label, r in results.items():
            diff = float(np.max(np.abs(r["losses"] - base["losses"]) / np.abs(base["losses"])))
            lines.append(f"| {name} ({size}) | {label} | {r['step_ms']:.0f} | {r['first_s']:.1f} | "
                         f"{base['step_ms'] / r['step_ms']:.2f}x | {diff:.1e} |")
    if not bf16_units:
        lines.append("\n(no bf16 rows: this CPU has neither AMX nor AVX-512 bf16, and emulated bf16 is many times "
                     "slower)")
    print("\n".join(lines) + "\n")
    rows = ["| network | operator | share of the eager step's self CPU time |", "|---|---|---|"]
    for name in a.models:
        rows += [f"| {name} | `{op}` | {share:.0f}% |"
                 for op, share in profile(name, batches(3, a.batch, MODELS[name][1]))]
    print("\n".join(rows) + "\n")


if __name__ == "__main__":
    args = arguments()
    with recorded(args.results_name):
        main(args)
