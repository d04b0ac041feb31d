"""Each loss on a hand-computed example."""

from __future__ import annotations

import math

import torch

from mario_fg.nets.losses import airio_loss, gaussian_nll, posenet_loss, tlio_loss


def test_gaussian_nll_hand() -> None:
    mean = torch.tensor([[0.0, 0.0, 0.0]])
    target = torch.tensor([[1.0, 2.0, 0.0]])
    logstd = torch.tensor([[0.0, math.log(2.0), 0.0]])
    # 0.5 * (1 + 1 + 0) + (0 + log 2 + 0)
    assert math.isclose(float(gaussian_nll(mean, logstd, target)), 1.0 + math.log(2.0), rel_tol=1e-6)


def test_gaussian_nll_clamps_logstd() -> None:
    mean, target = torch.zeros(1, 3), torch.zeros(1, 3)
    assert math.isclose(float(gaussian_nll(mean, torch.full((1, 3), -50.0), target)), -15.0, rel_tol=1e-6)


def test_gaussian_nll_canonical_frame() -> None:
    """EqNIO: sigma diagonal in a frame yawed by 90 deg, so an x error meets the y sigma."""
    mean, target = torch.zeros(1, 3), torch.tensor([[1.0, 0.0, 0.0]])
    logstd = torch.tensor([[0.0, math.log(2.0), 0.0]])
    got = float(gaussian_nll(mean, logstd, target, yaw=torch.tensor([math.pi / 2])))
    assert math.isclose(got, 0.5 * 0.25 + math.log(2.0), rel_tol=1e-6)


def test_tlio_loss_warmup_is_mse() -> None:
    out = {"mean": torch.tensor([[1.0, 0.0, 0.0]]), "logstd": torch.zeros(1, 3)}
    target = torch.tensor([[0.0, 0.0, 3.0]])
    assert math.isclose(float(tlio_loss(out, target, use_nll=False)), (1.0 + 9.0) / 3.0, rel_tol=1e-6)
    assert math.isclose(float(tlio_loss(out, target, use_nll=True)), 0.5 * 10.0, rel_tol=1e-6)


def test_airio_loss_hand() -> None:
    out = {"mean": torch.tensor([[[0.0, 0.0, 0.0]]]), "logstd": torch.zeros(1, 1, 3)}
    target = torch.tensor([[[0.001, 0.1, 0.0]]])
    huber = (0.5 * 0.001**2 + 0.005 * (0.1 - 0.0025) + 0.0) / 3.0
    nll = 0.5 * (0.001**2 + 0.1**2)
    assert math.isclose(float(airio_loss(out, target)), 100.0 * huber + 1e-4 * nll, rel_tol=1e-5)


def test_posenet_loss_hand() -> None:
    pos_gt = torch.zeros(1, 2, 9, 3)
    rot_gt = torch.zeros(1, 2, 9, 6)
    pos = pos_gt.clone()
    pos[0, :, 0, 0] = 0.1
    rot = rot_gt.clone()
    rot[0, 1, 0, 0] = 0.01
    total, parts = posenet_loss(pos, rot, pos_gt, rot_gt)
    l_pos = 2 * 0.01 / (2 * 9 * 3)
    l_ang = 0.0001 / (2 * 9 * 6)
    l_vel = 0.005 * (0.01 - 0.0025) / (9 * 6)  # one step difference of 0.01 > delta: linear branch
    assert math.isclose(float(parts["pos"]), l_pos, rel_tol=1e-5)
    assert math.isclose(float(parts["ang"]), l_ang, rel_tol=1e-5)
    assert math.isclose(float(parts["vel"]), l_vel, rel_tol=1e-5)
    assert math.isclose(float(total), 0.05 * l_pos + 0.05 * l_ang + l_vel, rel_tol=1e-5)


def test_mse_sigma_loss_trains_sigma_without_pulling_the_mean() -> None:
    import torch as _t

    from mario_fg.nets.losses import mse, mse_sigma_loss

    g = _t.Generator().manual_seed(0)
    mean = _t.randn(8, 3, generator=g, requires_grad=True)
    logstd = _t.randn(8, 3, generator=g, requires_grad=True)
    target = _t.randn(8, 3, generator=g)
    mse_sigma_loss({"mean": mean, "logstd": logstd}, target).backward()
    mean2 = mean.detach().clone().requires_grad_(True)
    mse(mean2, target).backward()
    assert _t.allclose(mean.grad, mean2.grad)
    assert logstd.grad.abs().sum() > 0
