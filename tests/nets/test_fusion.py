"""Gated fusion starts as its Base; the gait PoseNet's heads, causality and receptive field; legacy checkpoints."""

from __future__ import annotations

import pytest
import torch

from mario_fg.nets.models import ModelConfig, PoseNet, PoseNetV1, TemporalEncoder, build_model, init_from_base
from mario_fg.nets.registry import model_config
from tests.nets.test_models import batch

SMALL = dict(width=8, enc_width=8, fused_width=16, pose_hidden=16)


@pytest.mark.parametrize("sensors", ["pose", "sec-imu", "all"])
@pytest.mark.parametrize("arch", ["tlio", "airio", "ronin", "eqnio"])
def test_gated_fusion_equals_base_at_init(arch: str, sensors: str) -> None:
    torch.manual_seed(0)
    base = build_model(ModelConfig(arch=arch, sensors="base", **SMALL)).eval()
    with torch.no_grad():  # a "trained" Base: weights away from their initial values
        for p in base.parameters():
            p.add_(0.1 * torch.randn_like(p))
    torch.manual_seed(1)
    fused = build_model(ModelConfig(arch=arch, sensors=sensors, **SMALL)).eval()
    copied = init_from_base(fused, base.state_dict())
    assert len(copied) == len(base.state_dict())
    x = batch(arch, sensors)
    out_b, out_f = base({"imu": x["imu"]}), fused(x)
    assert torch.allclose(out_b["mean"], out_f["mean"], atol=1e-6)
    assert torch.allclose(out_b["logstd"], out_f["logstd"], atol=1e-6)
    # the extra inputs are learned in: the zeroed weights on the fused channels get a gradient at
    # once, and after one step the fusion encoders do too
    fused.train()
    inner = fused.inner if arch == "eqnio" else fused
    opt = torch.optim.SGD(fused.parameters(), lr=0.1)
    fused(x)["mean"].square().sum().backward()
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in inner.inputs.encoders.parameters())
    own = fused.state_dict()
    base_shapes = {k if k in own else k.replace("backbone.", "inner.backbone.", 1): v.shape for k, v in base.state_dict().items()}
    widened = {n: p for n, p in fused.named_parameters() if n in base_shapes and p.shape != base_shapes[n]}
    assert len(widened) == 1
    (name, w), = widened.items()
    assert torch.all(w[:, base_shapes[name][1] :] == 0) and w.grad[:, base_shapes[name][1] :].abs().sum() > 0
    opt.step()
    opt.zero_grad()
    fused(x)["mean"].square().sum().backward()
    assert sum(p.grad.abs().sum() for p in inner.inputs.encoders.parameters() if p.grad is not None) > 0


def test_gated_fusion_without_base_weights_changes_output() -> None:
    """Control for the test above: a fused model not initialised from Base does not match it."""
    torch.manual_seed(0)
    base = build_model(ModelConfig(arch="tlio", sensors="base", **SMALL)).eval()
    torch.manual_seed(1)
    fused = build_model(ModelConfig(arch="tlio", sensors="all", **SMALL)).eval()
    x = batch("tlio", "all")
    assert not torch.allclose(base({"imu": x["imu"]})["mean"], fused(x)["mean"], atol=1e-4)


def test_gait_posenet_heads_and_causality() -> None:
    torch.manual_seed(0)
    net = build_model(ModelConfig(arch="posenet", pose_hidden=16)).eval()
    x = torch.randn(2, 9, 300)
    out = net({"pose": x})
    assert out["contact"].shape == (2, 300, 2) and out["foot_vel"].shape == (2, 300, 2, 3)
    assert net.pose_features(x).shape == (2, PoseNet.out_channels, 300)
    y = x.clone()
    y[:, :, 200:] += 1.0
    out2 = net({"pose": y})
    for k in ("pos", "rot6d", "contact", "foot_vel"):
        assert torch.allclose(out[k][:, :200], out2[k][:, :200])
        assert not torch.allclose(out[k][:, 200:], out2[k][:, 200:])


def test_posenet_receptive_field_covers_a_stride() -> None:
    """The dilated encoder alone sees 244 samples (> one stride, ~220 samples at 1.8 steps/s), none after its step."""
    torch.manual_seed(0)
    enc = TemporalEncoder(9, 8).eval()
    x = torch.randn(1, 9, 400, requires_grad=True)
    h = enc(x)
    assert h.shape[-1] == 101
    h[0, :, 99].sum().backward()  # the step that the outputs at samples 396..399 use
    seen = (x.grad.abs().sum(1)[0] > 0).nonzero()[:, 0]
    assert int(seen.max()) == 396 and int(seen.max() - seen.min()) + 1 == 244


def test_legacy_checkpoint_config_builds_v1_posenet() -> None:
    cfg = model_config({"config": {"model": {"arch": "tlio", "sensors": "pose", "fusion": "mid", "width": 8, "enc_width": 8, "fused_width": 16, "pose_hidden": 32}}})
    assert cfg.posenet_arch == "v1" and cfg.fusion == "mid"
    assert isinstance(build_model(cfg).posenet, PoseNetV1)
