"""``python -m tvgd.models``: model, input size, parameters, forward ms at batch 1 on this machine."""

from __future__ import annotations

import time

import torch

from .registry import NETWORKS, PAPER_INPUT_SIZES, build_network, network_display_name


def forward_ms(net: torch.nn.Module, size: int, repeat: int = 5) -> float:
    rgb, depth = torch.randn(1, 3, size, size), torch.randn(1, 1, size, size)
    net.eval()
    with torch.inference_mode():
        net(rgb, depth)                      # warm-up
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            net(rgb, depth)
            times.append((time.perf_counter() - t0) * 1000)
    return sorted(times)[len(times) // 2]


def main() -> None:
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, fp32, batch 1")
    print("| model | input | parameters | forward (ms) |\n|---|---|---|---|")
    for name in NETWORKS:                     # every registered network, without and with its force head
        size = PAPER_INPUT_SIZES[name]
        for force in (0, 1):
            spec = {"name": name, "force_channels": force}
            net = build_network(spec)
            print(f"| {network_display_name(spec)} | {size}x{size} | {net.n_params:,} | {forward_ms(net, size):.1f} |")


if __name__ == "__main__":
    main()
