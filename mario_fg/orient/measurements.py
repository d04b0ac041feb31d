"""Per-keyframe accelerometer and magnetometer vectors, and at-rest detection.

Keyframe vectors are means over the samples of interval k, each rotated into the keyframe-k
body frame with the gyro deltas (so rotation within the interval does not blur them).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d


def keyframe_means(x: np.ndarray, D: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(n_intervals, 3) mean of D[k, j] @ x[idx[k] + j] over the samples of each interval."""
    lengths = np.diff(idx)
    L = D.shape[1] - 1
    j = np.arange(L)
    s = np.minimum(idx[:-1, None] + j[None, :], len(x) - 1)
    valid = j[None, :] < lengths[:, None]
    rotated = np.einsum("kjab,kjb->kja", D[:, :L], x[s])
    return np.sum(rotated * valid[..., None], axis=1) / lengths[:, None]


def gravity_vectors(R_samples: np.ndarray, R_kf: np.ndarray, acc: np.ndarray, idx: np.ndarray, window: int) -> np.ndarray:
    """(n_keyframes, 3) specific force averaged over ``window`` samples centred on each
    keyframe, in the keyframe's body frame: R_k^T · mean_s(R_s a_s).

    Linear accelerations average out over a long window (their mean is Δv / T) while gravity
    does not; only the relative rotations R_k^T R_s (from the gyro) matter, not the absolute
    estimate. ``R_samples`` (N,3,3) R_W_B per sample, ``acc`` (N,3) m/s².
    """
    f_W = np.einsum("nab,nb->na", R_samples, acc)
    f_mean = uniform_filter1d(f_W, max(int(window), 1), axis=0, mode="nearest")
    return np.einsum("kba,kb->ka", R_kf, f_mean[idx])


def rest_mask(gyr: np.ndarray, acc: np.ndarray, rate_hz: float, gyro_max: float, acc_std_max: float) -> np.ndarray:
    """(N,) bool: 1 s moving mean of |ω| (rad/s) below ``gyro_max`` and moving std of |a|
    (m/s²) below ``acc_std_max``."""
    w = max(round(rate_hz), 1)
    gn = uniform_filter1d(np.linalg.norm(gyr, axis=1), w, mode="nearest")
    an = np.linalg.norm(acc, axis=1)
    mean = uniform_filter1d(an, w, mode="nearest")
    var = uniform_filter1d(an**2, w, mode="nearest") - mean**2
    return (gn < gyro_max) & (np.sqrt(np.maximum(var, 0.0)) < acc_std_max)


def dilate(mask: np.ndarray, half_width: int) -> np.ndarray:
    """Widen the True runs of a bool array by ``half_width`` entries on both sides."""
    if half_width <= 0:
        return mask.copy()
    counts = np.convolve(mask.astype(np.int64), np.ones(2 * half_width + 1, dtype=np.int64), mode="same")
    return counts > 0


def field_in_world(R_kf: np.ndarray, m_kf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Norm (unit of m), dip (rad, negative = pointing down) and heading residual
    atan2(−h_x, h_y) (rad) of h = R·m in ENU, per keyframe."""
    h = np.einsum("kab,kb->ka", R_kf, m_kf)
    norm = np.linalg.norm(h, axis=1)
    dip = np.arcsin(np.clip(h[:, 2] / norm, -1.0, 1.0))
    return norm, dip, np.arctan2(-h[:, 0], h[:, 1])


def mag_accept(
    R_kf: np.ndarray,
    m_kf: np.ndarray,
    norm_gate: float,
    dip_gate: float,
    heading_gate: float,
    dilate_n: int,
) -> np.ndarray:
    """Keyframes whose field agrees with the trial's robust Earth field at the current estimate.

    The reference norm and dip are medians over all keyframes (a disturbance must cover less
    than half the recording); the heading residual is compared with magnetic north. Rejected
    runs are widened by ``dilate_n`` keyframes on both sides.
    """
    norm, dip, psi = field_in_world(R_kf, m_kf)
    n_ref = np.median(norm)
    d_ref = np.median(dip)
    ok = (np.abs(norm - n_ref) < norm_gate * n_ref) & (np.abs(dip - d_ref) < dip_gate) & (np.abs(psi) < heading_gate)
    return ~dilate(~ok, dilate_n)
