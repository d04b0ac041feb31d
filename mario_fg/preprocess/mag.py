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

from factors.magnetometer import tilt_compensated_heading as mag_heading
from mario_fg.geometry import rotation_from_wxyz

__all__ = ["dip_angle", "mag_heading", "up_from_attitude"]


def up_from_attitude(q_W_B: np.ndarray) -> np.ndarray:
    """World up (+Z_W) expressed in the body frame, from (N,4) wxyz attitudes."""
    return rotation_from_wxyz(q_W_B).inv().apply(np.array([0.0, 0.0, 1.0]))


def dip_angle(field_B: np.ndarray, up_B: np.ndarray) -> np.ndarray:
    """Magnetic dip (inclination, rad): positive when the field points below the horizon."""
    m = np.asarray(field_B, dtype=np.float64)
    u = np.asarray(up_B, dtype=np.float64)
    s = -np.sum(m * u, axis=-1) / (np.linalg.norm(m, axis=-1) * np.linalg.norm(u, axis=-1))
    return np.arcsin(np.clip(s, -1.0, 1.0))
