"""Tiny numpy helpers for the factors (no dependency on mario_fg).

All functions accept leading batch dimensions: vectors are (..., 3), rotations (..., 3, 3).
"""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v]x, (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    S = np.zeros((*v.shape, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def rot_z(theta: np.ndarray | float) -> np.ndarray:
    """Rotations (..., 3, 3) about +Z by ``theta`` rad (counter-clockwise seen from above)."""
    theta = np.asarray(theta, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((*theta.shape, 3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def transpose(M: np.ndarray) -> np.ndarray:
    """Swap the last two axes of (..., n, m) arrays."""
    return np.swapaxes(M, -1, -2)


def minus_z_cross(q: np.ndarray) -> np.ndarray:
    """-e_z x q = (q_y, -q_x, 0), (..., 3): d/dtheta of R_z(theta)^T a is -e_z x (R_z(theta)^T a)."""
    q = np.asarray(q, dtype=np.float64)
    out = np.zeros(q.shape)
    out[..., 0] = q[..., 1]
    out[..., 1] = -q[..., 0]
    return out


def finite_array(x: np.ndarray | float, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``x`` as a new float64 array of ``shape``; ValueError if it has another size or is not finite."""
    a = np.array(x, dtype=np.float64)
    if a.size != int(np.prod(shape)) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite array of shape {shape}, got {x!r}")
    return a.reshape(shape)
