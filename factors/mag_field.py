"""Magnetometer field-heading factor on (Pose3 X_W_B, Double psi0, Vector3 hard iron).

The raw sensor-frame field m_S, corrected for the hard-iron offset h (sensor frame, uT) and
rotated into W, h_W = R_W_B R_B_S (m_S - h), has horizontal azimuth alpha = atan2(h_W,y,
h_W,x) (CCW from world +X). Magnetic north lies at azimuth psi0 in W, so the residual is
wrap(alpha - psi0) (rad). No tilt-compensated heading has to be computed beforehand: the
tilt comes from the pose being estimated, so the factor stays consistent as the attitude
converges. Jacobians: d alpha / d h_W = (-h_W,y, h_W,x, 0) / rho^2 (rho^2 = h_W,x^2 + h_W,y^2);
right perturbation R Exp(dw): d h_W = -R [m_B]x dw, so d alpha / d w = g^T (-R [m_B]x) =
m_B x (R^T g) with g = d alpha / d h_W; d h_W / d h = -R R_B_S.
"""

from __future__ import annotations

import math
from functools import partial

import gtsam
import numpy as np

from factors._math import wrap_angle
from factors.noise import RobustKernel, robustify, sigmas_noise


def _field_in_world(R: np.ndarray, m_S: np.ndarray, hard_iron: np.ndarray, R_B_S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m_B, h_W): the hard-iron-corrected field in the body frame and in W (uT)."""
    m_B = R_B_S @ (m_S - hard_iron)
    return m_B, R @ m_B


def mag_field_azimuth_error(R: np.ndarray, psi0: float, m_S: np.ndarray, hard_iron: np.ndarray, R_B_S: np.ndarray) -> float:
    """The residual alone, wrap(alpha - psi0) in rad (the cheap path of the optimiser's error checks)."""
    _, h = _field_in_world(R, m_S, hard_iron, R_B_S)
    return float(wrap_angle(math.atan2(h[1], h[0]) - psi0))


def mag_field_residual(
    R: np.ndarray, psi0: np.ndarray | float, m_S: np.ndarray, hard_iron: np.ndarray, R_B_S: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """r (..., 1) in rad, H_pose (..., 1, 6) on the Pose3 tangent [rot, trans], H_psi0 (..., 1, 1),
    H_hard_iron (..., 1, 3); R = R_W_B (..., 3, 3), psi0 (...), m_S and hard_iron (..., 3) in uT,
    R_B_S (3, 3) or (..., 3, 3)."""
    R = np.asarray(R, dtype=np.float64)
    R_B_S = np.asarray(R_B_S, dtype=np.float64)
    m_B = (R_B_S @ (np.asarray(m_S, dtype=np.float64) - np.asarray(hard_iron, dtype=np.float64))[..., None])[..., 0]
    h = (R @ m_B[..., None])[..., 0]
    rho2 = np.maximum(h[..., 0] ** 2 + h[..., 1] ** 2, 1e-12)
    gR = (h[..., 0:1] * R[..., 1, :] - h[..., 1:2] * R[..., 0, :]) / rho2[..., None]
    batch = h.shape[:-1]
    H_pose = np.zeros((*batch, 1, 6))
    H_pose[..., 0, :3] = np.cross(m_B, gR)
    r = wrap_angle(np.arctan2(h[..., 1], h[..., 0]) - np.asarray(psi0, dtype=np.float64))
    H_iron = -(gR[..., None, :] @ R_B_S)
    return r[..., None], H_pose, -np.ones((*batch, 1, 1)), H_iron


def _scalar_residual(
    R: np.ndarray, psi0: float, m_S: np.ndarray, hard_iron: np.ndarray, R_B_S: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`mag_field_residual` of one sample with scalar arithmetic (the CustomFactor's fast path)."""
    m_B, h = _field_in_world(R, m_S, hard_iron, R_B_S)
    rho2 = max(h[0] * h[0] + h[1] * h[1], 1e-12)
    gR = (-h[1] * R[0] + h[0] * R[1]) / rho2
    H_pose = np.zeros((1, 6))
    H_pose[0, 0] = m_B[1] * gR[2] - m_B[2] * gR[1]
    H_pose[0, 1] = m_B[2] * gR[0] - m_B[0] * gR[2]
    H_pose[0, 2] = m_B[0] * gR[1] - m_B[1] * gR[0]
    r = wrap_angle(math.atan2(h[1], h[0]) - psi0)
    return np.array([r]), H_pose, -np.ones((1, 1)), -(gR @ R_B_S)[None, :]


def _error(
    keys: tuple[int, int, int], m_S: np.ndarray, R_B_S: np.ndarray, _: gtsam.CustomFactor, values: gtsam.Values, H: list | None
) -> np.ndarray:
    pose_key, psi0_key, hard_iron_key = keys
    args = (values.atPose3(pose_key).rotation().matrix(), values.atDouble(psi0_key), m_S, values.atVector(hard_iron_key), R_B_S)
    if H is None:
        return np.array([mag_field_azimuth_error(*args)])
    r, H[0], H[1], H[2] = _scalar_residual(*args)
    return r


def mag_field_heading_factor(
    pose_key: int,
    psi0_key: int,
    hard_iron_key: int,
    m_S: np.ndarray,
    R_B_S: np.ndarray,
    sigma: float | gtsam.noiseModel.Base,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """CustomFactor on (X_W_B, psi0, hard iron) from a raw sensor-frame sample ``m_S`` (uT); sigma in
    rad, or a 1-D noise model to share between factors (``robust`` then ignored)."""
    m = np.asarray(m_S, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(m)) or np.linalg.norm(m) == 0.0:
        raise ValueError("magnetometer vector must be non-zero and finite")
    model = sigma if isinstance(sigma, gtsam.noiseModel.Base) else robustify(sigmas_noise(sigma, 1), robust, robust_k)
    keys = (pose_key, psi0_key, hard_iron_key)
    return gtsam.CustomFactor(model, list(keys), partial(_error, keys, m, np.asarray(R_B_S, dtype=np.float64).copy()))
