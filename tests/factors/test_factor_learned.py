"""Learned displacement factor r = R_z(theta_i)^T (p_j - p_i) - d_hat."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import displacement_factor, displacement_residual

XI, XJ = gtsam.symbol("x", 0), gtsam.symbol("x", 1)


def test_yawed_head_walking_forward_one_metre(head) -> None:
    yaw = np.radians(30.0)
    R_i = head(yaw, np.radians(45.0), np.radians(-30.0))
    forward = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    left = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    p_i = np.array([2.0, -1.0, 1.7])
    r, H_i, H_j = displacement_residual(R_i, p_i, head(1.0), p_i + forward, np.zeros(3))
    np.testing.assert_allclose(r, [1.0, 0.0, 0.0], atol=1e-12)
    assert H_i.shape == (3, 6) and H_j.shape == (3, 6)
    np.testing.assert_array_equal(H_j[:, :3], 0.0)
    r, _, _ = displacement_residual(R_i, p_i, R_i, p_i + 0.5 * left + [0.0, 0.0, 0.2], np.zeros(3))
    np.testing.assert_allclose(r, [0.0, 0.5, 0.2], atol=1e-12)
    r, _, _ = displacement_residual(R_i, p_i, R_i, p_i + forward, np.array([0.9, 0.1, 0.0]))
    np.testing.assert_allclose(r, [0.1, -0.1, 0.0], atol=1e-12)


def test_batched_equals_loop(heads) -> None:
    rng = np.random.default_rng(1)
    n = len(heads)
    R_i, R_j = np.array(heads), np.array(heads[::-1])
    p_i, p_j, d = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    r, H_i, H_j = displacement_residual(R_i, p_i, R_j, p_j, d)
    for k in range(n):
        r_k, H_ik, H_jk = displacement_residual(R_i[k], p_i[k], R_j[k], p_j[k], d[k])
        np.testing.assert_allclose(r[k], r_k, atol=1e-15)
        np.testing.assert_allclose(H_i[k], H_ik, atol=1e-15)
        np.testing.assert_allclose(H_j[k], H_jk, atol=1e-15)


@pytest.mark.parametrize("full_cov", [False, True])
def test_factor_jacobians(heads, check_jacobians, to_pose, full_cov: bool) -> None:
    rng = np.random.default_rng(2)
    for R_i, R_j in zip(heads, heads[1:] + heads[:1], strict=True):
        L = np.tril(rng.normal(size=(3, 3))) * 0.1 + np.eye(3) * 0.05
        cov = L @ L.T if full_cov else rng.uniform(0.001, 0.05, 3)
        factor = displacement_factor(XI, XJ, rng.normal(size=3), cov)
        check_jacobians(factor, {XI: to_pose(R_i, rng.normal(size=3)), XJ: to_pose(R_j, rng.normal(size=3) * 2.0)})


def test_factor_error_uses_the_covariance(head, values, to_pose) -> None:
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.01]])
    factor = displacement_factor(XI, XJ, [0.5, 0.0, 0.0], cov)
    v = values({XI: to_pose(head(0.2, 0.3), np.zeros(3)), XJ: to_pose(head(0.0), [1.0, 1.0, 0.5])})
    r = displacement_residual(head(0.2, 0.3), np.zeros(3), head(0.0), [1.0, 1.0, 0.5], [0.5, 0.0, 0.0])[0]
    np.testing.assert_allclose(factor.unwhitenedError(v), r, atol=1e-15)
    assert factor.error(v) == pytest.approx(0.5 * r @ np.linalg.solve(cov, r), rel=1e-12)


def test_bad_covariances_are_rejected() -> None:
    with pytest.raises(ValueError, match="positive definite"):
        displacement_factor(XI, XJ, np.zeros(3), np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="symmetric"):
        displacement_factor(XI, XJ, np.zeros(3), np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="variances"):
        displacement_factor(XI, XJ, np.zeros(3), np.array([0.1, 0.0, 0.1]))
    with pytest.raises(ValueError, match="shape"):
        displacement_factor(XI, XJ, np.zeros(3), np.eye(2))


def test_graph_displacement_chain_recovers_positions(heads, to_pose) -> None:
    """Noise-free chain with a prior on X0 and attitude-only priors elsewhere: positions exact."""
    rng = np.random.default_rng(4)
    n = 25
    Rs = heads[:n]
    p = np.cumsum(np.vstack([[0.0, 0.0, 1.6], rng.normal(0.0, 0.7, (n - 1, 3))]), axis=0)
    graph = gtsam.NonlinearFactorGraph()
    initial = gtsam.Values()
    graph.add(
        gtsam.PriorFactorPose3(gtsam.symbol("x", 0), to_pose(Rs[0], p[0]), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6))
    )
    attitude = gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)
    for k in range(n):
        x = gtsam.symbol("x", k)
        initial.insert(
            x, to_pose(gtsam.Rot3(Rs[k]).retract(rng.normal(0, 0.05, 3)).matrix(), p[k] + rng.normal(0, 0.5, 3))
        )
        if k:
            graph.add(gtsam.PoseRotationPrior3D(x, gtsam.Rot3(Rs[k]), attitude))
            R_z = np.array(gtsam.Rot3.Rz(np.arctan2(Rs[k - 1][1, 2], Rs[k - 1][0, 2])).matrix())
            d_hat = R_z.T @ (p[k] - p[k - 1])
            graph.add(displacement_factor(gtsam.symbol("x", k - 1), x, d_hat, np.full(3, 0.01)))
    result = gtsam.LevenbergMarquardtOptimizer(graph, initial).optimize()
    got = np.array([result.atPose3(gtsam.symbol("x", k)).translation() for k in range(n)])
    np.testing.assert_allclose(got, p, rtol=0.0, atol=1e-9)
    assert graph.error(result) < 1e-18
