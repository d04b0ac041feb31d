"""Orientation-only factors (gtsam + numpy): magnetometer heading on a Rot3.

Frames: the state is R_W_B (body B to world W, W = ENU, Z up, Y = magnetic north). A
magnetometer sample m_B (any unit, body frame) rotated into the world, h = R_W_B m_B, has its
horizontal part pointing to magnetic north (+Y) when the heading is right. The residual is
the heading of h, atan2(-h_x, h_y) in rad: positive when the estimate is rotated
counter-clockwise about +Z (seen from above) relative to the truth. It does not constrain tilt.
"""

from __future__ import annotations

import gtsam
import numpy as np


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def mag_heading_error(R_W_B: np.ndarray, m_B: np.ndarray) -> tuple[float, np.ndarray]:
    """Heading residual (rad) of the world-frame field and its 1x3 Jacobian.

    The Jacobian is with respect to a right perturbation R_W_B · Exp(ξ) (ξ in the body frame),
    the convention of gtsam's Rot3 retract. Returns ``(r, J)`` with J of shape (1, 3).
    """
    h = R_W_B @ m_B
    rho2 = h[0] ** 2 + h[1] ** 2
    r = float(np.arctan2(-h[0], h[1]))
    dr_dh = np.array([[-h[1], h[0], 0.0]]) / rho2
    dh_dxi = -R_W_B @ _skew(m_B)
    return r, dr_dh @ dh_dxi


def mag_heading_residual(R_W_B: np.ndarray, m_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mag_heading_error` of (..., 3, 3) rotations and (..., 3) fields at once:
    r (..., 1) in rad and J (..., 1, 3) on the Rot3 tangent (right perturbation)."""
    R = np.asarray(R_W_B, dtype=np.float64)
    m = np.asarray(m_B, dtype=np.float64)
    h = (R @ m[..., None])[..., 0]
    rho2 = h[..., 0] ** 2 + h[..., 1] ** 2
    dr_dh = np.zeros(h.shape)
    dr_dh[..., 0] = -h[..., 1] / rho2
    dr_dh[..., 1] = h[..., 0] / rho2
    # dr/dxi = dr_dh^T (-R [m]x) = m x (R^T dr_dh)
    J = np.cross(m, (np.swapaxes(R, -1, -2) @ dr_dh[..., None])[..., 0])
    return np.arctan2(-h[..., 0], h[..., 1])[..., None], J[..., None, :]


def mag_heading_factor(key: int, m_B: np.ndarray, noise: gtsam.noiseModel.Base) -> gtsam.CustomFactor:
    """CustomFactor on a Rot3 ``key``: heading of R_W_B·m_B relative to magnetic north (+Y)."""
    m = np.asarray(m_B, dtype=np.float64).reshape(3)
    if not np.linalg.norm(m) > 0.0:
        raise ValueError("magnetometer vector must be non-zero and finite")

    def error(this: gtsam.CustomFactor, values: gtsam.Values, jacobians: list[np.ndarray] | None) -> np.ndarray:
        R = values.atRot3(this.keys()[0]).matrix()
        r, J = mag_heading_error(R, m)
        if jacobians is not None:
            jacobians[0] = J
        return np.array([r])

    return gtsam.CustomFactor(noise, [key], error)
