"""Smooth (C4) device trajectory: pose of the body frame B (CPF) in W with exact derivatives.

Orientation is parametrised by yaw/pitch/roll of the CPF: ``R_W_B = Rz(yaw) Ry(pitch)
Rx(roll) R0`` where ``R0`` maps CPF axes (+X left, +Y up, +Z forward) onto W for a level
head facing world +X. So ``yaw`` is the heading of the forward axis (CCW from +X), positive
``pitch`` looks down and positive ``roll`` tilts the head towards its right. Angles are
interpolated with quintic splines, so angular velocity and angular acceleration follow
analytically (ZYX body-rate formula) and are consistent with the orientation to rounding
error; positions use the same quintic splines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.spatial.transform import Rotation

R0_W_CPF = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""CPF axes in W for a level head facing world +X (columns: left, up, forward)."""


def cpf_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """R_W_B (..., 3, 3) from CPF yaw/pitch/roll (rad), see the module docstring."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    R = np.empty(np.shape(yaw) + (3, 3))
    # columns of Rz Ry Rx: c0 = forward, c1 = left, c2 = up; R0 reorders them to (left, up, forward)
    R[..., 0, 2] = cy * cp
    R[..., 1, 2] = sy * cp
    R[..., 2, 2] = -sp
    R[..., 0, 0] = cy * sp * sr - sy * cr
    R[..., 1, 0] = sy * sp * sr + cy * cr
    R[..., 2, 0] = cp * sr
    R[..., 0, 1] = cy * sp * cr + sy * sr
    R[..., 1, 1] = sy * sp * cr - cy * sr
    R[..., 2, 1] = cp * cr
    return R


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2],
        axis=-1,
    )


Q0_W_CPF = np.array([0.5, 0.5, 0.5, 0.5])
"""Quaternion (w, x, y, z) of ``R0_W_CPF``."""


def cpf_quaternion(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """q_W_B (..., 4) (w, x, y, z), w >= 0, of :func:`cpf_rotation`."""
    z = np.zeros_like(yaw)
    qz = np.stack([np.cos(yaw / 2), z, z, np.sin(yaw / 2)], axis=-1)
    qy = np.stack([np.cos(pitch / 2), z, np.sin(pitch / 2), z], axis=-1)
    qx = np.stack([np.cos(roll / 2), np.sin(roll / 2), z, z], axis=-1)
    q = _qmul(_qmul(_qmul(qz, qy), qx), Q0_W_CPF)
    return np.where(q[..., :1] < 0, -q, q)


def cpf_angles(R_W_B: np.ndarray) -> np.ndarray:
    """Inverse of :func:`cpf_rotation`: (N, 3) yaw, pitch, roll with yaw unwrapped over N."""
    F = np.asarray(R_W_B) @ R0_W_CPF.T
    ang = Rotation.from_matrix(F).as_euler("ZYX")
    ang[:, 0] = np.unwrap(ang[:, 0])
    return ang


def body_rates(ang: np.ndarray, dang: np.ndarray, ddang: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity and acceleration of B in B (rad/s, rad/s^2) from angles and derivatives.

    ``ang``, ``dang``, ``ddang``: (N, 3) (yaw, pitch, roll) and their first/second time derivatives.
    """
    yaw_d, pit_d, rol_d = dang.T
    yaw_dd, pit_dd, rol_dd = ddang.T
    pit, rol = ang[:, 1], ang[:, 2]
    sp, cp = np.sin(pit), np.cos(pit)
    sr, cr = np.sin(rol), np.cos(rol)
    # body rates of Rz(yaw) Ry(pitch) Rx(roll) in its own (forward, left, up) axes
    p = rol_d - yaw_d * sp
    q = pit_d * cr + yaw_d * sr * cp
    r = -pit_d * sr + yaw_d * cr * cp
    p_d = rol_dd - yaw_dd * sp - yaw_d * pit_d * cp
    q_d = pit_dd * cr - pit_d * rol_d * sr + yaw_dd * sr * cp + yaw_d * rol_d * cr * cp - yaw_d * pit_d * sr * sp
    r_d = -pit_dd * sr - pit_d * rol_d * cr + yaw_dd * cr * cp - yaw_d * rol_d * sr * cp - yaw_d * pit_d * cr * sp
    # CPF axes are (left, up, forward) = (F axis 1, F axis 2, F axis 0)
    omega = np.stack([q, r, p], axis=1)
    alpha = np.stack([q_d, r_d, p_d], axis=1)
    return omega, alpha


@dataclass
class Kinematics:
    """Device motion at times ``t``: p, v, a (N,3) in W; R (N,3,3) R_W_B; omega, alpha (N,3) in B."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray


class DeviceTrajectory:
    """Quintic-spline interpolation of CPF positions (W, m) and yaw/pitch/roll (rad) samples."""

    def __init__(self, t: np.ndarray, p: np.ndarray, angles: np.ndarray):
        t = np.asarray(t, dtype=np.float64)
        self.t0 = float(t[0])
        self.t1 = float(t[-1])
        self._spline = make_interp_spline(t, np.hstack([p, angles]), k=5)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    @classmethod
    def from_poses(cls, t: np.ndarray, p: np.ndarray, R_W_B: np.ndarray) -> DeviceTrajectory:
        """Interpolate given poses (t (N,) s, p (N,3) m, R_W_B (N,3,3))."""
        return cls(t, p, cpf_angles(R_W_B))

    def evaluate(self, t: np.ndarray) -> Kinematics:
        """Pose, velocity, acceleration, angular velocity and acceleration at ``t`` (inside the span)."""
        t = np.asarray(t, dtype=np.float64)
        x, dx, ddx = self._spline(t), self._d1(t), self._d2(t)
        ang = x[:, 3:]
        omega, alpha = body_rates(ang, dx[:, 3:], ddx[:, 3:])
        R = cpf_rotation(ang[:, 0], ang[:, 1], ang[:, 2])
        return Kinematics(t=t, p=x[:, :3], v=dx[:, :3], a=ddx[:, :3], R=R, omega=omega, alpha=alpha)

    def quaternion(self, t: np.ndarray) -> np.ndarray:
        """q_W_B (N,4) as (w, x, y, z), w >= 0, in closed form from the interpolated angles."""
        x = self._spline(np.asarray(t, dtype=np.float64))
        return cpf_quaternion(x[:, 3], x[:, 4], x[:, 5])

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Velocity (N,3) of the CPF origin in W, m/s."""
        return self._d1(np.asarray(t, dtype=np.float64))[:, :3]

    def pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N,3) and R_W_B (N,3,3) only (cheaper than :meth:`evaluate`)."""
        x = self._spline(np.asarray(t, dtype=np.float64))
        return x[:, :3], cpf_rotation(x[:, 3], x[:, 4], x[:, 5])
