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


def rotate(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R @ v for stacks (N,3,3) and (N,3)."""
    return np.einsum("nij,nj->ni", R, v)


def rotate_inverse(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T @ v for stacks (N,3,3) and (N,3)."""
    return np.einsum("nji,nj->ni", R, v)


def cpf_quaternion(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """q_W_B (..., 4) (w, x, y, z), w >= 0, of :func:`cpf_rotation` (closed form)."""
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    # Rz(yaw) Ry(pitch) Rx(roll) ...
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    # ... times R0_W_CPF, whose quaternion is (1/2, 1/2, 1/2, 1/2)
    q = 0.5 * np.stack([w - x - y - z, w + x + y - z, w - x + y + z, w + x - y + z], axis=-1)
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

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (N,3) m, q_W_B (N,4) wxyz and velocities (N,3) m/s in W (ground truth)."""
        t = np.asarray(t, dtype=np.float64)
        x = self._spline(t)
        return x[:, :3], cpf_quaternion(x[:, 3], x[:, 4], x[:, 5]), self._d1(t)[:, :3]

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
