"""One-pass clock-offset search against the per-lag search it replaced, on simulated offsets."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d

from mario_fg.preprocess import time_offset
from mario_fg.preprocess.time_offset import GRID_HZ, SMOOTHING_SAMPLES, estimate_time_offset, lag_scores, shifted
from mario_fg.sim import SimConfig, simulate_recording


def _per_lag_scores(imu, imu2, max_lag_s):
    """The former search: resample, smooth, differentiate and normalise ``imu2`` once per lag."""

    def accel(stream, grid):
        w = stream.gyro @ stream.T_B_S[:3, :3].T
        w = np.column_stack([np.interp(grid, stream.t, w[:, k]) for k in range(3)])
        a = np.gradient(uniform_filter1d(w, SMOOTHING_SAMPLES, axis=0, mode="nearest"), grid, axis=0)
        a = a - a.mean(axis=0)
        return a / np.linalg.norm(a)

    start = max(imu.t[0], imu2.t[0]) + max_lag_s
    end = min(imu.t[-1], imu2.t[-1]) - max_lag_s
    grid = np.arange(start, end, 1.0 / GRID_HZ)
    a = accel(imu, grid)
    lags = np.arange(-int(max_lag_s * GRID_HZ), int(max_lag_s * GRID_HZ) + 1)
    return lags, np.array([np.sum(a * accel(imu2, grid + lag / GRID_HZ)) for lag in lags])


def _peak(lags, scores):
    k = int(np.argmax(scores))
    y0, y1, y2 = scores[k - 1 : k + 2]
    return (lags[k] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) / GRID_HZ


@pytest.fixture(scope="module")
def walk():
    return simulate_recording(SimConfig(duration=12.0, seed=11))


def _true_offset(rec):
    """imu2's clock offset relative to imu's, from the simulator's error record (s)."""
    errors = rec.metadata["sensor_errors"]
    return errors[rec.imu2.name]["time_offset"] - errors[rec.imu.name]["time_offset"]


@pytest.mark.parametrize("offset", [-0.0437, 0.0, 0.0071])
def test_one_pass_matches_the_per_lag_search(walk, offset):
    imu2 = shifted(walk.imu2, -offset)
    lags, scores = lag_scores(walk.imu, imu2, 0.05)
    ref_lags, ref_scores = _per_lag_scores(walk.imu, imu2, 0.05)
    np.testing.assert_array_equal(lags, ref_lags)
    np.testing.assert_allclose(scores, ref_scores, atol=1e-4)
    est = estimate_time_offset(walk.imu, imu2, 0.05)
    assert est == pytest.approx(_peak(ref_lags, ref_scores), abs=0.1 / GRID_HZ)
    assert est == pytest.approx(offset + _true_offset(walk), abs=0.2 / GRID_HZ)


def test_offset_recovered_relative_to_the_unshifted_estimate(walk):
    base = estimate_time_offset(walk.imu, walk.imu2, 0.1)
    assert base == pytest.approx(_true_offset(walk), abs=0.2 / GRID_HZ)
    for offset in (-0.0913, -0.0213, 0.0034, 0.0456):
        assert estimate_time_offset(walk.imu, shifted(walk.imu2, -offset), 0.1) - base == pytest.approx(offset, abs=0.1 / GRID_HZ)


def test_border_peak_or_short_overlap_gives_zero(walk):
    assert estimate_time_offset(walk.imu, shifted(walk.imu2, -0.05), 0.02) == 0.0
    short = shifted(walk.imu2, -11.5)
    assert time_offset.lag_scores(walk.imu, short, 0.1)[0].size == 0
    assert estimate_time_offset(walk.imu, short, 0.1) == 0.0
