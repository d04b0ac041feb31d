"""BROAD's orientation error metric (Laidig et al. 2021).

e = q_est ⊗ q_ref⁻¹ is the error in the earth frame; total = 2·acos|e_w|,
heading = 2·atan|e_z / e_w|, inclination = 2·acos√(e_w² + e_z²). RMSE in degrees over the
selected samples, skipping samples whose reference is NaN.
"""

from __future__ import annotations

import numpy as np

from mario_fg.geometry import quat_multiply


def error_angles(q_est: np.ndarray, q_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample total, heading and inclination errors (rad) of (N,4) w,x,y,z quaternions."""
    q_est = q_est / np.linalg.norm(q_est, axis=-1, keepdims=True)
    q_ref = q_ref / np.linalg.norm(q_ref, axis=-1, keepdims=True)
    e = quat_multiply(q_est, q_ref * np.array([1.0, -1.0, -1.0, -1.0]))
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    w, z = e[..., 0], e[..., 3]
    total = 2 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))
    with np.errstate(divide="ignore"):
        head = 2 * np.arctan(np.abs(z / w))
    incl = 2 * np.arccos(np.clip(np.sqrt(w**2 + z**2), 0.0, 1.0))
    return total, head, incl


def broad_rmse(q_est: np.ndarray, q_ref: np.ndarray, movement: np.ndarray | None = None) -> dict[str, float]:
    """RMSE (degrees) of total/heading/inclination errors over ``movement`` samples (all if
    None); NaN reference samples are skipped."""
    total, head, incl = error_angles(q_est, q_ref)
    sel = np.ones(len(total), dtype=bool) if movement is None else np.asarray(movement, dtype=bool)
    sel = sel & np.all(np.isfinite(q_ref), axis=-1)
    if not sel.any():
        raise ValueError("no samples with a finite reference in the selection")

    def rmse(x: np.ndarray) -> float:
        return float(np.degrees(np.sqrt(np.mean(x[sel] ** 2))))

    return {"total": rmse(total), "heading": rmse(head), "inclination": rmse(incl)}
