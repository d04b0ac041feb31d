"""Time windows of a recording (memory and HDF5 file agree) and the windowed fixed-lag smoother."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from synthetic import kinematic_recording, make_recording

from mario_fg.data.h5format import save_recording
from mario_fg.data.windows import MARGIN_S, FileWindows, MemoryWindows
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.incremental import solve_incremental

SETTINGS = settings(max_examples=20, derandomize=True, database=None, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
REC = make_recording(duration=4.0)


@pytest.fixture(scope="module")
def rec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("windows") / "rec.h5"
    save_recording(REC, path)
    return path


@SETTINGS
@given(a=st.floats(0.0, 3.9), length=st.floats(0.01, 5.0))
def test_file_and_memory_windows_agree_and_cover_the_span(rec_file, a, length):
    b = a + length
    # memory holds float seconds, the file integer ns: at an exact tie with a sample they may differ by one
    ties = [np.min(np.abs(s.t - x)) for s in REC.streams().values() for x in (a, b, a - MARGIN_S, b + MARGIN_S)]
    assume(min(ties) > 1e-7)
    mem, disk = MemoryWindows(REC).window(a, b), FileWindows(rec_file).window(a, b)
    assert mem.streams().keys() == disk.streams().keys() == REC.streams().keys()
    for role, s in mem.streams().items():
        d = disk.streams()[role]
        assert len(s.t) == len(d.t) and np.max(np.abs(s.t - d.t), initial=0.0) < 1e-9
        for key in ("gyro", "accel", "field", "pressure", "temperature"):
            if getattr(s, key, None) is not None:
                np.testing.assert_array_equal(getattr(s, key), getattr(d, key))
        margin = 0.0 if role == "imu" else MARGIN_S
        full = REC.streams()[role].t
        inside = full[(full >= a - margin) & (full <= b + margin)]
        np.testing.assert_array_equal(s.t, inside)
    gt = mem.ground_truth
    assert gt.lower_body is None and np.all((gt.t >= a - MARGIN_S) & (gt.t <= b + MARGIN_S))


def test_windowed_fixed_lag_matches_one_window():
    """Windows of 2 s (lag 0.5 s) hand the marginal over: the same keyframes, and poses that differ
    from the single-window run by a few percent of the estimate's own error (measured: 8 mm
    against 0.67 m)."""
    rec = kinematic_recording(5.0, seed=1, noise=True)
    config = GraphConfig(sensors=SENSOR_SETS["baro"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = solve_incremental(rec, config, "fixed-lag", 0.5, window_s=1e9)
        parts = solve_incremental(rec, config, "fixed-lag", 0.5, window_s=2.0)
    np.testing.assert_array_equal(whole.trajectory.t, parts.trajectory.t)
    assert len(parts.update_times_s) > len(whole.update_times_s)  # the lag after each boundary is solved twice
    truth = np.column_stack([np.interp(whole.trajectory.t, rec.ground_truth.t, rec.ground_truth.p[:, k]) for k in range(3)])
    error = np.max(np.linalg.norm(whole.trajectory.p - truth, axis=1))
    gap = np.max(np.linalg.norm(parts.trajectory.p - whole.trajectory.p, axis=1))
    assert gap < 0.05 * error and gap < 0.05


def test_windowed_fixed_lag_with_the_magnetometer_keeps_a_bias_per_keyframe():
    """The default GraphConfig (IMU-bias nodes where the magnetometer is) in the windowed fixed-lag
    smoother: a bias state per keyframe there, so windows of 1.95 / 2.0 / 2.45 s (boundaries inside
    and at the start of a would-be node) hand over as without nodes."""
    rec = kinematic_recording(6.0, seed=1, noise=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = solve_incremental(rec, GraphConfig(sensors=SENSOR_SETS["all"]), "fixed-lag", 0.5, window_s=1e9)
        for window_s in (1.95, 2.0, 2.45):
            parts = solve_incremental(rec, GraphConfig(sensors=SENSOR_SETS["all"]), "fixed-lag", 0.5, window_s=window_s)
            assert np.max(np.linalg.norm(parts.trajectory.p - whole.trajectory.p, axis=1)) < 0.05, window_s
