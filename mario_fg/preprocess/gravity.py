"""Gravity removal from specific force using an (estimated) attitude.

Specific force f_B = R_W_B^T (a_W - g_W). Linear acceleration a_W = R_W_B f_B + g_W,
g_W = (0, 0, -9.81). At test time R_W_B comes from the estimator, never from ground truth.
"""

from __future__ import annotations

import numpy as np

from mario_fg.geometry import GRAVITY_W, rotation_from_wxyz


def linear_acceleration(accel_B: np.ndarray, q_W_B: np.ndarray, frame: str = "world") -> np.ndarray:
    """Gravity-free acceleration (m/s^2) in ``frame`` ('world' or 'body') from (N,3) f_B and (N,4) wxyz."""
    r = rotation_from_wxyz(q_W_B)
    a_W = r.apply(accel_B) + GRAVITY_W
    if frame == "world":
        return a_W
    if frame == "body":
        return r.inv().apply(a_W)
    raise ValueError(f"frame must be 'world' or 'body', got {frame!r}")
