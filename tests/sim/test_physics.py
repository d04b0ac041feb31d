"""Physics of the simulator in the noise-free setting: IMU, barometer, gait, head motion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch
from scipy.spatial.transform import Rotation

from mario_fg.geometry import GRAVITY_W, rotation_from_wxyz
from mario_fg.sim import SimConfig, simulate
from mario_fg.sim.activities import ACTIVITY_NAMES
from mario_fg.sim.barometer import altitude_to_pressure
from mario_fg.sim.device import sensor_extrinsics
from mario_fg.sim.gait import forward_kinematics
from mario_fg.sim.imu import ideal_imu
from mario_fg.sim.plot import leg_angles
from mario_fg.sim.trajectory import (
    DeviceTrajectory,
    cpf_angles,
    cpf_quaternion,
    cpf_rotation,
)


@pytest.fixture(scope="module")
def walk():
    return simulate(SimConfig(scenario="walk", duration=60.0, seed=0, noise_free=True))


@pytest.fixture(scope="module")
def stairs():
    return simulate(SimConfig(scenario="stairs", duration=90.0, seed=2, noise_free=True))


def _true_sensor_pose(sim, imu):
    """R_W_S (N,3,3) and p_W_S (N,3) of an IMU at its own sample times (noise-free: no offset)."""
    p_b, R_w_b = sim.trajectory.pose(imu.t)
    return R_w_b @ imu.T_B_S[:3, :3], p_b + R_w_b @ imu.T_B_S[:3, 3]


def _longest(sim, activity: str):
    """(start time s, segment) of the longest bout of ``activity`` in the schedule."""
    start, best = 0.0, None
    for seg in sim.schedule:
        if seg.activity == activity and (best is None or seg.duration > best[1].duration):
            best = (start, seg)
        start += seg.duration
    return best


def test_accelerometer_at_rest_reads_minus_gravity_in_sensor_frame():
    rng = np.random.default_rng(5)
    angles = rng.uniform(-0.6, 0.6, 3)
    t = np.linspace(0.0, 2.0, 201)
    traj = DeviceTrajectory(t, np.tile([1.0, -2.0, 1.6], (len(t), 1)), np.tile(angles, (len(t), 1)))
    kin = traj.evaluate(np.linspace(0.1, 1.9, 500))
    for T_B_S in sensor_extrinsics().values():
        gyro, accel = ideal_imu(kin, T_B_S)
        R_w_s = kin.R @ T_B_S[:3, :3]
        expected = np.einsum("nji,j->ni", R_w_s, -GRAVITY_W)
        np.testing.assert_allclose(accel, expected, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(accel, axis=1), 9.81, atol=1e-9)
        np.testing.assert_allclose(gyro, 0.0, atol=1e-12)
    # the up axis of the head is the world up: the body-frame reading points along +Y_B
    f_b = np.einsum("nji,j->ni", kin.R, -GRAVITY_W)
    level = DeviceTrajectory(t, np.zeros((len(t), 3)), np.zeros((len(t), 3))).evaluate(t[5:-5])
    np.testing.assert_allclose(
        np.einsum("nji,j->ni", level.R, -GRAVITY_W), np.tile([0.0, 9.81, 0.0], (len(level.t), 1)), atol=1e-12
    )
    assert f_b.shape == (500, 3)


def test_gyro_integration_reproduces_orientation(walk):
    imu = walk.recording.imu
    R_true, _ = _true_sensor_pose(walk, imu)
    R = Rotation.from_matrix(R_true[0])
    dt = np.diff(imu.t)
    w_mid = 0.5 * (imu.gyro[1:] + imu.gyro[:-1])
    steps = Rotation.from_rotvec(w_mid * dt[:, None])
    worst = 0.0
    for k in range(len(dt)):
        R = R * steps[k]
        if k % 5000 == 4999 or k == len(dt) - 1:
            err = (Rotation.from_matrix(R_true[k + 1]).inv() * R).magnitude()
            worst = max(worst, err)
    assert np.abs(imu.gyro).max() > 0.5, "the head must actually rotate"
    assert worst < 2e-4, f"orientation error {np.rad2deg(worst):.4f} deg after gyro integration"


def test_double_integration_of_specific_force_reproduces_position(walk):
    imu = walk.recording.imu
    t_walk, _ = _longest(walk, "walk")
    sel = (imu.t >= t_walk) & (imu.t < t_walk + 20.0)
    n = int(sel.sum())
    R_w_s, p_s = _true_sensor_pose(walk, imu)
    R_w_s, p_s = R_w_s[sel], p_s[sel]
    a_w = np.einsum("nij,nj->ni", R_w_s, imu.accel[sel]) + GRAVITY_W
    t = imu.t[sel]
    dt = np.diff(t)[:, None]
    kin0 = walk.trajectory.evaluate(t[:1])
    r = imu.T_B_S[:3, 3]
    v0 = kin0.v[0] + kin0.R[0] @ np.cross(kin0.omega[0], r)
    v = np.vstack([v0, v0 + np.cumsum(0.5 * (a_w[1:] + a_w[:-1]) * dt, axis=0)])
    p = np.vstack([p_s[0], p_s[0] + np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, axis=0)])
    travelled = np.linalg.norm(p_s[n - 1] - p_s[0])
    err = np.linalg.norm(p - p_s, axis=1).max()
    assert travelled > 5.0
    assert err < 5e-3, f"position error {err:.2e} m after 20 s of double integration"


def test_imu_difference_equals_lever_arm_terms(walk):
    ext = sensor_extrinsics()
    T1, T2 = ext["imu-right"], ext["imu-left"]
    t = np.arange(5.0, 40.0, 2e-4)
    kin = walk.trajectory.evaluate(t)
    g1, f1 = ideal_imu(kin, T1)
    _, f2 = ideal_imu(kin, T2)
    diff_b = f1 @ T1[:3, :3].T - f2 @ T2[:3, :3].T
    omega = g1 @ T1[:3, :3].T
    alpha = np.gradient(omega, t, axis=0)  # from the gyro alone, numerically
    r = T1[:3, 3] - T2[:3, 3]
    lever = np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    inner = slice(2, -2)
    assert np.abs(diff_b[inner]).max() > 0.01, "lever-arm effect must be visible"
    np.testing.assert_allclose(diff_b[inner], lever[inner], atol=5e-5)


def test_barometer_altitude_round_trip(stairs):
    baro = stairs.recording.baro
    elevation = stairs.recording.metadata["site"]["elevation_m"]
    try:
        from mario_fg.preprocess.baro import pressure_to_altitude
    except ImportError:
        pressure_to_altitude = None
    if pressure_to_altitude is None:
        h = 288.15 / 0.0065 * (1.0 - (baro.pressure / 101325.0) ** (287.05 * 0.0065 / 9.80665))
    else:
        h = pressure_to_altitude(baro.pressure)
    p_b, R = stairs.trajectory.pose(baro.t)
    z = p_b[:, 2] + R[:, 2, :] @ baro.T_B_S[:3, 3]
    assert np.ptp(z) > 1.0, "the stairs scenario must change height"
    np.testing.assert_allclose(h - elevation, z, atol=1e-6)
    # the forward model is the ISA standard atmosphere: 89874.6 Pa at 1000 m
    assert altitude_to_pressure(1000.0) == pytest.approx(89874.6, abs=0.5)
    assert altitude_to_pressure(0.0) == pytest.approx(101325.0)


def test_stance_foot_is_fixed_in_world(walk):
    body = walk.body
    lb = walk.recording.ground_truth.lower_body
    for side, foot in ((0, 4), (1, 8)):
        contact = body.contact[:, side]
        both = contact[1:] & contact[:-1]
        vel = np.linalg.norm(np.diff(lb.joint_pos[:, foot], axis=0), axis=1) * 100.0
        moving = np.linalg.norm(np.diff(lb.joint_pos[:, 0], axis=0), axis=1) * 100.0
        assert both.sum() > 1000
        assert vel[both].max() < 1e-9, f"stance foot slides at {vel[both].max():.3g} m/s"
        assert vel[~both].max() > 1.0, "swing feet must move"
        assert np.median(moving) > 0.3 or side == 1


def test_joint_chain_is_rigid_and_fk_reproduces_positions(walk):
    lb = walk.recording.ground_truth.lower_body
    rest = np.asarray(walk.recording.metadata["lower_body_rest_offsets_m"])
    R_local = rotation_from_wxyz(lb.joint_rot.reshape(-1, 4)).as_matrix().reshape(-1, 9, 3, 3)
    P = forward_kinematics(lb.joint_pos[:, 0], R_local, rest)
    np.testing.assert_allclose(P, lb.joint_pos, atol=1e-9)
    subj = walk.subject
    for a, b, length in ((1, 2, subj.thigh), (2, 3, subj.shank), (5, 6, subj.thigh), (6, 7, subj.shank)):
        np.testing.assert_allclose(np.linalg.norm(lb.joint_pos[:, b] - lb.joint_pos[:, a], axis=1), length, atol=1e-9)


def test_foot_height_matches_ground_including_stairs(stairs):
    body = stairs.body
    lb = stairs.recording.ground_truth.lower_body
    ground = body.ground
    heights = []
    for st in body.footsteps:
        k = (lb.t >= st.t_land) & (lb.t < st.t_lift)
        if not k.any():
            continue
        foot = 4 if st.side == 0 else 8
        expected = float(ground.height(st.s))
        np.testing.assert_allclose(lb.joint_pos[k, foot, 2], expected, atol=1e-9)
        heights.append(expected)
    kinds = {p.kind for p in ground.pieces}
    assert "stairs" in kinds
    assert np.ptp(heights) > 1.0, "footsteps must climb the stairs"
    stair = next(p for p in ground.pieces if p.kind == "stairs")
    on_stairs = [st for st in body.footsteps if stair.s0 < st.s < stair.s0 + stair.length]
    assert len(on_stairs) >= stair.treads // 2
    for st in on_stairs:
        k = np.floor((st.s - stair.s0) / stair.tread)
        assert st.ground == pytest.approx(stair.z0 + (k + 1) * stair.riser)


def test_vertical_head_acceleration_peaks_at_step_frequency(walk):
    rec = walk.recording
    t0, seg = _longest(walk, "walk")
    cadence, dur = seg.cadence, seg.duration
    assert dur > 12.0
    imu = rec.imu
    m = (imu.t > t0 + 2.0) & (imu.t < t0 + dur - 1.0)
    R_w_s, _ = _true_sensor_pose(walk, imu)
    a_z = np.einsum("nij,nj->ni", R_w_s[m], imu.accel[m])[:, 2] - 9.81
    f, pxx = welch(a_z, fs=imu.rate_hz, nperseg=min(len(a_z), 8192))
    band = (f > 0.5) & (f < 6.0)
    peak = f[band][np.argmax(pxx[band])]
    assert abs(peak - cadence) < 0.15, f"peak {peak:.2f} Hz, cadence {cadence:.2f} steps/s"


def test_head_yaw_decorrelated_from_walking_direction(walk):
    gt = walk.recording.ground_truth
    R = rotation_from_wxyz(gt.q).as_matrix()
    fwd = R[:, :, 2]
    head_yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
    moving = np.linalg.norm(gt.v[:, :2], axis=1) > 0.8
    walk_dir = np.arctan2(gt.v[:, 1], gt.v[:, 0])
    d = np.angle(np.exp(1j * (head_yaw - walk_dir)))[moving]
    assert np.percentile(np.abs(d), 90) > np.deg2rad(10.0)
    assert np.median(np.abs(d)) < np.deg2rad(45.0)


def test_cpf_axes_and_activity_labels(walk):
    ang = np.random.default_rng(1).uniform(-3.0, 3.0, (200, 3))
    q = cpf_quaternion(*ang.T)
    np.testing.assert_allclose(rotation_from_wxyz(q).as_matrix(), cpf_rotation(*ang.T), atol=1e-12)
    R_all = cpf_rotation(*ang.T)
    np.testing.assert_allclose(cpf_rotation(*cpf_angles(R_all).T), R_all, atol=1e-9)
    R = cpf_rotation(np.array([0.0]), np.array([0.0]), np.array([0.0]))[0]
    np.testing.assert_allclose(R @ [0, 0, 1], [1, 0, 0])  # forward -> world +X
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0])  # left -> world +Y
    gt = walk.recording.ground_truth
    assert gt.activity_names == ACTIVITY_NAMES
    assert set(np.unique(gt.activity)) >= {ACTIVITY_NAMES.index("walk"), ACTIVITY_NAMES.index("stand")}


def test_joint_angles_are_anatomical():
    sim = simulate(SimConfig(scenario="office", duration=120.0, seed=0, noise_free=True))
    lb = sim.recording.ground_truth.lower_body
    angles = leg_angles(lb.joint_rot)
    act = sim.body.activity
    sit = act == ACTIVITY_NAMES.index("sit")
    walking = (act == ACTIVITY_NAMES.index("walk")) & (sim.body.speed > 0.8)
    assert sit.sum() > 500 and walking.sum() > 500
    for side in ("left", "right"):
        knee, hip = np.rad2deg(angles[f"{side}_knee"]), np.rad2deg(angles[f"{side}_hip"])
        assert knee.min() > -2.0, "knees never hyperextend"
        assert 75.0 < np.median(knee[sit]) < 110.0 and 75.0 < np.median(hip[sit]) < 115.0
        assert np.percentile(knee[walking], 95) > 50.0, "swing knee flexion"
        assert np.percentile(hip[walking], 5) < 0.0 < np.percentile(hip[walking], 95), "hip extends and flexes"
