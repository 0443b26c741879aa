"""Output conventions shared by the grasp networks."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from ..errors import SettingsError

HEADS = ("q", "cos2", "sin2", "width")
DEPTH_NORMS = ("none", "peak")
PEAK_FLOOR_M = 0.005          # depth_norm="peak" never scales a crop's depth up by more than 1 / 5 mm


class GraspNet(nn.Module):
    """Base class: ``forward(rgb, depth)`` returns a dict of (B, 1, H, W) maps ``q``, ``cos2``,
    ``sin2``, ``width`` and, when ``force_channels > 0``, ``force`` (B, force_channels, H, W).

    ``inputs`` says which images the network reads ("depth", "rgb" or "rgbd"); the others are
    ignored, so every network is called the same way.

    ``depth_gain`` multiplies the normalised depth channel (metres minus the image's mean) before
    the first layer. The published networks take it in metres (gain 1), where a camera's range
    varies by tenths of a metre over a crop; the height above the table varies by millimetres
    (a simulated crop's standard deviation is about 9 mm), so its signal starts some 50 times
    below the first layer's biases and a short training hardly lifts it. A gain of 100 brings
    it to about unit scale. ``depth_norm="peak"`` instead divides each image's depth channel by
    its 99.5th percentile of |depth| (at least 5 mm): heights in units of the crop's tallest
    object, so an object 1 cm tall reads as one 5 cm tall. Both are constructor arguments, so
    the checkpoint's network spec keeps them and the planner applies them without being told.
    """

    inputs: str = "rgbd"
    force_channels: int = 0
    depth_gain: float = 1.0
    depth_norm: str = "none"

    def set_depth_scaling(self, depth_gain: float, depth_norm: str = "none") -> None:
        depth_gain = float(depth_gain)
        if not (depth_gain > 0 and depth_gain < float("inf")):
            raise SettingsError(f"depth_gain must be a positive number, got {depth_gain!r}")
        if depth_norm not in DEPTH_NORMS:
            raise SettingsError(f"depth_norm must be one of {DEPTH_NORMS}, got {depth_norm!r}")
        self.depth_gain, self.depth_norm = depth_gain, depth_norm

    def scaled_depth(self, depth: torch.Tensor) -> torch.Tensor:
        if self.depth_norm == "peak":
            peak = torch.quantile(depth.detach().flatten(1).abs().float(), 0.995, dim=1).clamp_min(PEAK_FLOOR_M)
            depth = depth / peak.to(depth.dtype).view(-1, 1, 1, 1)
        return depth if self.depth_gain == 1.0 else depth * self.depth_gain

    def select_input(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        if self.inputs == "depth":
            return self.scaled_depth(depth)
        if self.inputs == "rgb":
            return rgb
        return torch.cat([self.scaled_depth(depth), rgb], dim=1)

    @staticmethod
    def in_channels_for(inputs: str) -> int:
        try:
            return {"depth": 1, "rgb": 3, "rgbd": 4}[inputs]
        except KeyError:
            raise SettingsError(f"inputs must be 'depth', 'rgb' or 'rgbd', got {inputs!r}") from None

    @property
    def n_params(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def make_heads(self, channels: int) -> None:
        """The 2x2 convolution heads of GG-CNN and GR-ConvNet: one map per head in ``HEADS`` and,
        with ``force_channels``, the force map; then Xavier-uniform weights on every convolution,
        as both papers initialise them."""
        self.heads = nn.ModuleDict({h: nn.Conv2d(channels, 1, kernel_size=2) for h in HEADS})
        if self.force_channels:
            self.heads["force"] = nn.Conv2d(channels, self.force_channels, kernel_size=2)
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.xavier_uniform_(m.weight, gain=1)

    def start_force_at(self, target: float) -> None:
        """Set the force head's output bias so that an untrained head predicts ``target`` (a
        network target, (U - 2.5) / 2.5) everywhere: a few training steps then refine a force of
        the right size instead of first walking there from 0 (2.5 V, about 20 N)."""
        last = [m for m in self.heads["force"].modules() if isinstance(m, nn.Conv2d)][-1]
        with torch.no_grad():
            last.bias.fill_(float(target))

    def run_heads(self, features: torch.Tensor) -> dict[str, torch.Tensor]:
        return {name: head(features) for name, head in self.heads.items()}


def match_head_input(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Features for the 2x2 heads must be one pixel larger than the input. The published layer
    arithmetic gives that exactly at the papers' sizes (GG-CNN 300, GR-ConvNet 224); at other
    sizes the features are resized bilinearly."""
    target = (size[0] + 1, size[1] + 1)
    if x.shape[-2:] == target:
        return x
    return F.interpolate(x, size=target, mode="bilinear", align_corners=False)
