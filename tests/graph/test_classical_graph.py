"""The classical graph on a consistent synthetic recording: each aux factor does its job.

The AHRS attitude priors are off here: these tests check the analytic factors themselves
(tests/graph/test_attitude_prior.py covers the priors)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic import kinematic_recording

from factors.mag_field import mag_field_residual
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph.builder import imu_params, interval_pieces, midpoint_specific_force, preintegrate
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.smoother import solve_batch


@pytest.fixture(scope="module")
def noisy():
    return kinematic_recording(30.0, seed=1, noise=True)


def _metrics(rec, sensors):
    sol = solve_batch(rec, GraphConfig(sensors=SENSOR_SETS[sensors], attitude_prior=False))
    return sol, evaluate_trajectories(sol.trajectory, ground_truth_trajectory(rec.ground_truth)).metrics


def test_barometer_fixes_altitude(noisy):
    _, base = _metrics(noisy, "base")
    sol, baro = _metrics(noisy, "baro")
    assert baro["ate_v"] < 0.1 * base["ate_v"]
    assert baro["ate_v"] < 0.1
    # the recording's barometer reads altitude 200 m above the world origin's frame
    assert np.median(sol.baro_bias) == pytest.approx(200.0, abs=0.5)


def test_magnetometer_finds_north_and_bounds_heading(noisy):
    _, base = _metrics(noisy, "base")
    sol, mag = _metrics(noisy, "mag")
    assert sol.psi0 == pytest.approx(np.pi / 2, abs=0.02)
    assert mag["rot_rmse_deg"] < base["rot_rmse_deg"]
    assert mag["ate_h"] < base["ate_h"]


def test_mag_field_jacobians_match_numerical():
    rng = np.random.default_rng(0)
    for _ in range(20):
        R = Rotation.from_euler("zxy", rng.uniform([-np.pi, -1.0, -0.8], [np.pi, 1.0, 0.8])).as_matrix()
        R_BS = Rotation.random(random_state=int(rng.integers(1000))).as_matrix()
        m = rng.normal(0, 30, 3)
        hi = rng.normal(0, 5, 3)
        psi0 = rng.uniform(-np.pi, np.pi)
        r0, H, H_psi, H_hi = mag_field_residual(R, psi0, m, hi, R_BS)
        num = np.zeros((1, 6))
        num_hi = np.zeros((1, 3))
        for i in range(3):
            d = np.zeros(3)
            d[i] = 1e-6
            rp = mag_field_residual(R @ gtsam.Rot3.Expmap(d).matrix(), psi0, m, hi, R_BS)[0]
            rm = mag_field_residual(R @ gtsam.Rot3.Expmap(-d).matrix(), psi0, m, hi, R_BS)[0]
            num[0, i] = (rp - rm)[0] / 2e-6
            num_hi[0, i] = (mag_field_residual(R, psi0, m, hi + d, R_BS)[0] - mag_field_residual(R, psi0, m, hi - d, R_BS)[0])[0] / 2e-6
        np.testing.assert_allclose(H, num, atol=1e-6)
        np.testing.assert_allclose(H_hi, num_hi, atol=1e-6)
        assert H_psi[0, 0] == -1.0


def test_interval_pieces_cover_each_interval_with_midpoint_values():
    t = np.arange(0.0, 1.0, 0.0125) + 0.003
    x = np.column_stack([2.0 * t + 1.0, -t])
    kf = np.array([0.1, 0.2, 0.2375, 0.5])
    values, dt, ends = interval_pieces(t, x, kf)
    lo = np.r_[0, ends[:-1]]
    for k, (a, b) in enumerate(zip(lo, ends)):
        t_a, t_b = kf[k], kf[k + 1]
        assert dt[a:b].sum() == pytest.approx(t_b - t_a) and np.all(dt[a:b] > 0)
        # a linear signal integrates exactly: the sum of value * dt is its integral
        np.testing.assert_allclose(values[a:b].T @ dt[a:b], [t_b**2 - t_a**2 + (t_b - t_a), -(t_b**2 - t_a**2) / 2], atol=1e-12)
    merged, total, merged_ends = interval_pieces(t, x, kf, 5)
    assert len(total) < len(dt) and np.all(np.diff(np.r_[0, merged_ends]) >= 1)
    for (a, b), (c, d) in zip(zip(lo, ends), zip(np.r_[0, merged_ends[:-1]], merged_ends)):
        assert b - a <= 5 * (d - c) < b - a + 5  # groups of five pieces within each interval
        np.testing.assert_allclose(merged[c:d].T @ total[c:d], values[a:b].T @ dt[a:b], atol=1e-12)


def test_preintegrated_bin_means_match_every_sample():
    imu = kinematic_recording(10.0, seed=1, noise=False).imu  # the motion itself (white noise only moves between neighbours)
    kf = imu.t[::100]
    full = preintegrate(imu, kf, 5.0, GraphConfig(preintegration_hz=None))
    binned = preintegrate(imu, kf, 5.0, GraphConfig(preintegration_hz=200.0))
    for a, b in zip(full.pims, binned.pims):
        sigma = np.sqrt(np.diag(a.preintMeasCov()))[:9]  # rotation, position, velocity
        diff = np.r_[gtsam.Rot3.Logmap(a.deltaRij().between(b.deltaRij())), b.deltaPij() - a.deltaPij(), b.deltaVij() - a.deltaVij()]
        assert np.all(np.abs(diff) < 0.05 * sigma)  # a small fraction of the modelled noise (0.025 sigma at most, in position)
        assert b.deltaTij() == pytest.approx(a.deltaTij(), abs=1e-12)


def test_midpoint_specific_force_preintegrates_a_spinning_accelerating_body():
    # body spinning at 3 rad/s about z while accelerating at a_W: f_B(t) = R(t)^T (a_W - g_W), exactly
    w, T, dt = 3.0, 1.0, 0.01
    a_W, g_W = np.array([1.0, 0.5, 0.2]), np.array([0.0, 0.0, -9.81])
    t = np.arange(0.0, T, dt) + 0.5 * dt
    R_T = Rotation.from_rotvec(np.outer(t, [0.0, 0.0, w])).inv()
    f = R_T.apply(a_W - g_W)  # the exact mean over each piece differs from the midpoint value by O(dt^2)
    gyro = np.tile([0.0, 0.0, w], (len(t), 1))
    pim = gtsam.PreintegratedCombinedMeasurements(imu_params(kinematic_recording(1.0, seed=0, noise=False).imu, 1.0, GraphConfig()), gtsam.imuBias.ConstantBias())
    for a, g in zip(midpoint_specific_force(f, gyro, np.full(len(t), dt)), gyro):
        pim.integrateMeasurement(a, g, dt)
    np.testing.assert_allclose(pim.deltaVij(), (a_W - g_W) * T, rtol=2e-4)
    np.testing.assert_allclose(pim.deltaPij(), 0.5 * (a_W - g_W) * T**2, rtol=2e-4)


def test_noise_free_recording_recovered_to_centimetres_with_every_sensor_set():
    rec = kinematic_recording(20.0, seed=0, noise=False)
    gt = ground_truth_trajectory(rec.ground_truth)
    for sensors in SENSOR_SETS:
        sol = solve_batch(rec, GraphConfig(sensors=SENSOR_SETS[sensors], attitude_prior=False))
        m = evaluate_trajectories(sol.trajectory, gt).metrics
        assert m["ate_h"] < 0.03, sensors
        assert m["ate_v"] < 0.1, sensors
        assert m["rot_rmse_deg"] < 0.01, sensors


def test_all_sensors_beat_every_single_one_on_noisy_data(noisy):
    gt = ground_truth_trajectory(noisy.ground_truth)
    ate = {s: evaluate_trajectories(solve_batch(noisy, GraphConfig(sensors=SENSOR_SETS[s], attitude_prior=False)).trajectory, gt).metrics["ate"] for s in SENSOR_SETS}
    assert ate["all"] < min(ate[s] for s in ("base", "sec-imu", "baro", "mag"))


@pytest.mark.parametrize("smoother", ["isam2", "fixed-lag"])
def test_incremental_smoothers_agree_with_batch(noisy, smoother):
    from mario_fg.graph.incremental import solve_incremental

    gt = ground_truth_trajectory(noisy.ground_truth)
    config = GraphConfig(sensors=SENSOR_SETS["all"], attitude_prior=False)
    batch = evaluate_trajectories(solve_batch(noisy, config).trajectory, gt).metrics
    result = solve_incremental(noisy, config, smoother, lag_s=3.0)
    inc = evaluate_trajectories(result.trajectory, gt).metrics
    assert len(result.trajectory) == len(result.update_times_s)
    assert inc["ate_v"] < 0.1
    # ISAM2 smooths the whole history: the batch answer; fixed-lag smooths within 3 s only
    assert inc["ate"] < (1.05 if smoother == "isam2" else 1.5) * batch["ate"]


def test_imu_rate_output_follows_truth_between_keyframes():
    from mario_fg.graph.smoother import imu_rate_trajectory

    rec = kinematic_recording(10.0, seed=0, noise=False)
    sol = solve_batch(rec, GraphConfig(sensors=SENSOR_SETS["all"], attitude_prior=False))
    dense = imu_rate_trajectory(rec, sol)
    assert len(dense) == len(rec.imu.t) and np.all(np.diff(dense.t) > 0)
    gt = ground_truth_trajectory(rec.ground_truth)
    m = evaluate_trajectories(dense, gt)
    assert m.n_poses > 0.99 * len(rec.imu.t)
    assert m.metrics["ate"] < 0.02 and m.metrics["rot_rmse_deg"] < 0.01
    # at keyframe times the dense trajectory is the keyframe solution
    at_kf = np.searchsorted(dense.t, sol.trajectory.t)
    np.testing.assert_allclose(dense.p[at_kf], sol.trajectory.p, atol=1e-9)


def test_accel_noise_factor_loosens_the_accelerometer_only(noisy):
    base = imu_params(noisy.imu, 5.0, GraphConfig())
    loose = imu_params(noisy.imu, 5.0, GraphConfig(accel_noise_factor=4.0))
    np.testing.assert_allclose(loose.getAccelerometerCovariance(), 16.0 * base.getAccelerometerCovariance())
    np.testing.assert_allclose(loose.getBiasAccCovariance(), 16.0 * base.getBiasAccCovariance())
    np.testing.assert_array_equal(loose.getGyroscopeCovariance(), base.getGyroscopeCovariance())
    np.testing.assert_array_equal(loose.getBiasOmegaCovariance(), base.getBiasOmegaCovariance())
