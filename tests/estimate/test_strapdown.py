"""Strapdown integration against analytic rigid-body motion (lever arm included)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic import make_recording

from mario_fg.data import GroundTruth, ImuStream, Recording
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import NavState, cumulative_quat_product, initial_state, integrate_imu, strapdown
from mario_fg.geometry import GRAVITY_W, rotation_from_wxyz, wxyz_from_rotation


def test_prefix_product_matches_sequential_product():
    dq = wxyz_from_rotation(Rotation.random(37, random_state=0))
    expected = [Rotation.identity()]
    for r in rotation_from_wxyz(dq):
        expected.append(expected[-1] * r)
    got = rotation_from_wxyz(cumulative_quat_product(dq))
    for k in range(37):
        assert (got[k].inv() * expected[k + 1]).magnitude() < 1e-12


def test_spinning_body_with_offset_sensor_stays_put():
    # Body spins about world z at w with its origin fixed; the IMU sits 7 cm to its left.
    w = 2.0
    dt = 1e-4
    t = np.arange(0, 3, dt)
    r_BS = Rotation.from_rotvec([0.3, -0.2, 1.0])
    t_BS = np.array([0.07, 0.01, -0.02])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = r_BS.as_matrix(), t_BS
    r_WB = Rotation.from_rotvec(np.outer(t, [0, 0, w]))
    r_WS = r_WB * r_BS
    omega_W = np.array([0, 0, w])
    a_sensor_W = np.cross(omega_W, np.cross(omega_W, r_WB.apply(t_BS)))
    accel = r_WS.inv().apply(a_sensor_W - GRAVITY_W)
    gyro = np.tile(r_BS.inv().apply([0, 0, w]), (len(t), 1))
    imu = ImuStream("imu", t, gyro, accel, T_B_S=T)
    start = NavState(0.0, np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
    tr = integrate_imu(imu, start)
    assert np.abs(tr.p).max() < 2e-3
    assert np.abs(tr.v).max() < 2e-3
    err = (rotation_from_wxyz(tr.q).inv() * r_WB).magnitude()
    assert err.max() < 1e-9


def test_constant_acceleration_parabola():
    dt = 1e-3
    t = np.arange(0, 2, dt)
    a = np.array([0.5, -0.2, 0.1])
    imu = ImuStream("imu", t, np.zeros((len(t), 3)), np.tile(a - GRAVITY_W, (len(t), 1)))
    tr = integrate_imu(imu, NavState(0.0, np.array([1.0, 0, 0, 0]), np.array([1.0, 2, 3]), np.array([0.3, 0, 0])))
    expected = np.array([1.0, 2, 3]) + np.outer(t, [0.3, 0, 0]) + 0.5 * np.outer(t**2, a)
    np.testing.assert_allclose(tr.p, expected, atol=1e-9)


def test_initial_state_from_truth_or_static_alignment():
    rec = make_recording()
    s = initial_state(rec)
    np.testing.assert_allclose(s.p, rec.ground_truth.p[0])
    rec.ground_truth = None
    s = initial_state(rec)
    up_B = rotation_from_wxyz(s.q).inv().apply([0, 0, 1.0])
    mean_f = rec.imu.accel[rec.imu.t < 0.5].mean(axis=0)
    np.testing.assert_allclose(up_B, mean_f / np.linalg.norm(mean_f), atol=1e-9)
    assert len(strapdown(rec)) == len(rec.imu.t)


def test_too_short_and_late_truth_are_refused():
    rec = make_recording()
    imu = ImuStream("imu", rec.imu.t[:1], rec.imu.gyro[:1], rec.imu.accel[:1])
    with pytest.raises(InputError, match="too short"):
        integrate_imu(imu, initial_state(rec))
    gt = rec.ground_truth
    late = Recording(imu=rec.imu, ground_truth=GroundTruth(t=gt.t + 1.0, p=gt.p, q=gt.q))
    with pytest.raises(InputError, match="ground truth starts"):
        initial_state(late)
