"""Training losses of the networks (paper section 3, docs/networks.md).

All reductions are means over batch, time and components unless stated. Units follow the
targets: displacement m, velocity m/s, joint positions m, 6D rotations unitless.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mario_fg.nets.rotations import rotate_xy

GAIT_WARMUP = 50
"""Samples at the start of a PoseNet training window left out of the gait PoseNet's loss."""


def gait_warmup(length: int) -> int:
    """Warm-up samples left out of a window of ``length``: :data:`GAIT_WARMUP`, at most half the window."""
    return min(GAIT_WARMUP, length // 2)


LOGSTD_MIN = -5.0
LOGSTD_MAX = 3.0
"""Clamp of the predicted log standard deviation (sigma from 6.7e-3 to 20 in target units)."""


def gaussian_nll(mean: torch.Tensor, logstd: torch.Tensor, target: torch.Tensor, yaw: torch.Tensor | None = None) -> torch.Tensor:
    """Negative log-likelihood (without the constant) of a diagonal Gaussian, mean over samples.

    Per 3-vector: 0.5 * sum(((t - m) / sigma)^2) + sum(log sigma), log sigma clamped. With ``yaw``
    (B,) (EqNIO) the diagonal lives in the canonical frame: the residual is rotated by -yaw first,
    i.e. the covariance in the output frame is R_z(yaw) diag(sigma^2) R_z(yaw)^T.
    """
    logstd = logstd.clamp(LOGSTD_MIN, LOGSTD_MAX)
    err = target - mean
    if yaw is not None:
        err = rotate_xy(err, -yaw)
    return (0.5 * (err * torch.exp(-logstd)) ** 2 + logstd).sum(-1).mean()


def mse(mean: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared error over all elements."""
    return F.mse_loss(mean, target)


def tlio_loss(out: dict[str, torch.Tensor], target: torch.Tensor, use_nll: bool) -> torch.Tensor:
    """TLIO / EqNIO / RoNIN: MSE during the warm-up, then Gaussian NLL (docs/networks.md)."""
    if not use_nll:
        return mse(out["mean"], target)
    return gaussian_nll(out["mean"], out["logstd"], target, out.get("yaw"))


SIGMA_WEIGHT = 0.01
"""Weight of the sigma head's NLL in :func:`mse_sigma_loss`."""


def mse_sigma_loss(out: dict[str, torch.Tensor], target: torch.Tensor) -> torch.Tensor:
    """TLIO / EqNIO / RoNIN with one loss throughout: MSE on the mean, plus ``SIGMA_WEIGHT`` x the
    Gaussian NLL with the mean (and EqNIO's frame) detached, which trains only the log-sigma head
    to the residuals (the learned factors' covariance) without pulling on the mean."""
    yaw = out.get("yaw")
    nll = gaussian_nll(out["mean"].detach(), out["logstd"], target, None if yaw is None else yaw.detach())
    return mse(out["mean"], target) + SIGMA_WEIGHT * nll


def airio_loss(out: dict[str, torch.Tensor], target: torch.Tensor, use_nll: bool = True) -> torch.Tensor:
    """AirIO: 100 * Huber(delta = 0.005) on body velocity + 1e-4 * NLL (docs/networks.md)."""
    loss = 100.0 * F.huber_loss(out["mean"], target, delta=0.005)
    if use_nll:
        loss = loss + 1e-4 * gaussian_nll(out["mean"], out["logstd"], target)
    return loss


def posenet_loss(
    pos: torch.Tensor, rot6d: torch.Tensor, pos_gt: torch.Tensor, rot6d_gt: torch.Tensor
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Paper's PoseNet loss: 0.05 * L2(joint pos) + 0.05 * L2(6D) + 1 * Huber(0.005)(joint-angle velocity).

    ``pos`` (B,T,9,3) m, ``rot6d`` (B,T,9,6). "L2" is the mean squared error; the joint-angle
    velocity is the per-step difference of the 6D vectors along T (per 5 ms step at 200 Hz).
    Returns the total and its parts.
    """
    l_pos = F.mse_loss(pos, pos_gt)
    l_ang = F.mse_loss(rot6d, rot6d_gt)
    l_vel = F.huber_loss(rot6d.diff(dim=1), rot6d_gt.diff(dim=1), delta=0.005)
    total = 0.05 * l_pos + 0.05 * l_ang + l_vel
    return total, {"pos": l_pos.detach(), "ang": l_ang.detach(), "vel": l_vel.detach()}


def gait_posenet_loss(out: dict[str, torch.Tensor], target: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Gait PoseNet: 10 * MSE(joint positions, m) + MSE(6D) + Huber(0.005)(6D per-step differences)
    + MSE(foot velocity relative to the device, m/s) + BCE(foot contact). The first
    :func:`gait_warmup` samples of each window (the recurrent state settling) are left out."""
    sl = slice(gait_warmup(out["pos"].shape[1]), None)
    l_pos = F.mse_loss(out["pos"][:, sl], target["pos"][:, sl])
    l_ang = F.mse_loss(out["rot6d"][:, sl], target["rot6d"][:, sl])
    l_vel = F.huber_loss(out["rot6d"][:, sl].diff(dim=1), target["rot6d"][:, sl].diff(dim=1), delta=0.005)
    l_foot = F.mse_loss(out["foot_vel"][:, sl], target["foot_vel"][:, sl])
    l_contact = F.binary_cross_entropy_with_logits(out["contact"][:, sl], target["contact"][:, sl])
    total = 10.0 * l_pos + l_ang + l_vel + l_foot + l_contact
    parts = {"pos": l_pos, "ang": l_ang, "vel": l_vel, "foot_vel": l_foot, "contact": l_contact}
    return total, {k: v.detach() for k, v in parts.items()}
