"""Magnetometer heading factor: residual sign, analytic vs numerical Jacobians, gtsam wrapper."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors.orientation import mag_heading_error, mag_heading_factor


def _numerical_jacobian(R: np.ndarray, m: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    J = np.zeros((1, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        rp, _ = mag_heading_error(R @ gtsam.Rot3.Expmap(d).matrix(), m)
        rm, _ = mag_heading_error(R @ gtsam.Rot3.Expmap(-d).matrix(), m)
        J[0, i] = (rp - rm) / (2 * eps)
    return J


def test_residual_is_heading_error_about_world_z():
    field_w = np.array([0.0, 15.0, -40.0])
    R_true = gtsam.Rot3.Ypr(0.4, -0.3, 0.2).matrix()
    m_b = R_true.T @ field_w
    assert mag_heading_error(R_true, m_b)[0] == pytest.approx(0.0, abs=1e-12)
    for yaw in (0.1, -0.5, 2.0):
        R_est = gtsam.Rot3.Rz(yaw).matrix() @ R_true
        assert mag_heading_error(R_est, m_b)[0] == pytest.approx(yaw, abs=1e-12)


def test_jacobian_matches_numerical():
    rng = np.random.default_rng(1)
    for _ in range(20):
        R = gtsam.Rot3.Expmap(rng.uniform(-np.pi, np.pi, 3) * 0.9).matrix()
        m = rng.normal(size=3) * 30.0
        _, J = mag_heading_error(R, m)
        assert J.shape == (1, 3)
        np.testing.assert_allclose(J, _numerical_jacobian(R, m), atol=1e-7)


def test_custom_factor_linearizes_with_the_analytic_jacobian():
    R = gtsam.Rot3.Ypr(1.0, 0.2, -0.4)
    m = np.array([10.0, -5.0, -40.0])
    noise = gtsam.noiseModel.Isotropic.Sigma(1, 0.1)
    factor = mag_heading_factor(7, m, noise)
    values = gtsam.Values()
    values.insert(7, R)
    r, J = mag_heading_error(R.matrix(), m)
    assert factor.unwhitenedError(values)[0] == pytest.approx(r)
    A, b = factor.linearize(values).jacobian()
    np.testing.assert_allclose(A, J / 0.1, atol=1e-9)
    np.testing.assert_allclose(b, [-r / 0.1], atol=1e-9)


def test_zero_field_is_rejected():
    with pytest.raises(ValueError):
        mag_heading_factor(0, np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(1, 0.1))
