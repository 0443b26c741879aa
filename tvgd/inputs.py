"""The one normalisation of network inputs, shared by training, evaluation and the planner."""

from __future__ import annotations

import torch


def normalise_inputs(rgb: torch.Tensor, depth: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """uint8 RGB ``(B, 3, H, W)`` and depth in metres ``(B, 1, H, W)`` -> float32 network inputs:
    RGB scaled to [0, 1] minus its per-image mean; depth minus its per-image mean, clipped to
    [-1, 1]. Runs on whatever device the tensors are on."""
    x = rgb.float().div_(255.0)
    x = x.sub_(x.mean(dim=(1, 2, 3), keepdim=True))
    d = depth.float()
    d = d.sub(d.mean(dim=(1, 2, 3), keepdim=True)).clamp_(-1.0, 1.0)
    return x, d
