"""Gyro integration between keyframes (numpy/scipy, vectorised over keyframe intervals).

Rotations are R_W_B (body to world). Sample s lies in interval k when idx[k] <= s < idx[k+1];
the relative rotation from the keyframe-k body frame to sample s is D[k, s - idx[k]], built by
right-multiplying Exp((ω_{i+1} − b)·(t_{i+1} − t_i)) for i = idx[k] .. s−1: a gyro sample is the
mean rate over the interval that ends at its time stamp (the convention of VQF and BROAD).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def keyframe_indices(n: int, step: int) -> np.ndarray:
    """Sample indices of keyframes: 0, step, 2·step, ... and always the last sample n−1."""
    if n < 2 or step < 1:
        raise ValueError("need n >= 2 samples and step >= 1")
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def interval_deltas(gyr: np.ndarray, dt: np.ndarray, idx: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """Relative rotations D (n_intervals, L+1, 3, 3) from each keyframe to the samples after it.

    ``gyr`` (N,3) rad/s in the body frame, ``dt`` (N,) s (dt[i] = t[i+1] − t[i], last one
    unused; the step from sample i to i+1 uses gyr[i+1]), ``bias`` (3,) rad/s. L is the
    longest interval; entries past an interval's end repeat its final rotation, so
    D[k, idx[k+1] − idx[k]] is the full keyframe-to-keyframe delta.
    """
    starts = idx[:-1]
    lengths = np.diff(idx)
    L = int(lengths.max())
    D = np.empty((len(starts), L + 1, 3, 3))
    cur = Rotation.identity(len(starts))
    D[:, 0] = cur.as_matrix()
    for j in range(L):
        s = starts + j
        active = j < lengths
        step = np.where(active[:, None], (gyr[np.minimum(s + 1, len(gyr) - 1)] - bias) * dt[np.minimum(s, len(dt) - 1), None], 0.0)
        cur = cur * Rotation.from_rotvec(step)
        D[:, j + 1] = cur.as_matrix()
    return D


def dead_reckon(R0: np.ndarray, D: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Keyframe rotations (n_keyframes, 3, 3) by chaining the full interval deltas from R0."""
    lengths = np.diff(idx)
    full = D[np.arange(len(lengths)), lengths]
    R = np.empty((len(idx), 3, 3))
    R[0] = R0
    for k in range(len(lengths)):
        R[k + 1] = R[k] @ full[k]
    return R


def interpolate_samples(R_kf: np.ndarray, D: np.ndarray, idx: np.ndarray) -> Rotation:
    """Orientation at every sample: forward from the previous keyframe and backward from the
    next one (both with the gyro deltas D), blended by geodesic interpolation with weight
    (s − idx[k]) / (idx[k+1] − idx[k]) towards the backward estimate."""
    n = int(idx[-1]) + 1
    lengths = np.diff(idx)
    k = np.repeat(np.arange(len(lengths)), lengths)
    j = np.arange(n - 1) - idx[k]
    full = D[k, lengths[k]]
    Dj = D[k, j]
    fwd = R_kf[k] @ Dj
    bwd = R_kf[k + 1] @ np.swapaxes(full, 1, 2) @ Dj
    alpha = j / lengths[k]
    # fwd^T bwd as one matrix product and the blend on matrices: two scipy conversions from matrices
    # instead of four (each an orthonormalisation through quaternions; the products are rotations to 1e-15)
    corr = Rotation.from_matrix(np.swapaxes(fwd, 1, 2) @ bwd).as_rotvec()
    out = fwd @ Rotation.from_rotvec(corr * alpha[:, None]).as_matrix()
    return Rotation.from_matrix(np.concatenate([out, R_kf[-1:]]))
