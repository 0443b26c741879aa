"""GR-ConvNet (Kumra, Joshi, Sahin, IROS 2020): generative residual network, RGB-D 224 x 224,
32 base channels (~1.9 M parameters); the TVGD variant adds a force map."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .heads import GraspNet, match_head_input


class ResidualBlock(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        return self.bn2(self.conv2(y)) + x


class GRConvNet(GraspNet):
    def __init__(self, inputs: str = "rgbd", force_channels: int = 0, channels: int = 32,
                 n_residual: int = 5, dropout: float = 0.0, depth_gain: float = 1.0,
                 depth_norm: str = "none"):
        super().__init__()
        self.inputs, self.force_channels = inputs, int(force_channels)
        self.set_depth_scaling(depth_gain, depth_norm)
        c = channels
        c_in = self.in_channels_for(inputs)

        def block(conv, n):
            return nn.Sequential(conv, nn.BatchNorm2d(n), nn.ReLU(inplace=True))

        self.encoder = nn.Sequential(
            block(nn.Conv2d(c_in, c, 9, stride=1, padding=4), c),
            block(nn.Conv2d(c, 2 * c, 4, stride=2, padding=1), 2 * c),
            block(nn.Conv2d(2 * c, 4 * c, 4, stride=2, padding=1), 4 * c),
        )
        self.residual = nn.Sequential(*[ResidualBlock(4 * c) for _ in range(n_residual)])
        self.decoder = nn.Sequential(
            block(nn.ConvTranspose2d(4 * c, 2 * c, 4, stride=2, padding=1, output_padding=1), 2 * c),
            block(nn.ConvTranspose2d(2 * c, c, 4, stride=2, padding=2, output_padding=1), c),
            nn.ConvTranspose2d(c, c, 9, stride=1, padding=4),
        )
        self.dropout = nn.Dropout(dropout) if dropout > 0 else nn.Identity()
        self.make_heads(c)

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> dict[str, torch.Tensor]:
        inp = self.select_input(rgb, depth)
        x = self.dropout(match_head_input(self.decoder(self.residual(self.encoder(inp))), inp.shape[-2:]))
        return self.run_heads(x)
