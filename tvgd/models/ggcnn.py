"""GG-CNN (Morrison, Corke, Leitner, RSS 2018): a 62 k-parameter fully convolutional network,
300 x 300 depth in, four maps out; the TVGD variant adds a force map."""

from __future__ import annotations

import torch
from torch import nn

from .heads import GraspNet, match_head_input


class GGCNN(GraspNet):
    def __init__(self, inputs: str = "depth", force_channels: int = 0,
                 filters=(32, 16, 8, 8, 16, 32), kernels=(9, 5, 3, 3, 5, 9), strides=(3, 2, 2, 2, 2, 3),
                 depth_gain: float = 1.0, depth_norm: str = "none"):
        super().__init__()
        self.inputs, self.force_channels = inputs, int(force_channels)
        self.set_depth_scaling(depth_gain, depth_norm)
        f, k, s = filters, kernels, strides
        c_in = self.in_channels_for(inputs)
        self.features = nn.Sequential(
            nn.Conv2d(c_in, f[0], k[0], stride=s[0], padding=3), nn.ReLU(inplace=True),
            nn.Conv2d(f[0], f[1], k[1], stride=s[1], padding=2), nn.ReLU(inplace=True),
            nn.Conv2d(f[1], f[2], k[2], stride=s[2], padding=1), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(f[2], f[3], k[3], stride=s[3], padding=1, output_padding=1), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(f[3], f[4], k[4], stride=s[4], padding=2, output_padding=1), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(f[4], f[5], k[5], stride=s[5], padding=3, output_padding=1), nn.ReLU(inplace=True),
        )
        self.make_heads(f[5])

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> dict[str, torch.Tensor]:
        inp = self.select_input(rgb, depth)
        x = match_head_input(self.features(inp), inp.shape[-2:])
        return self.run_heads(x)
