"""Preprocessing on analytic inputs: ISA altitude, magnetometer heading, gravity removal, CPF-world."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mario_fg.data.trajectory import Trajectory
from mario_fg.geometry import GRAVITY_W, heading, rotation_from_wxyz, wxyz_from_rotation
from mario_fg.preprocess.baro import (
    altitude_to_pressure,
    baro_altitude_velocity,
    moving_average,
    pressure_to_altitude,
)
from mario_fg.preprocess.cpf_world import device_to_cpf, reference_index, to_cpf_world
from mario_fg.preprocess.gravity import linear_acceleration
from mario_fg.preprocess.mag import dip_angle, mag_heading, up_from_attitude


def test_isa_altitude_known_values():
    # ISA table: 101325 Pa at 0 m, 89874.6 Pa at 1000 m, 54019.9 Pa at 5000 m (U.S. Standard Atmosphere 1976).
    np.testing.assert_allclose(pressure_to_altitude([101325.0, 89874.6, 54019.9]), [0.0, 1000.0, 5000.0], atol=1.5)
    assert pressure_to_altitude(101325.0) == 0.0
    h = np.linspace(-200, 3000, 50)
    np.testing.assert_allclose(pressure_to_altitude(altitude_to_pressure(h)), h, atol=1e-8)
    # near sea level one metre is about 12 Pa
    assert altitude_to_pressure(0.0) - altitude_to_pressure(1.0) == pytest.approx(12.0, rel=0.02)


def test_baro_altitude_and_vertical_velocity_on_a_ramp():
    t = np.arange(0, 60, 0.005)
    h_true = 100 + 0.2 * t
    h, v = baro_altitude_velocity(t, altitude_to_pressure(h_true))
    inner = slice(1000, -1000)
    np.testing.assert_allclose(h[inner], h_true[inner], atol=1e-6)
    np.testing.assert_allclose(v[inner], 0.2, atol=1e-6)


def test_moving_average_centred_and_causal():
    x = np.arange(10.0)
    np.testing.assert_allclose(moving_average(x, 3)[1:-1], x[1:-1])
    c = moving_average(x, 3, causal=True)
    np.testing.assert_allclose(c[2:], x[1:-1])
    assert c[0] == 0.0
    with pytest.raises(ValueError):
        moving_average(x, 0)


def _field_in_body(R_W_B, heading_north_deg=0.0, inclination_deg=60.0, strength=50.0):
    """Earth field in an ENU world (declination 0), expressed in B."""
    inc = np.radians(inclination_deg)
    m_W = strength * np.array([0.0, np.cos(inc), -np.sin(inc)])
    return R_W_B.inv().apply(m_W)


@pytest.mark.parametrize("seed", range(5))
def test_mag_heading_matches_attitude_including_tilted_heads(seed):
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(-np.pi, np.pi, 200)
    pitch = rng.uniform(-np.radians(60), np.radians(60), 200)
    roll = rng.uniform(-np.radians(45), np.radians(45), 200)
    # CPF (+X left, +Y up, +Z forward), level and facing north: columns are B's axes in ENU.
    level = Rotation.from_matrix(np.column_stack([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]]))
    assert np.allclose(level.apply([0, 0, 1.0]), [0, 1, 0])  # forward = north
    R = Rotation.from_euler("z", yaw[:, None]) * level * Rotation.from_euler("XZ", np.column_stack([pitch, roll]))
    m_B = _field_in_body(R)
    up_B = R.inv().apply([0, 0, 1.0])
    psi = mag_heading(m_B, up_B)
    theta = heading(R.as_matrix())
    expected = np.pi / 2 - theta  # compass heading from north towards east, ENU world
    err = (psi - expected + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(err, 0.0, atol=1e-9)
    np.testing.assert_allclose(dip_angle(m_B, up_B), np.radians(60), atol=1e-9)


def test_mag_heading_cardinal_directions():
    # forward = east -> 90 deg; up from attitude, not from ground truth vectors.
    R = Rotation.from_matrix(np.column_stack([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]))
    q = wxyz_from_rotation(R)[None]
    psi = mag_heading(_field_in_body(R)[None], up_from_attitude(q))
    assert psi[0] == pytest.approx(np.pi / 2)


def test_gravity_removal_at_rest_and_in_motion():
    rng = np.random.default_rng(0)
    r = Rotation.random(100, random_state=1)
    a_W = rng.normal(0, 2, (100, 3))
    f_B = r.inv().apply(a_W - GRAVITY_W)
    q = wxyz_from_rotation(r)
    np.testing.assert_allclose(linear_acceleration(f_B, q, "world"), a_W, atol=1e-12)
    np.testing.assert_allclose(linear_acceleration(f_B, q, "body"), r.inv().apply(a_W), atol=1e-12)
    at_rest = r.inv().apply(-GRAVITY_W)
    np.testing.assert_allclose(linear_acceleration(at_rest, q), 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        linear_acceleration(f_B, q, "sensor")


def test_cpf_world_stages():
    t = np.arange(0, 40, 0.5)
    yaw = 0.3 + 0.05 * t
    # CPF poses in a Z-up world: level head facing the direction (cos yaw, sin yaw, 0).
    fwd = np.column_stack([np.cos(yaw), np.sin(yaw), 0 * t])
    up = np.tile([0, 0, 1.0], (len(t), 1))
    left = np.cross(up, fwd)
    R = Rotation.from_matrix(np.stack([left, up, fwd], axis=2))
    p = np.column_stack([2 * t, np.sin(t), 1.7 + 0 * t])
    traj = Trajectory(t=t, p=p, q=wxyz_from_rotation(R))
    out, R_wc, p_ref = to_cpf_world(traj)
    k = reference_index(t)
    assert t[k] == 30.0
    np.testing.assert_allclose(out.p[k], 0.0, atol=1e-12)
    # at t0 the CPF coincides with CPF-world (level head): identity orientation
    np.testing.assert_allclose(rotation_from_wxyz(out.q[k]).as_matrix(), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R_wc[:, 1], [0, 0, 1])
    # CPF-world is Y up: heights become y, distances are preserved
    np.testing.assert_allclose(out.p[:, 1], p[:, 2] - p[k, 2], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out.p - out.p[0], axis=1), np.linalg.norm(p - p[0], axis=1), atol=1e-9)
    # short sequences use the first pose
    assert reference_index(t[:10]) == 0


def test_device_to_cpf_moves_origin_by_the_extrinsic():
    t = np.arange(3.0)
    r = Rotation.from_rotvec([[0, 0, 0], [0, 0, np.pi / 2], [np.pi / 2, 0, 0]])
    traj = Trajectory(t=t, p=np.zeros((3, 3)), q=wxyz_from_rotation(r))
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0, np.pi, 0]).as_matrix()
    T[:3, 3] = [0.1, 0, 0]
    out = device_to_cpf(traj, T)
    np.testing.assert_allclose(out.p, r.apply([0.1, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(
        rotation_from_wxyz(out.q).as_matrix(), (r * Rotation.from_matrix(T[:3, :3])).as_matrix(), atol=1e-12
    )


def test_relative_imu_clock_offset_is_recovered():
    from synthetic import kinematic_recording

    from mario_fg.preprocess.time_offset import estimate_time_offset, shifted

    rec = kinematic_recording(20.0)
    assert abs(estimate_time_offset(rec.imu, rec.imu2)) < 1e-6
    for offset in (-0.0035, 0.002, 0.0071):
        assert estimate_time_offset(rec.imu, shifted(rec.imu2, -offset)) == pytest.approx(offset, abs=1e-5)
    # noise-dominated angular accelerations give no reliable peak: no correction
    noisy = kinematic_recording(20.0, noise=True)
    assert estimate_time_offset(noisy.imu, noisy.imu2) == 0.0
