"""Tilt-compensated magnetometer heading (paper section 3.2).

With m (field) and u (the *up* direction, i.e. the specific force at rest, -gravity)
both in the body frame and normalised: E = (m x u) / ||m x u|| (east), N = u x E (north),
psi = atan2(E_z, N_z) with z the CPF forward axis. psi is the compass heading of the
forward axis: from magnetic north towards east (clockwise seen from above), rad.

The paper writes g for u; its official code takes the accelerometer-style vector (up),
which is the only sign for which E points east. At test time u must come from the
*estimated* attitude (``up_from_attitude``), never from ground truth.
"""

from __future__ import annotations

import numpy as np

from mario_fg.geometry import rotation_from_wxyz

DIP_EPS = 1e-9


def mag_heading(field_B: np.ndarray, up_B: np.ndarray) -> np.ndarray:
    """Compass heading (rad, north -> east) of the CPF forward axis; (N,3) inputs in B."""
    m = np.asarray(field_B, dtype=np.float64)
    u = np.asarray(up_B, dtype=np.float64)
    m = m / np.linalg.norm(m, axis=-1, keepdims=True)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    e = np.cross(m, u)
    e = e / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), DIP_EPS)
    n = np.cross(u, e)
    return np.arctan2(e[..., 2], n[..., 2])


def up_from_attitude(q_W_B: np.ndarray) -> np.ndarray:
    """World up (+Z_W) expressed in the body frame, from (N,4) wxyz attitudes."""
    return rotation_from_wxyz(q_W_B).inv().apply(np.array([0.0, 0.0, 1.0]))


def dip_angle(field_B: np.ndarray, up_B: np.ndarray) -> np.ndarray:
    """Magnetic dip (inclination, rad): positive when the field points below the horizon."""
    m = np.asarray(field_B, dtype=np.float64)
    u = np.asarray(up_B, dtype=np.float64)
    s = -np.sum(m * u, axis=-1) / (np.linalg.norm(m, axis=-1) * np.linalg.norm(u, axis=-1))
    return np.arcsin(np.clip(s, -1.0, 1.0))
