"""Resampling to the 200 Hz network grid."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic import make_recording

from mario_fg.data.resample import common_span, resample, slerp
from mario_fg.errors import InputError
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation


def _smooth(t):
    return np.column_stack([np.sin(2 * np.pi * 1.3 * t), np.cos(2 * np.pi * 0.7 * t), 0.5 * t])


def test_grid_spans_the_common_interval(recording):
    out = resample(recording)
    start, end = common_span(recording)
    assert out.t[0] == pytest.approx(start) and out.t[-1] <= end + 1e-12
    np.testing.assert_allclose(np.diff(out.t), 0.005, atol=1e-12)
    for arr in (out.imu.gyro, out.imu2.accel, out.mag, out.gt_p, out.gt_q, out.gt_v):
        assert len(arr) == len(out.t)
    assert out.pressure.shape == out.t.shape and out.lower_body.joint_pos.shape == (len(out.t), 9, 3)
    assert set(np.unique(out.activity)) == {0, 1}


def test_resampling_error_on_smooth_signals():
    rec = make_recording()
    for s in (rec.imu, rec.imu2):
        s.gyro = _smooth(s.t)
        s.accel = _smooth(s.t) + [0, 9.81, 0]
    rec.mag.field = 40 * _smooth(rec.mag.t) + 10
    rec.baro.pressure = 100_000 + 50 * np.sin(rec.baro.t)
    out = resample(rec, frame="sensor")
    inner = slice(5, -5)
    # IMU: box filter of one grid step + linear interpolation: error ~ (pi f T)^2 / 6 relative
    np.testing.assert_allclose(out.imu.gyro[inner], _smooth(out.t)[inner], atol=2e-4)
    np.testing.assert_allclose(out.imu2.gyro[inner], _smooth(out.t)[inner], atol=2e-4)
    # 10 Hz magnetometer interpolated linearly: error <= f''max * dt^2 / 8
    bound = 40 * (2 * np.pi * 1.3) ** 2 * 0.1**2 / 8
    assert np.max(np.abs(out.mag - (40 * _smooth(out.t) + 10))) <= bound
    assert np.max(np.abs(out.pressure - (100_000 + 50 * np.sin(out.t)))) <= 50 * 0.02**2 / 8 + 1e-9


def test_body_frame_rotates_by_the_extrinsic():
    rec = make_recording()
    R = Rotation.from_rotvec([0.1, 1.2, -0.3]).as_matrix()
    rec.imu2.T_B_S[:3, :3] = R
    body = resample(rec, frame="body")
    sensor = resample(rec, frame="sensor")
    np.testing.assert_allclose(body.imu2.accel, sensor.imu2.accel @ R.T, atol=1e-12)
    np.testing.assert_allclose(body.imu.gyro, sensor.imu.gyro, atol=1e-12)
    with pytest.raises(ValueError):
        resample(rec, frame="world")


def test_slerp_midpoint_and_non_overlapping_streams():
    q = wxyz_from_rotation(Rotation.from_rotvec([[0, 0, 0], [0, 0, 1.0]]))
    mid = slerp(np.array([0.5]), np.array([0.0, 1.0]), q)
    assert rotation_from_wxyz(mid).as_rotvec()[0] == pytest.approx([0, 0, 0.5])
    rec = make_recording()
    rec.baro.t = rec.baro.t + 100.0
    with pytest.raises(InputError, match="overlap"):
        resample(rec)
