"""Magnetometer yaw factor (X, psi0), compass formula, gating, and GTSAM's MagPoseFactorPose3."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import (
    field_is_plausible,
    heading,
    mag_pose_factor,
    mag_yaw_factor,
    mag_yaw_residual,
    predicted_compass_heading,
    scalar_prior_factor,
    tilt_compensated_heading,
)

X, PSI0 = gtsam.symbol("x", 0), gtsam.symbol("m", 0)
E_Z = np.array([0.0, 0.0, 1.0])
DIP = np.radians(60.0)
FIELD_ENU = 50.0 * np.array([0.0, np.cos(DIP), -np.sin(DIP)])
"""Earth field in an ENU world (uT): north and down, dip 60 deg, no declination."""


def test_enu_north_is_zero_and_east_is_plus_90(head) -> None:
    assert predicted_compass_heading(head(np.pi / 2), np.pi / 2) == pytest.approx(0.0)
    assert predicted_compass_heading(head(0.0), np.pi / 2) == pytest.approx(np.pi / 2)
    assert predicted_compass_heading(head(np.pi, np.radians(50.0), np.radians(30.0)), np.pi / 2) == pytest.approx(
        -np.pi / 2
    )


def test_tilt_compensated_formula_matches_the_model(heads) -> None:
    """psi from the paper's formula with the *upward* vertical equals psi0 - theta, for tilted heads
    and a declination delta east of north (magnetic north at azimuth pi/2 - delta in ENU)."""
    delta = np.radians(12.0)
    c, s = np.cos(-delta), np.sin(-delta)
    field_w = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ FIELD_ENU
    Rs = np.array(heads)
    mag_B = np.einsum("nji,j->ni", Rs, field_w)
    up_B = np.einsum("nji,j->ni", Rs, E_Z)
    psi = tilt_compensated_heading(mag_B, up_B)
    np.testing.assert_allclose(
        np.angle(np.exp(1j * (psi - predicted_compass_heading(Rs, np.pi / 2 - delta)))), 0.0, atol=1e-12
    )
    np.testing.assert_allclose(np.angle(np.exp(1j * (tilt_compensated_heading(mag_B, -up_B) + psi))), 0.0, atol=1e-12)


def test_residual_hand_example(head) -> None:
    r, H_pose, H_psi0 = mag_yaw_residual(head(np.radians(30.0), 0.4, -0.2), np.pi / 2, np.radians(50.0))
    assert r.shape == (1,) and H_pose.shape == (1, 6) and H_psi0.shape == (1, 1)
    assert r[0] == pytest.approx(np.radians(90.0 - 30.0 - 50.0))
    assert H_psi0[0, 0] == 1.0
    np.testing.assert_array_equal(H_pose[0, 3:], 0.0)


def test_residual_is_continuous_across_pi(head) -> None:
    """Headings swept through +-pi against psi_meas = -pi give a smooth, small residual."""
    yaws = np.linspace(np.pi - 0.05, np.pi + 0.05, 101)
    r = np.array([mag_yaw_residual(head(y), 0.0, -np.pi)[0][0] for y in yaws])
    np.testing.assert_allclose(r, -(yaws - np.pi), atol=1e-12)
    assert mag_yaw_residual(head(-np.pi + 0.01), 0.0, -np.pi + 0.01)[0][0] == pytest.approx(-0.02, abs=1e-12)
    assert mag_yaw_residual(head(np.pi - 0.01), 0.0, np.pi - 0.01)[0][0] == pytest.approx(0.02, abs=1e-12)


def test_residual_batched_equals_loop(heads) -> None:
    Rs = np.array(heads)
    psi0 = np.linspace(-3.0, 3.0, len(heads))
    psi = np.linspace(2.0, -2.0, len(heads))
    r, H_pose, H_psi0 = mag_yaw_residual(Rs, psi0, psi)
    for n in range(len(heads)):
        r_n, H_n, _ = mag_yaw_residual(Rs[n], psi0[n], psi[n])
        np.testing.assert_array_equal(r[n], r_n)
        np.testing.assert_array_equal(H_pose[n], H_n)
    assert H_psi0.shape == (len(heads), 1, 1)


def test_factor_jacobians(heads, check_jacobians, to_pose) -> None:
    rng = np.random.default_rng(7)
    for R in heads:
        psi0 = float(rng.uniform(-4.0, 4.0))
        factor = mag_yaw_factor(X, PSI0, float(rng.uniform(-np.pi, np.pi)), 0.05)
        check_jacobians(factor, {X: to_pose(R, rng.normal(size=3)), PSI0: psi0})


def test_factor_error_matches_residual(head, values, to_pose) -> None:
    R = head(1.0, 0.5, 0.3)
    factor = mag_yaw_factor(X, PSI0, 0.25, 0.1)
    e = factor.unwhitenedError(values({X: to_pose(R, np.zeros(3)), PSI0: 2.0}))
    np.testing.assert_allclose(e, mag_yaw_residual(R, 2.0, 0.25)[0], atol=0.0)
    assert factor.error(values({X: to_pose(R, np.zeros(3)), PSI0: 2.0})) == pytest.approx(0.5 * (e[0] / 0.1) ** 2)


def _tilt_and_position_priors(graph: gtsam.NonlinearFactorGraph, X_true: gtsam.Pose3) -> None:
    up_B = gtsam.Unit3(X_true.rotation().matrix().T @ E_Z)
    graph.add(gtsam.AttitudeFactorPose3(X, gtsam.Unit3(E_Z), gtsam.noiseModel.Isotropic.Sigma(2, 1e-3), up_B))
    graph.add(gtsam.PoseTranslationPrior3D(X, X_true.translation(), gtsam.noiseModel.Isotropic.Sigma(3, 1e-3)))


def test_graph_mag_yaw_fixes_yaw_and_yaw_is_unobservable_without_it(head, to_pose) -> None:
    X_true = to_pose(head(np.radians(-150.0), np.radians(50.0), np.radians(-40.0)), [1.0, -2.0, 1.6])
    psi_meas = float(predicted_compass_heading(X_true.rotation().matrix(), np.pi / 2))

    graph = gtsam.NonlinearFactorGraph()
    _tilt_and_position_priors(graph, X_true)
    graph.add(scalar_prior_factor(PSI0, np.pi / 2, 1e-3))
    initial = gtsam.Values()
    initial.insert(X, to_pose(head(np.radians(100.0), np.radians(50.0), np.radians(-40.0)), [1.0, -2.0, 1.6]))
    initial.insert(PSI0, np.pi / 2)

    ordering = gtsam.Ordering([X, PSI0])
    A, _ = graph.linearize(initial).jacobian(ordering)
    eigval, eigvec = np.linalg.eigh(A.T @ A)
    assert eigval[0] < 1e-9 * eigval[-1] and eigval[1] > 1e-3 * eigval[-1]
    R0 = initial.atPose3(X).rotation().matrix()
    world_yaw = np.concatenate([R0.T @ E_Z, np.zeros(4)])
    assert abs(eigvec[:, 0] @ world_yaw) == pytest.approx(1.0, abs=1e-9)

    graph.add(mag_yaw_factor(X, PSI0, psi_meas, np.radians(2.0)))
    A, _ = graph.linearize(initial).jacobian(ordering)
    assert np.linalg.eigvalsh(A.T @ A)[0] > 1.0
    result = gtsam.LevenbergMarquardtOptimizer(graph, initial).optimize()
    assert result.atPose3(X).equals(X_true, 1e-6)
    marginal = gtsam.Marginals(graph, result).marginalCovariance(X)
    J = np.concatenate([X_true.rotation().matrix().T @ E_Z, np.zeros(3)])
    assert np.sqrt(J @ marginal @ J) == pytest.approx(np.radians(2.0), rel=1e-3)


def test_graph_converges_across_pi(head, to_pose) -> None:
    X_true = to_pose(head(-np.pi + 0.1, np.radians(-30.0)), np.zeros(3))
    graph = gtsam.NonlinearFactorGraph()
    _tilt_and_position_priors(graph, X_true)
    graph.add(scalar_prior_factor(PSI0, 0.0, 1e-4))
    graph.add(mag_yaw_factor(X, PSI0, float(predicted_compass_heading(X_true.rotation().matrix(), 0.0)), 0.01))
    initial = gtsam.Values()
    initial.insert(X, to_pose(head(np.pi - 0.2, np.radians(-30.0)), np.zeros(3)))
    initial.insert(PSI0, 0.0)
    result = gtsam.GaussNewtonOptimizer(graph, initial).optimize()
    assert heading(result.atPose3(X).rotation().matrix()) == pytest.approx(-np.pi + 0.1, abs=1e-8)


@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
def test_robust_kernel_down_weights_an_outlier(head, to_pose, kernel: str) -> None:
    rng = np.random.default_rng(11)
    X_true = to_pose(head(0.7, np.radians(20.0), np.radians(10.0)), np.zeros(3))
    psi_true = float(predicted_compass_heading(X_true.rotation().matrix(), np.pi / 2))
    sigma = np.radians(2.0)
    psi_meas = [*list(psi_true + sigma * rng.standard_normal(8)), psi_true + np.pi / 2]

    def solve(robust: str | None) -> float:
        graph = gtsam.NonlinearFactorGraph()
        _tilt_and_position_priors(graph, X_true)
        graph.add(scalar_prior_factor(PSI0, np.pi / 2, 1e-4))
        for psi in psi_meas:
            graph.add(mag_yaw_factor(X, PSI0, psi, sigma, robust=robust))
        initial = gtsam.Values()
        initial.insert(X, X_true)
        initial.insert(PSI0, np.pi / 2)
        result = gtsam.LevenbergMarquardtOptimizer(graph, initial).optimize()
        return float(heading(result.atPose3(X).rotation().matrix()) - heading(X_true.rotation().matrix()))

    err_l2, err_robust = abs(solve(None)), abs(solve(kernel))
    assert err_l2 > np.radians(8.0)
    assert err_robust < np.radians(2.0) and err_robust < 0.15 * err_l2


def test_robust_option_validation() -> None:
    with pytest.raises(ValueError, match="unknown robust kernel"):
        mag_yaw_factor(X, PSI0, 0.0, 0.1, robust="tukeyy")
    with pytest.raises(ValueError, match="sigmas"):
        mag_yaw_factor(X, PSI0, 0.0, 0.0)
    assert isinstance(mag_yaw_factor(X, PSI0, 0.0, 0.1, robust="huber").noiseModel(), gtsam.noiseModel.Robust)
    custom = gtsam.noiseModel.mEstimator.Tukey.Create(4.685)
    assert isinstance(mag_yaw_factor(X, PSI0, 0.0, 0.1, robust=custom).noiseModel(), gtsam.noiseModel.Robust)


def test_field_gate(heads) -> None:
    Rs = np.array(heads)
    mag_B = np.einsum("nji,j->ni", Rs, FIELD_ENU)
    up_B = np.einsum("nji,j->ni", Rs, E_Z)
    assert np.all(field_is_plausible(mag_B, up_B, 50.0, DIP, 5.0, np.radians(5.0)))
    assert not np.any(field_is_plausible(1.2 * mag_B, up_B, 50.0, DIP, 5.0, np.radians(5.0)))
    tilted = np.einsum("nji,j->ni", Rs, 50.0 * np.array([0.0, np.cos(DIP + 0.2), -np.sin(DIP + 0.2)]))
    assert not np.any(field_is_plausible(tilted, up_B, 50.0, DIP, 5.0, np.radians(5.0)))


def test_mag_pose_factor_residual_with_extrinsics(head, values, to_pose) -> None:
    R = head(0.4, 0.3, -0.2)
    R_B_S = gtsam.Rot3.Expmap([0.1, -0.2, 0.3])
    body_P_sensor = gtsam.Pose3(R_B_S, np.array([0.07, 0.0, 0.01]))
    bias_S = np.array([1.0, -2.0, 0.5])
    measured_S = R_B_S.matrix().T @ (R.T @ FIELD_ENU) + bias_S + np.array([0.3, 0.0, -0.1])
    factor = mag_pose_factor(X, measured_S, FIELD_ENU, 1.0, bias_S, body_P_sensor)
    e = factor.unwhitenedError(values({X: to_pose(R, np.zeros(3))}))
    expected = R.T @ FIELD_ENU + R_B_S.matrix() @ bias_S - R_B_S.matrix() @ measured_S
    np.testing.assert_allclose(e, expected, atol=1e-12)
    np.testing.assert_allclose(e, -R_B_S.matrix() @ [0.3, 0.0, -0.1], atol=1e-12)


def test_mag_pose_factor_jacobians_and_rank(heads, check_jacobians, values, to_pose) -> None:
    for R in heads[:20]:
        factor = mag_pose_factor(X, R.T @ FIELD_ENU + 0.5, FIELD_ENU, 0.7)
        check_jacobians(factor, {X: to_pose(R, np.ones(3))})
        A, _ = factor.linearize(values({X: to_pose(R, np.ones(3))})).jacobian()
        assert np.linalg.matrix_rank(A[:, :3], tol=1e-9) == 2
        yaw = mag_yaw_factor(X, PSI0, 0.0, 0.1).linearize(values({X: to_pose(R, np.ones(3)), PSI0: 0.0})).jacobian()[0]
        assert np.linalg.matrix_rank(yaw[:, :3], tol=1e-9) == 1


def test_mag_pose_factor_rejects_zero_field() -> None:
    with pytest.raises(ValueError, match="non-zero"):
        mag_pose_factor(X, np.ones(3), np.zeros(3), 1.0)


def test_graph_psi0_is_estimated_when_x0_yaw_is_fixed(head, to_pose) -> None:
    """The world's yaw comes from a prior on X0; psi0 has no prior and is learned from the
    magnetometer at X0 (declination 10 deg), after which the mag fixes X1's yaw."""
    X1 = gtsam.symbol("x", 1)
    psi0_true = np.pi / 2 - np.radians(10.0)
    R0, R1 = head(0.5, 0.3, 0.1), head(-2.5, -0.6, 0.7)
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(X, to_pose(R0, np.zeros(3)), gtsam.noiseModel.Isotropic.Sigma(6, 1e-4)))
    graph.add(
        gtsam.AttitudeFactorPose3(
            X1, gtsam.Unit3(E_Z), gtsam.noiseModel.Isotropic.Sigma(2, 1e-4), gtsam.Unit3(R1.T @ E_Z)
        )
    )
    graph.add(gtsam.PoseTranslationPrior3D(X1, np.ones(3), gtsam.noiseModel.Isotropic.Sigma(3, 1e-4)))
    for key, R in ((X, R0), (X1, R1)):
        graph.add(mag_yaw_factor(key, PSI0, float(predicted_compass_heading(R, psi0_true)), 0.02))
    initial = gtsam.Values()
    initial.insert(X, to_pose(head(0.4, 0.3, 0.1), np.zeros(3)))
    initial.insert(X1, to_pose(head(-2.0, -0.6, 0.7), np.ones(3)))
    initial.insert(PSI0, 0.0)
    result = gtsam.LevenbergMarquardtOptimizer(graph, initial).optimize()
    assert np.angle(np.exp(1j * (result.atDouble(PSI0) - psi0_true))) == pytest.approx(0.0, abs=1e-6)
    assert heading(result.atPose3(X1).rotation().matrix()) == pytest.approx(-2.5, abs=1e-6)
