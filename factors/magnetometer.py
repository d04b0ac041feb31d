"""Magnetometer factors: the 1-D yaw factor on (X, psi0) and GTSAM's 3-D field factor.

Compass heading psi (rad) = heading of the CPF forward axis measured from magnetic north
towards east (clockwise seen from above). With theta(R) the world heading (CCW from world +X,
see ``factors.heading``) and psi0 the azimuth of magnetic north in W (CCW from world +X; it
absorbs declination and the world's arbitrary yaw), the model is

    psi = psi0 - theta(R)            (ENU world, magnetic = true north: psi0 = pi/2)

The yaw factor leaves roll/pitch and position free; GTSAM's ``MagPoseFactorPose3`` instead
compares the whole 3-D field vector and so constrains tilt as well (and is hurt by indoor
field disturbances in all three axes).
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np

from factors._math import finite_array, wrap_angle
from factors.heading import heading, heading_jacobian
from factors.noise import RobustKernel, robustify, sigmas_noise


def predicted_compass_heading(R: np.ndarray, psi0: np.ndarray | float) -> np.ndarray:
    """Compass heading psi0 - theta(R), wrapped to [-pi, pi); R = R_W_B (..., 3, 3), psi0 in rad."""
    return wrap_angle(np.asarray(psi0) - heading(R))


def tilt_compensated_heading(mag_B: np.ndarray, up_B: np.ndarray) -> np.ndarray:
    """The paper's tilt-compensated compass heading psi (rad) from body-frame vectors.

    ``mag_B``: magnetic field in B (any unit); ``up_B``: the *upward* vertical in B, i.e. the
    accelerometer's specific force at rest, or R_W_B^T e_z from the *estimated* attitude.
    E = (m x up)/|m x up| (east), N = up x E (north), psi = atan2(E_z, N_z) (z = CPF forward).
    Passing the downward gravity vector instead flips the sign of psi. (..., 3) -> (...).
    """
    m = np.asarray(mag_B, dtype=np.float64)
    u = np.asarray(up_B, dtype=np.float64)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    E = np.cross(m, u)
    E = E / np.linalg.norm(E, axis=-1, keepdims=True)
    N = np.cross(u, E)
    return np.arctan2(E[..., 2], N[..., 2])


def field_is_plausible(
    mag_B: np.ndarray,
    up_B: np.ndarray,
    norm_ref: float,
    dip_ref: float,
    max_norm_dev: float,
    max_dip_dev: float,
) -> np.ndarray:
    """Gate against magnetic disturbances: field norm and dip angle close to the reference.

    ``mag_B`` (..., 3) in the unit of ``norm_ref``/``max_norm_dev`` (uT); ``up_B`` as in
    ``tilt_compensated_heading``; dip (inclination, rad) is positive when the field points
    below the horizon (northern hemisphere). Returns a boolean array (...).
    """
    m = np.asarray(mag_B, dtype=np.float64)
    u = np.asarray(up_B, dtype=np.float64)
    norm = np.linalg.norm(m, axis=-1)
    sin_dip = -np.sum(m * u, axis=-1) / (norm * np.linalg.norm(u, axis=-1))
    dip = np.arcsin(np.clip(sin_dip, -1.0, 1.0))
    return (np.abs(norm - norm_ref) <= max_norm_dev) & (np.abs(dip - dip_ref) <= max_dip_dev)


def mag_yaw_residual(R: np.ndarray, psi0: np.ndarray | float, psi_meas: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residual r = wrap(psi0 - theta(R) - psi_meas) (rad) and its Jacobians.

    Returns r (..., 1), H_pose (..., 1, 6) w.r.t. the Pose3 tangent [rot, trans] at R
    (right perturbation), H_psi0 (..., 1, 1) = 1.
    """
    R = np.asarray(R, dtype=np.float64)
    batch = R.shape[:-2]
    r = wrap_angle(np.asarray(psi0) - heading(R) - np.asarray(psi_meas))
    H_pose = np.zeros((*batch, 1, 6))
    H_pose[..., 0, :3] = -heading_jacobian(R)
    H_psi0 = np.ones((*batch, 1, 1))
    return np.reshape(r, (*batch, 1)), H_pose, H_psi0


def _mag_yaw_error(
    pose_key: int, psi0_key: int, psi_meas: float, _: gtsam.CustomFactor, values: gtsam.Values, H: list | None
) -> np.ndarray:
    R = values.atPose3(pose_key).rotation().matrix()
    r, H_pose, H_psi0 = mag_yaw_residual(R, values.atDouble(psi0_key), psi_meas)
    if H is not None:
        H[0] = H_pose
        H[1] = H_psi0
    return r


def mag_yaw_factor(
    pose_key: int,
    psi0_key: int,
    psi_meas: float,
    sigma: float,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """1-D magnetometer yaw factor (Python CustomFactor) on (Pose3 X_W_B, Double psi0).

    ``psi_meas``: compass heading (rad, from magnetic north towards east, e.g. from
    ``tilt_compensated_heading``); ``sigma``: its standard deviation (rad); ``robust``:
    None, "huber", "cauchy" or a gtsam mEstimator, threshold ``robust_k`` in sigmas.
    Residual wrap(psi0 - theta(R) - psi_meas), continuous across +-pi.
    """
    model = robustify(sigmas_noise(sigma, 1), robust, robust_k)
    error = partial(_mag_yaw_error, pose_key, psi0_key, float(finite_array(psi_meas, (), "psi_meas")))
    return gtsam.CustomFactor(model, [pose_key, psi0_key], error)


def mag_pose_factor(
    pose_key: int,
    field_sensor: np.ndarray,
    field_world: np.ndarray,
    sigma: float | np.ndarray,
    bias_sensor: np.ndarray | None = None,
    body_P_sensor: gtsam.Pose3 | None = None,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """GTSAM's built-in 3-D ``MagPoseFactorPose3`` on Pose3 X_W_B (constrains yaw *and* tilt).

    ``field_sensor``: measured field in the magnetometer frame S (uT, calibrated for soft
    iron); ``field_world``: the Earth field in W (uT; for ENU, (0, B_h, -B_z) rotated by
    declination); ``bias_sensor``: hard-iron offset in S (uT, default 0); ``body_P_sensor``:
    T_B_S (only its rotation is used); ``sigma``: uT, scalar or 3.
    Residual (in B): R_W_B^T field_world + R_B_S bias_sensor - R_B_S field_sensor.
    The world field is fixed (no psi0 variable): it pins the world's yaw to magnetic north.
    """
    field_world = finite_array(field_world, (3,), "field_world")
    scale = float(np.linalg.norm(field_world))
    if scale <= 0.0:
        raise ValueError("field_world must be non-zero")
    bias = np.zeros(3) if bias_sensor is None else finite_array(bias_sensor, (3,), "bias_sensor")
    model = robustify(sigmas_noise(sigma, 3), robust, robust_k)
    measured = finite_array(field_sensor, (3,), "field_sensor")
    direction = field_world / scale
    if body_P_sensor is None:
        return gtsam.MagPoseFactorPose3(pose_key, measured, scale, direction, bias, model)
    return gtsam.MagPoseFactorPose3(pose_key, measured, scale, direction, bias, model, body_P_sensor)
