import numpy as np
import pytest
import torch

from tvgd.models import GGCNN, GRConvNet, UGNet


@pytest.mark.parametrize("make, size, expected", [
    (lambda f: UGNet(force_channels=f), 336, 4.4e6),
    (lambda f: GGCNN(force_channels=f), 300, 62e3),
    (lambda f: GRConvNet(force_channels=f), 224, 1.9e6),
])
@pytest.mark.parametrize("force", [0, 1])
def test_parameter_counts_and_output_shapes(make, size, expected, force):
    net = make(force)
    assert abs(net.n_params - expected) / expected < 0.05, net.n_params
    net.eval()
    with torch.no_grad():
        out = net(torch.randn(1, 3, size, size), torch.randn(1, 1, size, size))
    keys = {"q", "cos2", "sin2", "width"} | ({"force"} if force else set())
    assert set(out) == keys
    assert all(v.shape == (1, 1, size, size) for v in out.values())


def test_networks_read_their_inputs_only():
    torch.manual_seed(0)
    net = GGCNN(inputs="depth").eval()
    depth = torch.randn(1, 1, 64, 64)
    a = net(torch.randn(1, 3, 64, 64), depth)["q"]
    b = net(torch.randn(1, 3, 64, 64), depth)["q"]
    assert torch.equal(a, b)                       # RGB ignored by a depth network
    ug = UGNet(force_channels=2).eval()
    out = ug(torch.randn(1, 3, 64, 64), torch.randn(1, 1, 64, 64))
    assert out["force"].shape == (1, 2, 64, 64)
    with pytest.raises(ValueError, match="inputs must be"):
        GRConvNet(inputs="thermal")


@pytest.mark.parametrize("make", [lambda **k: GGCNN(inputs="depth", **k), lambda **k: GRConvNet(inputs="rgbd", **k),
                                  lambda **k: UGNet(widths=(8, 8, 8, 8, 8), **k)])
def test_depth_gain_scales_the_depth_channel_only(make):
    """A network with depth_gain g on depth d is the gain-1 network on g * d, RGB untouched."""
    torch.manual_seed(0)
    gained, plain = make(depth_gain=100.0).eval(), make().eval()
    plain.load_state_dict(gained.state_dict())
    rgb, depth = torch.randn(1, 3, 64, 64), 0.01 * torch.randn(1, 1, 64, 64)
    with torch.no_grad():
        a, b = gained(rgb, depth), plain(rgb, 100.0 * depth)
    for k in a:
        torch.testing.assert_close(a[k], b[k])
    with torch.no_grad():                           # and the gain does change what the network sees
        assert not torch.allclose(plain(rgb, depth)["q"], a["q"])
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="depth_gain must be a positive number"):
            make(depth_gain=bad)


def test_peak_depth_norm_makes_a_network_blind_to_the_objects_height_scale():
    """With depth_norm="peak" a crop whose objects stand 1 cm tall reads as the same crop 5 cm
    tall; below the 5 mm floor a crop is not scaled up (sensor noise stays noise)."""
    torch.manual_seed(0)
    net = GGCNN(inputs="depth", depth_norm="peak").eval()
    rgb, low = torch.zeros(2, 3, 64, 64), torch.zeros(2, 1, 64, 64)
    low[0, 0, 10:30, 20:26], low[1, 0, 40:50, 5:40] = 0.01, 0.008
    with torch.no_grad():
        torch.testing.assert_close(net(rgb, low)["q"], net(rgb, 5.0 * low)["q"])
        noise = 0.001 * torch.rand(1, 1, 64, 64)
        torch.testing.assert_close(net.scaled_depth(noise), noise / 0.005)
    with pytest.raises(ValueError, match="depth_norm must be one of"):
        GGCNN(depth_norm="max")


def test_ugnet_checkpointing_matches_plain_training_step():
    torch.manual_seed(0)
    plain = UGNet(force_channels=1)
    ckpt = UGNet(force_channels=1, checkpointing=True)
    ckpt.load_state_dict(plain.state_dict())
    rgb, depth = torch.randn(2, 3, 48, 48), torch.randn(2, 1, 48, 48)
    outs = []
    for net in (plain, ckpt):
        net.train()
        out = net(rgb, depth)
        sum(v.square().mean() for v in out.values()).backward()
        outs.append(out)
    for k in outs[0]:
        torch.testing.assert_close(outs[0][k], outs[1][k])
    g0 = plain.rgb_branch.inc[0].weight.grad
    torch.testing.assert_close(ckpt.rgb_branch.inc[0].weight.grad, g0, rtol=1e-4, atol=1e-6)
    # BatchNorm ran twice under checkpointing; its adjusted momentum gives the same running stats
    torch.testing.assert_close(ckpt.rgb_branch.inc[1].running_mean, plain.rgb_branch.inc[1].running_mean,
                               rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("capability, flags, training, inference", [
    ("AVX2", {"avx2", "fma"}, "32-true", "32"),                          # AMD EPYC: bf16 would be emulated
    ("DEFAULT", set(), "32-true", "32"),
    ("AVX512", {"avx2", "avx512f"}, "32-true", "32"),                    # AVX-512 without bf16 units
    ("AVX512", {"avx2", "avx512f", "avx512_bf16"}, "bf16-mixed", "bf16"),
    ("AVX512", {"avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile"}, "bf16-mixed", "bf16"),
    ("AVX2", {"avx2", "amx_bf16"}, "32-true", "32"),                     # torch not built for AVX-512 here
])
def test_auto_precision_follows_the_cpu_units(capability, flags, training, inference):
    from tvgd.models.precision import choose_precision
    choice = choose_precision("cpu", capability=capability, flags=flags)
    assert (choice.training, choice.inference) == (training, inference)


def test_auto_precision_on_gpus_and_explicit_choices():
    from tvgd.models.precision import choose_precision, resolve
    assert choose_precision("cuda", cuda_bf16=True).training == "bf16-mixed"
    assert choose_precision("cuda", cuda_bf16=False).inference == "32"
    assert resolve("32", "cpu", "inference") == "32" and resolve("bf16-mixed", "cpu", "training") == "bf16-mixed"
    assert resolve("auto", "cpu", "training") in ("bf16-mixed", "32-true")


@pytest.mark.parametrize("unit, network, kind, expected", [
    ("AVX-512 bf16", "ggcnn", "inference", "32"),          # measured slower in bf16 on an AMD EPYC
    ("AVX-512 bf16", "ggcnn", "training", "32-true"),      # and less accurate after the same steps
    ("AVX-512 bf16", "grconvnet", "inference", "bf16"),    # measured faster there
    ("AVX-512 bf16", None, "inference", "bf16"),           # an unknown network: the hardware rule
    ("AMX", "ggcnn", "inference", "bf16"), ("AMX", "ugnet", "training", "bf16-mixed"),
])
def test_auto_precision_is_chosen_per_network_where_it_was_measured(monkeypatch, unit, network, kind, expected):
    from tvgd.models import precision
    monkeypatch.setattr(precision, "choose_precision",
                        lambda device: precision.PrecisionChoice("bf16-mixed", "bf16", unit))
    assert precision.resolve("auto", "cpu", kind, network) == expected


def test_the_planner_resolves_auto_for_its_own_network(monkeypatch):
    from tvgd.models import GGCNN, GRConvNet, precision
    from tvgd.planning import GraspPlanner
    monkeypatch.setattr(precision, "choose_precision",
                        lambda device: precision.PrecisionChoice("bf16-mixed", "bf16", "AVX-512 bf16"))
    assert GraspPlanner(GGCNN(), 64, device="cpu").precision == "32"
    assert GraspPlanner(GRConvNet(), 64, device="cpu").precision == "bf16"


class PeakNet(torch.nn.Module):
    """A tiny network with a clear answer: quality is a blurred copy of the depth bump."""

    def __init__(self):
        super().__init__()
        self.blur = torch.nn.Conv2d(1, 1, 5, padding=2, bias=False)
        torch.nn.init.constant_(self.blur.weight, 1 / 25)

    def forward(self, rgb, depth):
        q = self.blur(-depth)
        ones = torch.ones_like(q)
        return {"q": q / q.amax(), "cos2": ones * 0.5, "sin2": ones * 0.8, "width": ones * 0.3, "force": ones * 0.2}


def test_bf16_inference_finds_the_same_top_grasp_as_fp32():
    from tvgd.planning import GraspPlanner
    rgb = np.full((96, 96, 3), 120, np.uint8)
    depth = np.full((96, 96), 0.70, np.float32)
    yy, xx = np.mgrid[0:96, 0:96]
    depth -= 0.05 * np.exp(-((xx - 60) ** 2 + (yy - 30) ** 2) / 30.0).astype(np.float32)   # an object at (60, 30)
    grasps = {p: GraspPlanner(PeakNet(), output_size=96, width_scale=100.0, precision=p, device="cpu").plan(rgb, depth)[0]
              for p in ("32", "bf16")}
    assert grasps["32"].center == pytest.approx((60, 30), abs=1)
    assert grasps["bf16"].center == pytest.approx(grasps["32"].center, abs=1)
    assert grasps["bf16"].angle == pytest.approx(grasps["32"].angle, abs=0.02)
    assert grasps["bf16"].force == pytest.approx(grasps["32"].force, abs=0.2)


def test_network_specs_match_with_their_defaults_filled_in():
    from tvgd.models.registry import same_network
    old = {"name": "ggcnn", "inputs": "depth", "force_channels": 0}     # a checkpoint made before depth_gain
    assert same_network(old, {**old, "depth_gain": 1.0, "filters": [32, 16, 8, 8, 16, 32]})
    assert not same_network(old, {**old, "depth_gain": 100.0})
    assert not same_network(old, {"name": "grconvnet", "inputs": "depth", "force_channels": 0})
