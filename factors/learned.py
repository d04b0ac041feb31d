"""Learned displacement factor (TLIO, EqNIO) on (Pose3 X_i, Pose3 X_j).

The network predicts the displacement over the window i -> j expressed in the gravity-aligned
heading frame H_i of state i (x_H horizontal forward, y_H left, z_H up; see
``factors.heading``), with covariance Sigma (m^2):

    r = R_z(theta_i)^T (p_j - p_i) - d_hat        (m, 3-D)

Jacobians (Pose3 tangent [rot, trans], right perturbation p' = p + R dv, R' = R Exp(dw)),
with q = R_z(theta_i)^T (p_j - p_i):
    dr/dw_i = (-e_z x q) dtheta_i/dw_i,  dr/dv_i = -R_z(theta_i)^T R_i,
    dr/dw_j = 0,                         dr/dv_j =  R_z(theta_i)^T R_j.
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np

from factors._math import finite_array, minus_z_cross, rot_z, transpose
from factors.heading import heading, heading_jacobian
from factors.noise import RobustKernel, covariance_noise, robustify


def displacement_residual(
    R_i: np.ndarray, p_i: np.ndarray, R_j: np.ndarray, p_j: np.ndarray, d_hat: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r = R_z(theta(R_i))^T (p_j - p_i) - d_hat and its Pose3 Jacobians.

    R_* = R_W_B (..., 3, 3), p_* in W (..., 3) in m, d_hat (..., 3) in H_i, m.
    Returns r (..., 3), H_i (..., 3, 6), H_j (..., 3, 6).
    """
    R_i = np.asarray(R_i, dtype=np.float64)
    R_j = np.asarray(R_j, dtype=np.float64)
    RzT = transpose(rot_z(heading(R_i)))
    dp = np.asarray(p_j, dtype=np.float64) - np.asarray(p_i, dtype=np.float64)
    q = (RzT @ dp[..., None])[..., 0]
    batch = q.shape[:-1]
    H_i = np.zeros((*batch, 3, 6))
    H_i[..., :, :3] = minus_z_cross(q)[..., :, None] * heading_jacobian(R_i)[..., None, :]
    H_i[..., :, 3:] = -(RzT @ R_i)
    H_j = np.zeros((*batch, 3, 6))
    H_j[..., :, 3:] = RzT @ R_j
    return q - np.asarray(d_hat, dtype=np.float64), H_i, H_j


def _displacement_error(
    key_i: int, key_j: int, d_hat: np.ndarray, _: gtsam.CustomFactor, values: gtsam.Values, H: list | None
) -> np.ndarray:
    X_i = values.atPose3(key_i)
    X_j = values.atPose3(key_j)
    r, H_i, H_j = displacement_residual(X_i.rotation().matrix(), X_i.translation(), X_j.rotation().matrix(), X_j.translation(), d_hat)
    if H is not None:
        H[0] = H_i
        H[1] = H_j
    return r


def displacement_factor(
    pose_i_key: int,
    pose_j_key: int,
    d_hat: np.ndarray,
    cov: np.ndarray,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """Learned displacement factor (Python CustomFactor) on (X_i, X_j).

    ``d_hat``: predicted p_j - p_i in the heading frame H_i of X_i (m, (3,));
    ``cov``: (3,) variances or (3, 3) covariance (m^2) from the network (already scaled);
    ``robust``: optional kernel (see ``factors.noise.robustify``).
    """
    d_hat = finite_array(d_hat, (3,), "d_hat")
    model = robustify(covariance_noise(cov, 3), robust, robust_k)
    error = partial(_displacement_error, pose_i_key, pose_j_key, d_hat)
    return gtsam.CustomFactor(model, [pose_i_key, pose_j_key], error)
