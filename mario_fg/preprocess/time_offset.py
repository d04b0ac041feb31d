"""Relative clock offset between two IMUs on one rigid body, from their angular rates.

Both gyros measure the same body angular velocity (after rotating into B), so the lag that
maximises the cross-correlation of w_B(t) and w2_B(t + tau) is the offset tau of the second
clock (second-IMU time = first-IMU time + tau at the same instant). Rates are interpolated
onto a common 1 kHz grid, smoothed over 50 ms (sensor noise) and differentiated (angular
acceleration sharpens the peak of slow motions); the normalised correlation, over the three axes, is scanned over +-``max_lag_s``
and refined to sub-sample precision by a parabola through the peak. A peak on the border of
the search range, or a weak one, means no reliable estimate: the offset is then 0.
Aria's online calibration reports offsets of a few milliseconds per sensor.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from mario_fg.data.recording import ImuStream

GRID_HZ = 1000.0


MIN_CORRELATION = 0.9
SMOOTHING_SAMPLES = 50


def _body_accelerations(imu: ImuStream, grid: np.ndarray) -> np.ndarray:
    """Angular acceleration in B on ``grid``, zero mean, unit norm (flattened over axes)."""
    w = imu.gyro @ imu.T_B_S[:3, :3].T
    w = np.column_stack([np.interp(grid, imu.t, w[:, k]) for k in range(3)])
    a = np.gradient(uniform_filter1d(w, SMOOTHING_SAMPLES, axis=0, mode="nearest"), grid, axis=0)
    a = a - a.mean(axis=0)
    return a / max(float(np.linalg.norm(a)), 1e-12)


def estimate_time_offset(imu: ImuStream, imu2: ImuStream, max_lag_s: float = 0.02) -> float:
    """Offset tau (s) such that ``imu2`` at time t + tau saw what ``imu`` saw at time t."""
    start = max(imu.t[0], imu2.t[0]) + max_lag_s
    end = min(imu.t[-1], imu2.t[-1]) - max_lag_s
    if end - start < 1.0:
        return 0.0
    grid = np.arange(start, end, 1.0 / GRID_HZ)
    a = _body_accelerations(imu, grid)
    lags = np.arange(-int(max_lag_s * GRID_HZ), int(max_lag_s * GRID_HZ) + 1)
    scores = np.array([np.sum(a * _body_accelerations(imu2, grid + lag / GRID_HZ)) for lag in lags])
    k = int(np.argmax(scores))
    if k in (0, len(lags) - 1) or scores[k] < MIN_CORRELATION:
        return 0.0
    frac = 0.0
    if 0 < k < len(lags) - 1:
        y0, y1, y2 = scores[k - 1 : k + 2]
        denom = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float((lags[k] + frac) / GRID_HZ)


def shifted(imu: ImuStream, offset_s: float) -> ImuStream:
    """A copy of ``imu`` with timestamps moved onto the reference clock (t - offset)."""
    return ImuStream(
        name=imu.name, t=imu.t - offset_s, gyro=imu.gyro, accel=imu.accel, T_B_S=imu.T_B_S, noise=imu.noise, temperature=imu.temperature
    )
