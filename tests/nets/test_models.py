"""Shapes of every network x sensor set, 6D round trip, EqNIO equivariance, fusion ablations."""

from __future__ import annotations

import math

import pytest
import torch

from mario_fg.nets.models import (
    ARCHS,
    SENSOR_SETS,
    EqNIO,
    ModelConfig,
    PoseNet,
    build_model,
    stream_channels,
)
from mario_fg.nets.rotations import matrix_to_6d, rot_z, rotate_xy, sixd_to_matrix

LENGTH = {"tlio": 200, "eqnio": 200, "ronin": 200, "airio": 1000}


def batch(arch: str, sensors: str, b: int = 2, length: int | None = None, dtype=torch.float32) -> dict[str, torch.Tensor]:
    n = length or LENGTH[arch]
    ch = stream_channels(arch)
    g = torch.Generator().manual_seed(0)
    return {k: torch.randn(b, ch[k], n, generator=g, dtype=dtype) for k in SENSOR_SETS[sensors]}


@pytest.mark.parametrize("sensors", list(SENSOR_SETS))
@pytest.mark.parametrize("arch", [a for a in ARCHS if a != "posenet"])
def test_backbone_shapes(arch: str, sensors: str) -> None:
    torch.manual_seed(0)
    model = build_model(ModelConfig(arch=arch, sensors=sensors, width=8, enc_width=8, fused_width=16, pose_hidden=16))
    out = model(batch(arch, sensors))
    expect = (2, 112, 3) if arch == "airio" else (2, 3)
    assert out["mean"].shape == expect and out["logstd"].shape == expect
    assert torch.isfinite(out["mean"]).all()
    if arch == "eqnio":
        assert out["yaw"].shape == (2,)


@pytest.mark.parametrize("fusion", ["early", "xattn"])
def test_fusion_ablations(fusion: str) -> None:
    model = build_model(ModelConfig(arch="tlio", sensors="all", fusion=fusion, width=8, enc_width=8, fused_width=16, pose_hidden=16))
    assert model(batch("tlio", "all"))["mean"].shape == (2, 3)
    if fusion == "early":
        assert model.inputs.out_channels == 6 + 6 + 1 + 2 + PoseNet.out_channels


def test_posenet_shapes_and_causality() -> None:
    torch.manual_seed(0)
    net = build_model(ModelConfig(arch="posenet", pose_hidden=16)).eval()
    x = torch.randn(2, 9, 100)
    out = net({"pose": x})
    assert out["pos"].shape == (2, 100, 9, 3) and out["rot6d"].shape == (2, 100, 9, 6)
    y = x.clone()
    y[:, :, 60:] += 1.0
    out2 = net({"pose": y})
    assert torch.allclose(out["rot6d"][:, :60], out2["rot6d"][:, :60])
    assert not torch.allclose(out["rot6d"][:, 60:], out2["rot6d"][:, 60:])


@pytest.mark.parametrize("arch", ["gait", "v1"])
def test_posenet_without_rotations_gives_the_same_gait_heads(arch: str) -> None:
    torch.manual_seed(0)
    net = build_model(ModelConfig(arch="posenet", posenet_arch=arch, pose_hidden=16)).eval()
    x = torch.randn(2, 9, 100)
    full, lean = net({"pose": x}), net({"pose": x}, rotations=False)
    assert set(full) - set(lean) == {"rot6d"}
    for k in lean:
        assert torch.equal(full[k], lean[k])


def test_frozen_posenet_gets_no_gradient() -> None:
    model = build_model(ModelConfig(arch="tlio", sensors="pose", width=8, enc_width=8, fused_width=16, pose_hidden=16)).train()
    model(batch("tlio", "pose"))["mean"].sum().backward()
    assert all(p.grad is None for p in model.posenet.parameters())
    assert not model.posenet.training


def test_6d_round_trip() -> None:
    g = torch.Generator().manual_seed(1)
    q = torch.randn(500, 4, generator=g, dtype=torch.float64)
    q = q / q.norm(dim=1, keepdim=True)
    w, x, y, z = q.unbind(1)
    R = torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], dim=1).reshape(-1, 3, 3)
    six = matrix_to_6d(R)
    assert torch.allclose(six[:, :3], R[:, :, 0]) and torch.allclose(six[:, 3:], R[:, :, 1])
    assert torch.allclose(sixd_to_matrix(six), R, atol=1e-12)
    noisy = sixd_to_matrix(six + 0.1 * torch.randn(six.shape, generator=g, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand_as(noisy)
    assert torch.allclose(noisy.transpose(1, 2) @ noisy, eye, atol=1e-12)
    assert torch.allclose(torch.linalg.det(noisy), torch.ones(len(noisy), dtype=torch.float64))


def test_rotate_xy_matches_rot_z() -> None:
    yaw = torch.tensor([0.3, -2.0], dtype=torch.float64)
    v = torch.randn(2, 3, dtype=torch.float64)
    assert torch.allclose(rotate_xy(v, yaw), (rot_z(yaw) @ v[..., None])[..., 0])


@pytest.mark.parametrize("sensors", ["base", "all"])
def test_eqnio_equivariance(sensors: str) -> None:
    """Yawing the vector streams of the window by phi yaws the displacement by phi, sigma unchanged."""
    torch.manual_seed(0)
    model = build_model(ModelConfig(arch="eqnio", sensors=sensors, width=8, enc_width=8, fused_width=16, pose_hidden=16)).double().eval()
    x = batch("eqnio", sensors, b=3, dtype=torch.float64)
    phi = torch.tensor([0.7, -2.5, math.pi / 2], dtype=torch.float64)
    out = model(x)
    out_rot = model(EqNIO.rotate_streams(x, phi))
    assert torch.allclose(out_rot["mean"], rotate_xy(out["mean"], phi), atol=1e-9)
    assert torch.allclose(out_rot["logstd"], out["logstd"], atol=1e-9)
    assert torch.allclose(torch.remainder(out_rot["yaw"] - out["yaw"] - phi + math.pi, 2 * math.pi) - math.pi, torch.zeros(3, dtype=torch.float64), atol=1e-9)
    assert not torch.allclose(out_rot["mean"], out["mean"], atol=1e-3)
