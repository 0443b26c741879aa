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
