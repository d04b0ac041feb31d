"""Moving an IMU to the body origin: the rigid-body lever-arm terms, and the builder's memo."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import ImuStream
from mario_fg.geometry import cross
from mario_fg.preprocess.lever_arm import body_origin_memo, imu_at_body_origin


def _rigid_body_imu(r: np.ndarray, R_B_S: np.ndarray, rate_hz: float = 1000.0, duration: float = 2.0) -> tuple[ImuStream, np.ndarray, np.ndarray]:
    """An IMU at ``r`` (m, in B) turned by ``R_B_S`` on a body spinning w_B(t) = (sin t, cos 2t, 0.5 t)
    with specific force f_B(t) at the origin: (the stream, w_B, f_B). The sensor reads
    R_S_B (f_B + alpha x r + w x (w x r)), alpha = dw/dt analytic."""
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    w_B = np.column_stack([np.sin(t), np.cos(2 * t), 0.5 * t])
    alpha = np.column_stack([np.cos(t), -2 * np.sin(2 * t), np.full_like(t, 0.5)])
    f_B = np.column_stack([0.3 * np.cos(3 * t), np.full_like(t, 9.81), 0.1 * t])
    f_S = (f_B + np.cross(alpha, r) + np.cross(w_B, np.cross(w_B, r))) @ R_B_S
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_B_S, r
    return ImuStream(name="imu", t=t, gyro=w_B @ R_B_S, accel=f_S, T_B_S=T), w_B, f_B


def test_lever_arm_terms_are_removed():
    r = np.array([0.07, -0.02, 0.03])
    R = Rotation.from_euler("xyz", [10, -20, 35], degrees=True).as_matrix()
    imu, w_B, f_B = _rigid_body_imu(r, R)
    body = imu_at_body_origin(imu)
    assert np.allclose(body.T_B_S, np.eye(4))
    np.testing.assert_allclose(body.gyro, w_B, atol=1e-12)
    # the central difference of w_B is second order: 1 ms steps leave ~1e-7 m/s^2 inside, first order at the ends
    np.testing.assert_allclose(body.accel[1:-1], f_B[1:-1], atol=1e-5)
    centripetal_only = imu.accel @ R.T - np.cross(w_B, np.cross(w_B, r))
    assert np.max(np.abs(centripetal_only - f_B)) > 0.05  # the tangential term matters here (> 5 cm/s^2)


def test_body_origin_memo_moves_each_stream_once():
    imu, _, _ = _rigid_body_imu(np.array([0.07, 0.0, 0.0]), np.eye(3))
    other = ImuStream(name="imu2", t=imu.t, gyro=imu.gyro.copy(), accel=imu.accel.copy(), T_B_S=imu.T_B_S.copy())
    assert imu_at_body_origin(imu) is not imu_at_body_origin(imu)  # outside a block: a fresh copy each call
    with body_origin_memo():
        first = imu_at_body_origin(imu)
        with body_origin_memo():
            assert imu_at_body_origin(imu) is first  # a nested block shares the memo
        assert imu_at_body_origin(imu) is first
        moved_other = imu_at_body_origin(other)
        assert moved_other is not first
    np.testing.assert_array_equal(moved_other.accel, first.accel)
    np.testing.assert_array_equal(imu_at_body_origin(imu).accel, first.accel)
    with body_origin_memo():
        assert imu_at_body_origin(imu) is not first  # a new block starts empty


def test_cross_matches_numpy_bitwise():
    rng = np.random.default_rng(3)
    a, b, r = rng.normal(size=(1000, 3)), rng.normal(size=(1000, 3)), rng.normal(size=3)
    np.testing.assert_array_equal(cross(a, b), np.cross(a, b))
    np.testing.assert_array_equal(cross(a, r), np.cross(a, r))
    np.testing.assert_array_equal(cross(r, a), np.cross(r, a))
    np.testing.assert_array_equal(cross(a[:, None, :], b[None, :5, :]), np.cross(a[:, None, :], b[None, :5, :]))
