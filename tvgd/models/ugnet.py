"""UG-Net (TVGD paper): two U-Net feature branches (RGB and depth), SE channel-attention fusion,
and five prediction blocks F, Q, cos 2phi, sin 2phi, W.

Reading of the paper's description used here: each branch is a U-Net without its final 1x1
classifier ("last layers dropped"); every level's width is a quarter of the original U-Net's
(64-128-256-512-1024 -> 16-32-64-128-256) except the input level, which keeps 64 channels (and
so does its mirror, the last decoder level). This gives ~4.6 M parameters at any input size,
within 5% of the 4.4 M the paper reports; the plain quarter U-Net everywhere would give 3.9 M.

The 64-channel full-resolution layers dominate memory (~1.2 GB of activations per 336 x 336
sample in training). ``checkpointing=True`` recomputes each block in the backward pass instead
(~30% more compute, a third of the memory). Recomputing runs each BatchNorm forward twice per
step, so its momentum m is set to 1 - sqrt(1 - m): two identical updates then equal one.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.utils.checkpoint import checkpoint

from .heads import HEADS, GraspNet


class DoubleConv(nn.Sequential):
    def __init__(self, c_in: int, c_out: int):
        super().__init__(
            nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
            nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        )


class Checkpointed(nn.Module):
    """Mixin: ``self.run(module, *inputs)`` recomputes ``module`` in backward when enabled."""

    checkpointing: bool = False

    def run(self, module, *inputs):
        if self.checkpointing and self.training and torch.is_grad_enabled():
            return checkpoint(module, *inputs, use_reentrant=False)
        return module(*inputs)


class UpStep(nn.Module):
    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.up = nn.ConvTranspose2d(c_in, c_out, 2, stride=2)
        self.conv = DoubleConv(2 * c_out, c_out)

    def forward(self, x, skip):
        x = self.up(x)
        if x.shape[-2:] != skip.shape[-2:]:          # odd sizes: pad to the skip's size
            x = nn.functional.pad(x, (0, skip.shape[-1] - x.shape[-1], 0, skip.shape[-2] - x.shape[-2]))
        return self.conv(torch.cat([skip, x], dim=1))


class UNetFeatures(Checkpointed):
    """U-Net encoder-decoder returning the last decoder features (no classifier)."""

    def __init__(self, c_in: int, widths=(64, 32, 64, 128, 256), checkpointing: bool = False):
        super().__init__()
        self.checkpointing = checkpointing
        self.inc = DoubleConv(c_in, widths[0])
        self.down = nn.ModuleList(
            nn.Sequential(nn.MaxPool2d(2), DoubleConv(a, b)) for a, b in zip(widths[:-1], widths[1:]))
        rev = widths[::-1]
        self.up = nn.ModuleList(UpStep(a, b) for a, b in zip(rev[:-1], rev[1:]))
        self.out_channels = widths[0]

    def forward(self, x):
        skips = [self.run(self.inc, x)]
        for down in self.down:
            skips.append(self.run(down, skips[-1]))
        x = skips.pop()
        for up in self.up:
            x = self.run(up, x, skips.pop())
        return x


class SEFusion(nn.Module):
    """Squeeze-and-excitation over the concatenated branches, then a 1x1 conv halving channels."""

    def __init__(self, channels: int, reduction: int = 4):
        super().__init__()
        self.fc = nn.Sequential(nn.Linear(channels, channels // reduction), nn.ReLU(inplace=True),
                                nn.Linear(channels // reduction, channels), nn.Sigmoid())
        self.project = nn.Conv2d(channels, channels // 2, 1)

    def forward(self, x):
        w = self.fc(x.mean(dim=(2, 3)))
        return self.project(x * w[:, :, None, None])


def prediction_block(c: int, c_out: int = 1) -> nn.Sequential:
    # one row / column of zero padding keeps the 2x2 linear conv at the input resolution
    return nn.Sequential(nn.Conv2d(c, c, 3, padding=1), nn.ReLU(inplace=True),
                         nn.Conv2d(c, c, 3, padding=1), nn.ReLU(inplace=True),
                         nn.ZeroPad2d((0, 1, 0, 1)), nn.Conv2d(c, c_out, 2))


class UGNet(GraspNet, Checkpointed):
    def __init__(self, force_channels: int = 1, widths=(64, 32, 64, 128, 256), se_reduction: int = 4,
                 checkpointing: bool = False, depth_gain: float = 1.0,
                 depth_norm: str = "none"):
        super().__init__()
        self.inputs, self.force_channels = "rgbd", int(force_channels)
        self.set_depth_scaling(depth_gain, depth_norm)
        self.checkpointing = checkpointing
        self.rgb_branch = UNetFeatures(3, tuple(widths), checkpointing)
        self.depth_branch = UNetFeatures(1, tuple(widths), checkpointing)
        c = self.rgb_branch.out_channels
        self.fusion = SEFusion(2 * c, se_reduction)
        self.heads = nn.ModuleDict({h: prediction_block(c) for h in HEADS})
        if self.force_channels:
            self.heads["force"] = prediction_block(c, self.force_channels)
        if checkpointing:
            for m in self.modules():
                if isinstance(m, nn.BatchNorm2d) and m.momentum is not None:
                    m.momentum = 1.0 - (1.0 - m.momentum) ** 0.5

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> dict[str, torch.Tensor]:
        x = self.run(self.fusion, torch.cat([self.rgb_branch(rgb), self.depth_branch(self.scaled_depth(depth))], dim=1))
        return {name: self.run(head, x) for name, head in self.heads.items()}
