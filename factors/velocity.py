"""Velocity factors on (Pose3 X_W_B, Vector3 V_W) and on V alone.

V is the body velocity in W (m/s), stored as a gtsam Vector (numpy (3,)), whose retract is
v' = v + dv. Pose3 tangent is [rot, trans] with R' = R Exp(dw).

* body frame (AirIO):          r = R^T v - v_hat_B,           dr/dw = [R^T v]x,   dr/dv = R^T
* heading frame (RoNIN, gait): r = R_z(theta)^T v - v_hat_H,  dr/dw = (-e_z x q) dtheta/dw,
                               q = R_z(theta)^T v,            dr/dv = R_z(theta)^T
  (H: x horizontal forward, y left, z up; see ``factors.heading``)
* zero velocity:               r = v                           (built-in PriorFactorVector)
* horizontal speed:            r = |(v_x, v_y)| - s_hat,       dr/dv = (v_x, v_y, 0)/|(v_x, v_y)|
Translation columns of the pose Jacobians are zero: the residuals do not depend on position.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import gtsam
import numpy as np

from factors._math import finite_array, minus_z_cross, rot_z, skew, transpose
from factors.heading import heading, heading_jacobian
from factors.noise import RobustKernel, covariance_noise, robustify, sigmas_noise

PoseVelocityResidual = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""(R, v, measurement) -> (r, H_pose, H_vel), as ``body_velocity_residual``."""

MIN_SPEED_FOR_JACOBIAN = 1e-9
"""Below this horizontal speed (m/s) the speed residual's Jacobian is set to 0 (cone tip)."""


def body_velocity_residual(R: np.ndarray, v: np.ndarray, v_hat_B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r = R^T v - v_hat_B (m/s); R = R_W_B (..., 3, 3), v in W, v_hat_B in B, (..., 3).

    Returns r (..., 3), H_pose (..., 3, 6), H_vel (..., 3, 3).
    """
    R = np.asarray(R, dtype=np.float64)
    RT = transpose(R)
    v_B = (RT @ np.asarray(v, dtype=np.float64)[..., None])[..., 0]
    H_pose = np.zeros((*v_B.shape[:-1], 3, 6))
    H_pose[..., :, :3] = skew(v_B)
    return v_B - np.asarray(v_hat_B, dtype=np.float64), H_pose, np.array(RT)


def heading_velocity_residual(R: np.ndarray, v: np.ndarray, v_hat_H: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r = R_z(theta(R))^T v - v_hat_H (m/s); v in W, v_hat_H in the heading frame, (..., 3).

    Returns r (..., 3), H_pose (..., 3, 6), H_vel (..., 3, 3).
    """
    R = np.asarray(R, dtype=np.float64)
    RzT = transpose(rot_z(heading(R)))
    q = (RzT @ np.asarray(v, dtype=np.float64)[..., None])[..., 0]
    H_pose = np.zeros((*q.shape[:-1], 3, 6))
    H_pose[..., :, :3] = minus_z_cross(q)[..., :, None] * heading_jacobian(R)[..., None, :]
    return q - np.asarray(v_hat_H, dtype=np.float64), H_pose, RzT


def speed_residual(v: np.ndarray, s_hat: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """r = |(v_x, v_y)| - s_hat (m/s), v in W (..., 3). Returns r (..., 1), H_vel (..., 1, 3).

    The residual has a cone tip at zero horizontal speed, where its Jacobian is set to 0.
    """
    v = np.asarray(v, dtype=np.float64)
    speed = np.hypot(v[..., 0], v[..., 1])
    safe = np.where(speed < MIN_SPEED_FOR_JACOBIAN, np.inf, speed)
    H = np.zeros((*v.shape[:-1], 1, 3))
    H[..., 0, 0] = v[..., 0] / safe
    H[..., 0, 1] = v[..., 1] / safe
    return (speed - np.asarray(s_hat, dtype=np.float64))[..., None], H


def _pose_velocity_error(
    residual: PoseVelocityResidual,
    pose_key: int,
    vel_key: int,
    meas: np.ndarray,
    _: gtsam.CustomFactor,
    values: gtsam.Values,
    H: list | None,
) -> np.ndarray:
    R = values.atPose3(pose_key).rotation().matrix()
    r, H_pose, H_vel = residual(R, values.atVector(vel_key), meas)
    if H is not None:
        H[0] = H_pose
        H[1] = H_vel
    return r


def _speed_error(vel_key: int, s_hat: float, _: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
    r, H_vel = speed_residual(values.atVector(vel_key), s_hat)
    if H is not None:
        H[0] = H_vel
    return r


def _pose_velocity_factor(
    residual: PoseVelocityResidual,
    pose_key: int,
    vel_key: int,
    v_hat: np.ndarray,
    cov: np.ndarray,
    robust: RobustKernel,
    robust_k: float | None,
) -> gtsam.NonlinearFactor:
    v_hat = finite_array(v_hat, (3,), "v_hat")
    model = robustify(covariance_noise(cov, 3), robust, robust_k)
    error = partial(_pose_velocity_error, residual, pose_key, vel_key, v_hat)
    return gtsam.CustomFactor(model, [pose_key, vel_key], error)


def body_velocity_factor(
    pose_key: int,
    vel_key: int,
    v_hat_B: np.ndarray,
    cov: np.ndarray,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """AirIO body-frame velocity factor (Python CustomFactor) on (X, V): r = R^T v - v_hat_B.

    ``v_hat_B``: velocity in the body frame B (CPF), m/s; ``cov``: (3,) variances or (3, 3)
    covariance, (m/s)^2; ``robust``: optional kernel (see ``factors.noise.robustify``).
    """
    return _pose_velocity_factor(body_velocity_residual, pose_key, vel_key, v_hat_B, cov, robust, robust_k)


def heading_velocity_factor(
    pose_key: int,
    vel_key: int,
    v_hat_H: np.ndarray,
    cov: np.ndarray,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """Heading-frame velocity factor (RoNIN, PoseNet gait) on (X, V): r = R_z(theta)^T v - v_hat_H.

    ``v_hat_H``: velocity in the gravity-aligned heading frame (x forward, y left, z up), m/s;
    ``cov``: (3,) variances or (3, 3) covariance, (m/s)^2; ``robust``: optional kernel.
    """
    return _pose_velocity_factor(heading_velocity_residual, pose_key, vel_key, v_hat_H, cov, robust, robust_k)


def zero_velocity_factor(
    vel_key: int, sigma: float | np.ndarray, robust: RobustKernel = None, robust_k: float | None = None
) -> gtsam.NonlinearFactor:
    """Built-in ``PriorFactorVector`` with zero mean on V: r = v (m/s); ``sigma`` m/s, scalar or 3;
    ``robust``: optional kernel (e.g. for detected stillness that may be wrong)."""
    return gtsam.PriorFactorVector(vel_key, np.zeros(3), robustify(sigmas_noise(sigma, 3), robust, robust_k))


def speed_factor(
    vel_key: int, s_hat: float, sigma: float, robust: RobustKernel = None, robust_k: float | None = None
) -> gtsam.NonlinearFactor:
    """Horizontal-speed factor (Python CustomFactor) on V: r = |(v_x, v_y)| - s_hat (m/s).

    ``s_hat`` >= 0: e.g. cadence x stride length from the gait model; ``sigma`` in m/s.
    """
    if not (np.isfinite(s_hat) and s_hat >= 0.0):
        raise ValueError(f"s_hat must be finite and >= 0, got {s_hat}")
    model = robustify(sigmas_noise(sigma, 1), robust, robust_k)
    return gtsam.CustomFactor(model, [vel_key], partial(_speed_error, vel_key, float(s_hat)))
