"""Body-frame, heading-frame, zero-velocity and speed factors."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import (
    body_velocity_factor,
    body_velocity_residual,
    heading_velocity_factor,
    heading_velocity_residual,
    speed_factor,
    speed_residual,
    zero_velocity_factor,
)

X, V = gtsam.symbol("x", 0), gtsam.symbol("v", 0)


def test_body_velocity_hand_example(head) -> None:
    """Walking north at 1.2 m/s, head yawed north and pitched 30 deg down: in the CPF the
    velocity is forward-and-up: (0, 1.2 sin 30, 1.2 cos 30)."""
    R = head(np.pi / 2, np.radians(30.0))
    r, H_pose, H_vel = body_velocity_residual(R, [0.0, 1.2, 0.0], np.zeros(3))
    np.testing.assert_allclose(r, [0.0, 0.6, 1.2 * np.cos(np.radians(30.0))], atol=1e-12)
    assert H_pose.shape == (3, 6) and H_vel.shape == (3, 3)
    np.testing.assert_array_equal(H_pose[:, 3:], 0.0)


def test_heading_velocity_hand_example(head) -> None:
    """The same walk seen in the heading frame: forward 1.2 m/s whatever the pitch and roll;
    climbing stairs adds z; walking sideways to the left gives +y."""
    R = head(np.pi / 2, np.radians(30.0), np.radians(-40.0))
    r, _, H_vel = heading_velocity_residual(R, [0.0, 1.2, 0.3], np.zeros(3))
    np.testing.assert_allclose(r, [1.2, 0.0, 0.3], atol=1e-12)
    r, _, _ = heading_velocity_residual(R, [-0.5, 0.0, 0.0], [0.0, 0.4, 0.0])
    np.testing.assert_allclose(r, [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(H_vel @ [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], atol=1e-12)


def test_speed_residual_hand_example() -> None:
    r, H = speed_residual(np.array([0.3, -0.4, 5.0]), 0.4)
    assert r.shape == (1,) and H.shape == (1, 3)
    assert r[0] == pytest.approx(0.1)
    np.testing.assert_allclose(H, [[0.6, -0.8, 0.0]])
    r, H = speed_residual(np.array([0.0, 0.0, 1.0]), 0.4)
    assert r[0] == pytest.approx(-0.4)
    np.testing.assert_array_equal(H, 0.0)


def test_batched_equals_loop(heads) -> None:
    rng = np.random.default_rng(3)
    Rs, v, m = np.array(heads), rng.normal(size=(len(heads), 3)), rng.normal(size=(len(heads), 3))
    for fn in (body_velocity_residual, heading_velocity_residual):
        r, H_pose, H_vel = fn(Rs, v, m)
        for k in range(len(heads)):
            r_k, H_pose_k, H_vel_k = fn(Rs[k], v[k], m[k])
            np.testing.assert_allclose(r[k], r_k, atol=1e-15)
            np.testing.assert_allclose(H_pose[k], H_pose_k, atol=1e-15)
            np.testing.assert_allclose(H_vel[k], H_vel_k, atol=1e-15)
    r, H = speed_residual(v, np.abs(m[:, 0]))
    for k in range(len(heads)):
        r_k, H_k = speed_residual(v[k], abs(m[k, 0]))
        np.testing.assert_allclose(r[k], r_k, atol=1e-15)
        np.testing.assert_allclose(H[k], H_k, atol=1e-15)


@pytest.mark.parametrize("make", [body_velocity_factor, heading_velocity_factor])
def test_pose_velocity_factor_jacobians(heads, check_jacobians, to_pose, make) -> None:
    rng = np.random.default_rng(4)
    for k, R in enumerate(heads):
        cov = np.diag(rng.uniform(0.01, 0.1, 3)) + 0.005 if k % 2 else rng.uniform(0.01, 0.1, 3)
        factor = make(X, V, rng.normal(size=3), cov)
        check_jacobians(factor, {X: to_pose(R, rng.normal(size=3)), V: rng.normal(size=3) * 1.5})


def test_speed_factor_jacobians(check_jacobians) -> None:
    rng = np.random.default_rng(5)
    for _ in range(40):
        check_jacobians(speed_factor(V, float(rng.uniform(0.0, 2.0)), 0.1), {V: rng.normal(size=3)})


def test_zero_velocity_factor(check_jacobians, values) -> None:
    f = zero_velocity_factor(V, [0.01, 0.01, 0.02])
    v = np.array([0.1, -0.2, 0.4])
    np.testing.assert_allclose(f.unwhitenedError(values({V: v})), v)
    np.testing.assert_allclose(f.whitenedError(values({V: v})), [10.0, -20.0, 20.0])
    check_jacobians(f, {V: v})


def test_robust_zero_velocity_factor_keeps_the_residual_and_downweights_outliers(values) -> None:
    plain, robust = zero_velocity_factor(V, 0.1), zero_velocity_factor(V, 0.1, robust="cauchy")
    small, large = values({V: np.array([0.01, 0.0, 0.0])}), values({V: np.array([1.5, 0.0, 0.0])})
    np.testing.assert_allclose(robust.unwhitenedError(large), [1.5, 0.0, 0.0])
    assert robust.error(small) == pytest.approx(plain.error(small), rel=1e-3)
    assert robust.error(large) < 0.1 * plain.error(large)


def test_speed_factor_rejects_negative_speed() -> None:
    with pytest.raises(ValueError, match="s_hat"):
        speed_factor(V, -0.1, 0.1)


def _fixed_pose_graph(R: np.ndarray, to_pose) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(X, to_pose(R, np.zeros(3)), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)))
    initial = gtsam.Values()
    initial.insert(X, to_pose(R, np.zeros(3)))
    initial.insert(V, np.zeros(3))
    return graph, initial


def test_graph_velocity_factors_recover_velocity(heads, to_pose) -> None:
    rng = np.random.default_rng(6)
    for R in heads[:20]:
        v_true = rng.normal(size=3)
        R_z = gtsam.Rot3.Rz(np.arctan2(R[1, 2], R[0, 2])).matrix()
        for factor in (
            body_velocity_factor(X, V, R.T @ v_true, np.full(3, 0.01)),
            heading_velocity_factor(X, V, R_z.T @ v_true, np.full(3, 0.01)),
        ):
            graph, initial = _fixed_pose_graph(R, to_pose)
            graph.add(factor)
            result = gtsam.GaussNewtonOptimizer(graph, initial).optimize()
            np.testing.assert_allclose(result.atVector(V), v_true, atol=1e-9)


def test_graph_speed_and_zero_velocity(head, to_pose) -> None:
    """Speed fixes the horizontal magnitude along the initial direction; zero velocity wins
    over the initial guess."""
    graph, initial = _fixed_pose_graph(head(0.4), to_pose)
    graph.add(speed_factor(V, 1.3, 0.05))
    initial.update(V, np.array([0.3, 0.4, 0.0]))
    v = gtsam.LevenbergMarquardtOptimizer(graph, initial).optimize().atVector(V)
    np.testing.assert_allclose(v[:2], 1.3 * np.array([0.6, 0.8]), atol=1e-6)

    graph, initial = _fixed_pose_graph(head(0.4), to_pose)
    graph.add(zero_velocity_factor(V, 0.01))
    initial.update(V, np.array([0.3, 0.4, -1.0]))
    np.testing.assert_allclose(gtsam.GaussNewtonOptimizer(graph, initial).optimize().atVector(V), 0.0, atol=1e-12)
