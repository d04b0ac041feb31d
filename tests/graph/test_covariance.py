"""Marginal covariances of the batch graph: exact on a small graph, consistent (NEES) on noisy IMU data."""

from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2
from synthetic import kinematic_recording

from mario_fg.data import ImuNoise
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.covariance import marginal_covariances
from mario_fg.graph.smoother import solve_batch

NOISE = ImuNoise(gyro_noise_density=2e-4, accel_noise_density=2e-3, gyro_bias_random_walk=1e-7, accel_bias_random_walk=1e-6)
BIAS_SIGMA = {"gyro": 2e-3, "accel": 0.02}
RUNS = 16


def test_marginals_equal_gtsam_cholesky_marginals_on_a_well_posed_graph():
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(1, gtsam.Pose3(), gtsam.noiseModel.Diagonal.Sigmas(np.array([0.1, 0.2, 0.3, 1.0, 2.0, 3.0]))))
    between = gtsam.Pose3(gtsam.Rot3.Rz(0.3), np.array([1.0, 2.0, 3.0]))
    g.add(gtsam.BetweenFactorPose3(1, 2, between, gtsam.noiseModel.Isotropic.Sigma(6, 0.5)))
    v = gtsam.Values()
    v.insert(1, gtsam.Pose3())
    v.insert(2, between)
    ours = marginal_covariances(g, v, [1, 2])
    ref = gtsam.Marginals(g, v)
    for key in (1, 2):
        np.testing.assert_allclose(ours[key], ref.marginalCovariance(key), atol=1e-12)


def _noisy(seed: int):
    """The exact kinematic recording with white noise at exactly NOISE's densities and constant
    biases drawn from the graph's bias priors (so the model is the truth)."""
    rec = kinematic_recording(6.0, seed=seed)
    rng = np.random.default_rng(100 + seed)
    imu = rec.imu
    rate = 1.0 / float(np.median(np.diff(imu.t)))
    gyro = imu.gyro + NOISE.gyro_noise_density * np.sqrt(rate) * rng.standard_normal(imu.gyro.shape) + BIAS_SIGMA["gyro"] * rng.standard_normal(3)
    accel = imu.accel + NOISE.accel_noise_density * np.sqrt(rate) * rng.standard_normal(imu.accel.shape) + BIAS_SIGMA["accel"] * rng.standard_normal(3)
    return dataclasses.replace(rec, imu=dataclasses.replace(imu, gyro=gyro, accel=accel, noise=NOISE))


def _config(sigma_scale: float) -> GraphConfig:
    """The true noise model, every sigma (white noise, bias priors) times ``sigma_scale``."""
    return GraphConfig(
        keyframe_hz=5.0,
        sensors=SENSOR_SETS["base"],
        imu_noise_scale=sigma_scale,
        integration_sigma=1e-6,
        initial_pose_sigma=(1e-6, 1e-6),
        initial_velocity_sigma=1e-6,
        initial_gyro_bias_sigma=sigma_scale * BIAS_SIGMA["gyro"],
        initial_accel_bias_sigma=sigma_scale * BIAS_SIGMA["accel"],
    )


def _nees(rec, config: GraphConfig) -> tuple[float, float]:
    """(pose NEES, velocity NEES) at the last keyframe."""
    sol = solve_batch(rec, config, covariances=True)
    traj, gt = sol.trajectory, rec.ground_truth
    k = len(traj.t) - 1
    j = int(np.argmin(np.abs(gt.t - traj.t[k])))
    est = gtsam.Pose3(gtsam.Rot3(Rotation.from_quat(np.roll(traj.q[k], -1)).as_matrix()), traj.p[k])
    true = gtsam.Pose3(gtsam.Rot3(Rotation.from_quat(np.roll(gt.q[j], -1)).as_matrix()), gt.p[j])
    xi = est.localCoordinates(true)
    dv = gt.v[j] - traj.v[k]
    return float(xi @ np.linalg.solve(sol.pose_cov[k], xi)), float(dv @ np.linalg.solve(sol.velocity_cov[k], dv))


@pytest.fixture(scope="module")
def recordings():
    return [_noisy(seed) for seed in range(RUNS)]


def _bounds(dim: int) -> tuple[float, float]:
    """99.5 % two-sided bounds of the mean NEES over RUNS independent runs (RUNS * mean ~ chi2(RUNS * dim))."""
    lo, hi = chi2.ppf([0.0025, 0.9975], RUNS * dim) / RUNS
    return float(lo), float(hi)


def test_nees_of_pose_and_velocity_is_near_their_dimension(recordings):
    nees = np.array([_nees(rec, _config(1.0)) for rec in recordings])
    for col, dim in ((0, 6), (1, 3)):
        lo, hi = _bounds(dim)
        assert lo < nees[:, col].mean() < hi, (dim, nees[:, col].mean(), lo, hi)


def test_nees_rejects_a_model_with_halved_sigmas(recordings):
    nees = np.array([_nees(rec, _config(0.5)) for rec in recordings])
    for col, dim in ((0, 6), (1, 3)):
        assert nees[:, col].mean() > _bounds(dim)[1]
