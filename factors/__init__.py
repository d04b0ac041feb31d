"""GTSAM factors for mario-fg (depends on gtsam + numpy only).

Frames: world W gravity-aligned, Z up; body B = Aria CPF (+X left, +Y up, +Z forward);
states X = Pose3 X_W_B, V = velocity in W (Vector3), Double scalars b (baro bias, m) and psi0
(azimuth of magnetic north in W, rad). Pose3 Jacobians use gtsam's tangent [rot, trans] with
R' = R Exp(dw), p' = p + R dv. Each ``*_residual`` function is the plain, batchable numpy math;
each ``*_factor`` function builds the gtsam factor. See docs/factors.md.
"""

from factors.barometer import (
    baro_altitude_factor,
    baro_pressure_factor,
    gtsam_kpa_from_altitude,
    isa_altitude_from_pressure,
)
from factors.heading import heading, heading_frame, heading_jacobian
from factors.learned import displacement_factor, displacement_residual
from factors.magnetometer import (
    field_is_plausible,
    mag_pose_factor,
    mag_yaw_factor,
    mag_yaw_residual,
    predicted_compass_heading,
    tilt_compensated_heading,
)
from factors.noise import DEFAULT_ROBUST_K, RobustKernel, covariance_noise, robustify, sigmas_noise
from factors.scalar import random_walk_factor, scalar_prior_factor
from factors.velocity import (
    body_velocity_factor,
    body_velocity_residual,
    heading_velocity_factor,
    heading_velocity_residual,
    speed_factor,
    speed_residual,
    zero_velocity_factor,
)

__all__ = [
    "DEFAULT_ROBUST_K",
    "RobustKernel",
    "baro_altitude_factor",
    "baro_pressure_factor",
    "body_velocity_factor",
    "body_velocity_residual",
    "covariance_noise",
    "displacement_factor",
    "displacement_residual",
    "field_is_plausible",
    "gtsam_kpa_from_altitude",
    "heading",
    "heading_frame",
    "heading_jacobian",
    "heading_velocity_factor",
    "heading_velocity_residual",
    "isa_altitude_from_pressure",
    "mag_pose_factor",
    "mag_yaw_factor",
    "mag_yaw_residual",
    "predicted_compass_heading",
    "random_walk_factor",
    "robustify",
    "scalar_prior_factor",
    "sigmas_noise",
    "speed_factor",
    "speed_residual",
    "tilt_compensated_heading",
    "zero_velocity_factor",
]
