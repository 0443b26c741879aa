"""``python -m tvgd.models``: model, input size, parameters, forward ms at batch 1 on this machine."""

from __future__ import annotations

import time

import torch

from . import GGCNN, GRConvNet, UGNet

MODELS = [("ugnet_force", lambda: UGNet(force_channels=1), 336), ("ugnet_rgbd", lambda: UGNet(force_channels=0), 336),
          ("ggcnn", lambda: GGCNN(), 300), ("ggcnn_force", lambda: GGCNN(force_channels=1), 300),
          ("grconvnet", lambda: GRConvNet(), 224), ("grconvnet_force", lambda: GRConvNet(force_channels=1), 224)]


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
    for name, make, size in MODELS:
        net = make()
        print(f"| {name} | {size}x{size} | {net.n_params:,} | {forward_ms(net, size):.1f} |")


if __name__ == "__main__":
    main()
