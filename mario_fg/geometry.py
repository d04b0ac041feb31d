"""Rotation helpers shared across the package (numpy + scipy only).

Quaternions are (w, x, y, z) Hamilton; scipy's ``Rotation`` uses (x, y, z, w), so every
conversion goes through this module. ``R_W_B`` maps body vectors into the world.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

GRAVITY_W = np.array([0.0, 0.0, -9.81])
"""Gravity in the world frame W (Z up), m/s^2."""

FORWARD_B = np.array([0.0, 0.0, 1.0])
"""The CPF forward axis (+Z) in the body frame."""


def rotation_from_wxyz(q: np.ndarray) -> Rotation:
    """scipy Rotation from (..., 4) quaternions in (w, x, y, z) order."""
    q = np.asarray(q, dtype=np.float64)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def wxyz_from_rotation(r: Rotation) -> np.ndarray:
    """(..., 4) quaternions in (w, x, y, z) order with w >= 0."""
    q = r.as_quat()[..., [3, 0, 1, 2]]
    return np.where(q[..., :1] < 0, -q, q)


def skew(v: np.ndarray) -> np.ndarray:
    """3x3 cross-product matrix [v]x."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of (..., 3) arrays (broadcast), the same values as ``np.cross`` in a
    quarter of its time on long (N, 3) arrays (it moves the axes and builds views per call)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def rot_z(yaw: np.ndarray | float) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about world +Z by ``yaw`` rad."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def heading(R_W_B: np.ndarray) -> np.ndarray:
    """Heading (rad) of the body forward axis: azimuth of R_W_B @ +Z_B, CCW from world +X.

    Well defined unless the forward axis is vertical. Works on (..., 3, 3).
    """
    f = np.asarray(R_W_B)[..., :, 2]
    return np.arctan2(f[..., 1], f[..., 0])


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) wxyz quaternions."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )
