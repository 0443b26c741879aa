"""The networks on a GPU, as one short script: training-step and inference speed per precision.

UG-Net + force training steps at 336 x 336, batch 8 (fp32 and bf16-mixed), then batch-1
inference of the three networks (fp32, bf16, channels_last). Prints Markdown tables with the card's name.

    python benchmarks/gpu_check.py [--steps 300]
"""

from __future__ import annotations

import argparse
import time

import torch

from networks import MODELS, fake_batch
from tvgd.lit import GraspDetectionModule


def sync():
    torch.cuda.synchronize()


def train_rate(steps: int, bf16: bool) -> tuple[float, float, float]:
    make, s = MODELS["ugnet_force"]
    module = GraspDetectionModule(make(), log_images=0).cuda()
    opt = module.configure_optimizers()
    batch = {k: v.cuda() for k, v in fake_batch(8, s).items()}
    torch.cuda.reset_peak_memory_stats()
    losses = []
    for i in range(steps + 10):
        if i == 10:                     # after warm-up
            sync()
            t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        with torch.autocast("cuda", dtype=torch.bfloat16, enabled=bf16):
            loss = module.losses(module(batch["rgb"], batch["depth"]), batch)["total"]
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()) if i in (0, steps + 9) else 0.0)
    sync()
    ms = (time.perf_counter() - t0) / steps * 1000
    return ms, torch.cuda.max_memory_allocated() / 1024 ** 3, losses[-1] / losses[0]


def infer_ms(name: str, bf16: bool, channels_last: bool) -> float:
    make, s = MODELS[name]
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    net = make().cuda().eval().to(memory_format=fmt)
    rgb = torch.randn(1, 3, s, s, device="cuda").contiguous(memory_format=fmt)
    depth = torch.randn(1, 1, s, s, device="cuda").contiguous(memory_format=fmt)
    with torch.inference_mode(), torch.autocast("cuda", dtype=torch.bfloat16, enabled=bf16):
        for _ in range(10):
            net(rgb, depth)
        sync()
        t0 = time.perf_counter()
        for _ in range(50):
            net(rgb, depth)
        sync()
    return (time.perf_counter() - t0) / 50 * 1000


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    if not torch.cuda.is_available():
        raise SystemExit("no CUDA device: this script is for a GPU machine")
    print(f"device: {torch.cuda.get_device_name(0)}; torch {torch.__version__}")
    print(f"\n### UG-Net + force training, 336x336, batch 8, {args.steps} steps\n")
    print("| precision | ms / step | samples / s | peak GPU memory (GB) | loss end / start |\n|---|---|---|---|---|")
    for bf16 in (False, True):
        ms, mem, ratio = train_rate(args.steps, bf16)
        print(f"| {'bf16-mixed' if bf16 else 'fp32'} | {ms:.1f} | {8000 / ms:.0f} | {mem:.2f} | {ratio:.3f} |", flush=True)
    print("\n### Batch-1 inference (ms)\n")
    print("| model | fp32 | fp32 channels_last | bf16 | bf16 channels_last |\n|---|---|---|---|---|")
    for name in MODELS:
        cells = [infer_ms(name, b, c) for b, c in ((False, False), (False, True), (True, False), (True, True))]
        print(f"| {name} | " + " | ".join(f"{c:.2f}" for c in cells) + " |", flush=True)


if __name__ == "__main__":
    main()
