"""Relative clock offset between two IMUs on one rigid body, from their angular rates.

Both gyros measure the same body angular velocity (after rotating into B), so the lag that
maximises the cross-correlation of w_B(t) and w2_B(t + tau) is the offset tau of the second
clock (second-IMU time = first-IMU time + tau at the same instant). Rates are interpolated
onto a common 1 kHz grid, smoothed over 50 ms (sensor noise) and differentiated (angular
acceleration sharpens the peak of slow motions); the normalised correlation, over the three
axes, is scanned over +-``max_lag_s`` and refined to sub-sample precision by a parabola
through the peak. A peak on the border of the search range, or a weak one, means no reliable
estimate: the offset is then 0. Aria's online calibration reports offsets of a few
milliseconds per sensor.

One pass: both IMUs are resampled, smoothed and differentiated once, on the common grid
widened by the search range; the first IMU's samples inside the range are correlated with
every window of the second's (all lags in one FFT cross-correlation, the windows' means and norms
from cumulative sums). The per-lag search this replaced resampled, smoothed and
differentiated the second IMU once per lag (201 passes at +-0.1 s, 100-200x the CPU time);
the scores agree to ~1e-4 and the offsets to < 0.1 sample on simulated walks
(``tests/preprocess/test_time_offset.py``). They differ only at the excerpt's ends: the
former search smoothed each window with its own edge effects; here the correlated window
stops ``SMOOTHING_SAMPLES`` short of both ends, which no lag's window reaches.
"""

from __future__ import annotations

import numpy as np
from scipy import fft
from scipy.ndimage import uniform_filter1d

from mario_fg.data.recording import ImuStream

GRID_HZ = 1000.0


MIN_CORRELATION = 0.9
SMOOTHING_SAMPLES = 50


def _body_accelerations(imu: ImuStream, grid: np.ndarray) -> np.ndarray:
    """Angular acceleration in B (rad/s^2) on the uniform ``grid`` (s), shape (len(grid), 3)."""
    w = imu.gyro @ imu.T_B_S[:3, :3].T
    w = np.column_stack([np.interp(grid, imu.t, w[:, k]) for k in range(3)])
    return np.gradient(uniform_filter1d(w, SMOOTHING_SAMPLES, axis=0, mode="nearest"), 1.0 / GRID_HZ, axis=0)


def lag_scores(imu: ImuStream, imu2: ImuStream, max_lag_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Integer lags (grid samples, 1/GRID_HZ s each) and their normalised correlations in [-1, 1].

    Score of lag L: the zero-mean, unit-norm angular accelerations of ``imu`` on the common
    grid t_k, dotted with those of ``imu2`` at t_k + L / GRID_HZ (over all samples and axes).
    Empty arrays when the IMUs overlap by less than 1 s beyond the search range.
    """
    m = int(max_lag_s * GRID_HZ)
    start = max(imu.t[0], imu2.t[0]) + max_lag_s
    end = min(imu.t[-1], imu2.t[-1]) - max_lag_s
    if end - start < 1.0:
        return np.zeros(0, dtype=int), np.zeros(0)
    n = len(np.arange(start, end, 1.0 / GRID_HZ))
    wide = start + np.arange(-m, n + m) / GRID_HZ
    pad = SMOOTHING_SAMPLES  # the filter's and gradient's edge effects stay out of every window
    a = _body_accelerations(imu, wide)[m + pad : m + n - pad]
    a -= a.mean(axis=0)
    a /= max(float(np.linalg.norm(a)), 1e-12)
    b = _body_accelerations(imu2, wide)[pad : n + 2 * m - pad]
    n = len(a)
    lags = np.arange(-m, m + 1)
    # sum_k a_k . b_{k+L} for all L at once (FFT; np.correlate took 4x longer on 20 min); a is
    # zero-mean per axis, so b's window mean drops out of the numerator
    size = fft.next_fast_len(len(b), real=True)
    spectrum = np.sum(np.conj(fft.rfft(a, size, axis=0)) * fft.rfft(b, size, axis=0), axis=1)
    num = fft.irfft(spectrum, size)[: 2 * m + 1]
    c1 = np.vstack([np.zeros((1, 3)), np.cumsum(b, axis=0)])
    c2 = np.vstack([np.zeros((1, 3)), np.cumsum(b * b, axis=0)])
    s1 = c1[n:] - c1[:-n]
    s2 = c2[n:] - c2[:-n]
    norm2 = np.sum(s2 - s1 * s1 / n, axis=1)
    return lags, num / np.sqrt(np.maximum(norm2, 1e-24))


def estimate_time_offset(imu: ImuStream, imu2: ImuStream, max_lag_s: float = 0.02) -> float:
    """Offset tau (s) such that ``imu2`` at time t + tau saw what ``imu`` saw at time t."""
    lags, scores = lag_scores(imu, imu2, max_lag_s)
    if len(lags) < 3:
        return 0.0
    k = int(np.argmax(scores))
    if k in (0, len(lags) - 1) or scores[k] < MIN_CORRELATION:
        return 0.0
    y0, y1, y2 = scores[k - 1 : k + 2]
    denom = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float((lags[k] + frac) / GRID_HZ)


def shifted(imu: ImuStream, offset_s: float) -> ImuStream:
    """A copy of ``imu`` with timestamps moved onto the reference clock (t - offset)."""
    return ImuStream(
        name=imu.name, t=imu.t - offset_s, gyro=imu.gyro, accel=imu.accel, T_B_S=imu.T_B_S, noise=imu.noise, temperature=imu.temperature
    )
