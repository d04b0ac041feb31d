"""Magnetometer field-heading factor on (Pose3 X_W_B, Double psi0): tilt taken from the state.

The body-frame field m_B rotated into W, h = R_W_B m_B, has horizontal azimuth
alpha = atan2(h_y, h_x) (CCW from world +X). Magnetic north lies at azimuth psi0 in W, so the
residual is wrap(alpha - psi0) (rad). Unlike ``factors.magnetometer.mag_yaw_factor`` no
tilt-compensated heading has to be computed beforehand: the tilt comes from the pose being
estimated, so the factor stays consistent as the attitude converges.
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np

from factors._math import wrap_angle
from factors.noise import RobustKernel, robustify, sigmas_noise
from factors.orientation import mag_heading_error


def mag_field_residual(R: np.ndarray, psi0: float, m_B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r = wrap(azimuth(R m_B) - psi0) (1,), H_pose (1,6) on the Pose3 tangent [rot, trans], H_psi0 (1,1)."""
    r_north_y, J_rot = mag_heading_error(R, m_B)
    r = wrap_angle(r_north_y + np.pi / 2 - psi0)
    H_pose = np.zeros((1, 6))
    H_pose[:, :3] = J_rot
    return np.array([r]), H_pose, -np.ones((1, 1))


def _error(pose_key: int, psi0_key: int, m_B: np.ndarray, _: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
    r, H_pose, H_psi0 = mag_field_residual(values.atPose3(pose_key).rotation().matrix(), values.atDouble(psi0_key), m_B)
    if H is not None:
        H[0] = H_pose
        H[1] = H_psi0
    return r


def mag_field_heading_factor(
    pose_key: int,
    psi0_key: int,
    m_B: np.ndarray,
    sigma: float,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """CustomFactor on (X_W_B, psi0) from a body-frame field sample ``m_B`` (any unit); sigma in rad."""
    m = np.asarray(m_B, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(m)) or np.linalg.norm(m) == 0.0:
        raise ValueError("magnetometer vector must be non-zero and finite")
    model = robustify(sigmas_noise(sigma, 1), robust, robust_k)
    return gtsam.CustomFactor(model, [pose_key, psi0_key], partial(_error, pose_key, psi0_key, m))
