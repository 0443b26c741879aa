"""Test-time rotation averaging (tvgd.models.rotations, GraspPlanner(test_time_rotations=4))."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from tvgd.errors import SettingsError
from tvgd.models import GGCNN
from tvgd.models.rotations import quarter_turns, rotation_averaged
from tvgd.planning import GraspPlanner


def turned(maps: dict, k: int) -> dict:
    """Maps of an input turned by k quarter turns, as an equivariant network gives them."""
    return {n: (-1) ** (k * (n in ("cos2", "sin2"))) * torch.rot90(v, k, dims=(-2, -1)) for n, v in maps.items()}


def test_averaged_maps_turn_with_the_input_whatever_the_network():
    torch.manual_seed(0)
    net = GGCNN(inputs="rgbd").eval()
    rgb, depth = torch.randn(2, 3, 60, 60), torch.randn(2, 1, 60, 60)
    with torch.no_grad():
        plain, plain_turned = net(rgb, depth), net(torch.rot90(rgb, 1, (-2, -1)), torch.rot90(depth, 1, (-2, -1)))
        four = rotation_averaged(net, rgb, depth, 4)
        four_turned = rotation_averaged(net, torch.rot90(rgb, 1, (-2, -1)), torch.rot90(depth, 1, (-2, -1)), 4)
        half = rotation_averaged(net, rgb, depth, 2)
        half_turned = rotation_averaged(net, torch.rot90(rgb, 2, (-2, -1)), torch.rot90(depth, 2, (-2, -1)), 2)
    for name in ("q", "cos2", "sin2", "width"):
        # a trained-from-nothing network is not equivariant: the property below is the averaging's
        assert not torch.allclose(turned(plain, 1)[name], plain_turned[name], atol=1e-3)
        assert torch.allclose(turned(four, 1)[name], four_turned[name], atol=1e-5), name
        assert torch.allclose(turned(half, 2)[name], half_turned[name], atol=1e-5), name
    with torch.no_grad():
        once = rotation_averaged(net, rgb, depth, 1)
    assert all(torch.equal(once[n], plain[n]) for n in plain) and quarter_turns(2) == (0, 2)


class OrientationNet(torch.nn.Module):
    """Quality from the depth bump; the grasp across the local structure of the depth (its
    structure tensor: an exactly rotation-equivariant answer), plus a constant ``bias`` on the
    cos 2theta map, the kind of orientation preference a network learns from its training set."""

    def __init__(self, bias: float = 0.0):
        super().__init__()
        self.bias = bias

    def forward(self, rgb, depth):
        d = -depth
        kx = torch.tensor([[0.0, 0, 0], [-0.5, 0, 0.5], [0, 0, 0]])[None, None]
        gx, gy = F.conv2d(d, kx, padding=1), F.conv2d(d, kx.transpose(-1, -2), padding=1)
        blur = lambda x: F.avg_pool2d(x, 15, stride=1, padding=7)            # noqa: E731
        jxx, jyy, jxy = blur(gx * gx), blur(gy * gy), blur(gx * gy)
        norm = jxx + jyy + 1e-12
        q = blur(d - d.amin())
        return {"q": q / q.amax(), "cos2": (jxx - jyy) / norm + self.bias, "sin2": -2 * jxy / norm,
                "width": torch.full_like(q, 0.3)}


def bar_scene():
    """A bar 40 px long along the image's x axis and 12 px wide: the grasp opens across it (90 degrees)."""
    depth = np.full((96, 96), 0.70, np.float32)
    depth[42:54, 28:68] -= 0.03
    return np.full((96, 96, 3), 120, np.uint8), depth


def test_the_planner_keeps_an_equivariant_answer_and_cancels_an_orientation_bias():
    rgb, depth = bar_scene()

    def top(net, n):
        return GraspPlanner(net, output_size=96, width_scale=100.0, device="cpu", precision="32",
                            test_time_rotations=n).plan(rgb, depth)[0]
    def on_the_bar(g):
        return 28 <= g.center[0] <= 68 and 42 <= g.center[1] <= 54
    across, same = top(OrientationNet(), 1), top(OrientationNet(), 4)
    assert on_the_bar(across) and abs(np.cos(across.angle)) < 0.05
    assert on_the_bar(same) and abs(np.cos(same.angle)) < 0.05
    # the bias turns the plain network's grasp along the bar; the quarter turns cancel it
    assert abs(np.cos(top(OrientationNet(bias=1.5), 1).angle)) > 0.95
    assert abs(np.cos(top(OrientationNet(bias=1.5), 4).angle)) < 0.05


def test_a_rotation_count_other_than_1_2_or_4_is_refused_in_one_line():
    with pytest.raises(SettingsError, match=r"test_time_rotations must be one of \[1, 2, 4\].*got 3"):
        GraspPlanner(OrientationNet(), output_size=96, device="cpu", test_time_rotations=3)
    with pytest.raises(SettingsError, match="square crops"):
        rotation_averaged(OrientationNet(), torch.zeros(1, 3, 32, 48), torch.zeros(1, 1, 32, 48), 4)
