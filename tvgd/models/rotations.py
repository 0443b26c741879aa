"""Test-time rotation averaging: the network's maps averaged over its input crop turned by
quarter turns, each output turned back.

A grasp at angle theta in a crop turned by 90 degrees is at theta + 90 there, so its doubled angle
is 2 theta + 180: the turned-back cos 2theta and sin 2theta maps of an odd number of quarter
turns change sign; a half turn leaves them as they are. Quarter turns of a square crop move
pixels exactly (no interpolation). Over all four, the average is exactly rotation-equivariant
whatever the network learnt, which a depth network trained on a few hundred rotated images is
not (its angle error, not its place, is what misses most real Cornell objects:
benchmarks/README.md).
"""

from __future__ import annotations

import torch

from ..errors import SettingsError

TEST_TIME_ROTATIONS = (1, 2, 4)      # 1: the network once, as published; 2: 0 and 180 degrees; 4: quarter turns
ANGLE_MAPS = ("cos2", "sin2")


def check_test_time_rotations(n) -> int:
    if n not in TEST_TIME_ROTATIONS or isinstance(n, bool):
        raise SettingsError(f"test_time_rotations must be one of {list(TEST_TIME_ROTATIONS)} (1: off; 4: the crop "
                            f"turned by 0, 90, 180 and 270 degrees), got {n!r}")
    return int(n)


def quarter_turns(n: int) -> tuple[int, ...]:
    """The quarter turns of ``n`` test-time rotations: 1 -> (0,), 2 -> (0, 2), 4 -> (0, 1, 2, 3)."""
    n = check_test_time_rotations(n)
    return tuple(range(0, 4, 4 // n))


def rotation_averaged(forward, rgb: torch.Tensor, depth: torch.Tensor, n: int) -> dict[str, torch.Tensor]:
    """``forward(rgb, depth)`` (B, C, S, S) inputs -> maps, averaged over ``n`` turns of the crops.
    The turns run as one batch of n x B images. ``n=1`` is ``forward`` itself."""
    turns = quarter_turns(n)
    if len(turns) == 1:
        return forward(rgb, depth)
    if rgb.shape[-1] != rgb.shape[-2]:
        raise SettingsError(f"test-time rotations need square crops, got {rgb.shape[-1]}x{rgb.shape[-2]}")
    b = rgb.shape[0]
    out = forward(torch.cat([torch.rot90(rgb, k, dims=(-2, -1)) for k in turns]),
                  torch.cat([torch.rot90(depth, k, dims=(-2, -1)) for k in turns]))
    averaged = {}
    for name, maps in out.items():
        back = [torch.rot90(maps[i * b:(i + 1) * b].float(), -k, dims=(-2, -1)) for i, k in enumerate(turns)]
        if name in ANGLE_MAPS:
            back = [-m if k % 2 else m for m, k in zip(back, turns)]
        averaged[name] = torch.stack(back).mean(0)
    return averaged
