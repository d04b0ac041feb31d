"""Heading of a body rotation and its Jacobian on SO(3).

The heading theta(R) of R = R_W_B (body B = Aria CPF, forward = +Z_B; world W Z up) is the
azimuth of the forward axis f = R e_z: theta = atan2(f_y, f_x), counter-clockwise from world
+X, in rad. It is singular only when f is vertical. The gravity-aligned heading frame H of a
state is R_W_H = R_z(theta): x_H = horizontal forward, y_H = horizontal left, z_H = up.

Jacobians are w.r.t. the right perturbation R' = R Exp(dw) (gtsam's Rot3/Pose3 retract):
  df/dw = -R [e_z]x,   dtheta/df = (e_z x f)^T / rho^2,   rho^2 = f_x^2 + f_y^2,
  dtheta/dw = -(R^T (e_z x f))^T [e_z]x / rho^2 = -(g x e_z)^T [e_z]x / rho^2
            = (e_z x (g x e_z))^T / rho^2 = (g_x, g_y, 0) / (g_x^2 + g_y^2),
  where g = R^T e_z = (R_20, R_21, R_22) is world up in body coordinates (rho^2 = 1 - g_z^2).
Functions accept (..., 3, 3) batches.
"""

from __future__ import annotations

import numpy as np

from factors._math import rot_z

MIN_HORIZONTAL_NORM2 = 1e-12
"""Floor on rho^2 = f_x^2 + f_y^2 in the Jacobian, so a vertical forward axis gives a huge, finite slope."""


def heading(R: np.ndarray) -> np.ndarray:
    """Heading (rad, in (-pi, pi]) of the body forward axis, CCW from world +X; (..., 3, 3) -> (...)."""
    R = np.asarray(R, dtype=np.float64)
    return np.arctan2(R[..., 1, 2], R[..., 0, 2])


def heading_jacobian(R: np.ndarray) -> np.ndarray:
    """d theta / d w for R' = R Exp(w): (..., 3, 3) -> (..., 3), i.e. (R_20, R_21, 0) / (R_20^2 + R_21^2)."""
    R = np.asarray(R, dtype=np.float64)
    J = np.zeros(R.shape[:-1])
    J[..., :2] = R[..., 2, :2]
    J /= np.maximum(J[..., 0] ** 2 + J[..., 1] ** 2, MIN_HORIZONTAL_NORM2)[..., None]
    return J


def heading_frame(R: np.ndarray) -> np.ndarray:
    """R_W_H = R_z(theta(R)): the gravity-aligned heading frame of each rotation, (..., 3, 3)."""
    return rot_z(heading(R))
