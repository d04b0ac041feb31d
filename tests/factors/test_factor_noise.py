"""Noise-model helpers: sigmas, covariances, robust kernels."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import DEFAULT_ROBUST_K, covariance_noise, robustify, sigmas_noise


def test_sigmas_noise() -> None:
    assert isinstance(sigmas_noise(0.1, 3), gtsam.noiseModel.Isotropic)
    model = sigmas_noise([0.1, 0.2, 0.3], 3)
    np.testing.assert_allclose(model.sigmas(), [0.1, 0.2, 0.3])
    for bad in (0.0, -1.0, float("inf"), [0.1, 0.0, 0.1]):
        with pytest.raises(ValueError, match="sigmas"):
            sigmas_noise(bad, 3)


def test_covariance_noise_whitens_with_the_inverse_covariance() -> None:
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.02], [0.0, 0.02, 0.01]])
    model = covariance_noise(cov, 3)
    r = np.array([0.1, -0.3, 0.2])
    w = model.whiten(r)
    assert w @ w == pytest.approx(r @ np.linalg.solve(cov, r), rel=1e-12)
    np.testing.assert_allclose(covariance_noise(np.array([0.04, 0.09, 0.01]), 3).sigmas(), [0.2, 0.3, 0.1])


def test_diagonal_covariance_matrix_whitens_as_its_variances() -> None:
    cov = np.diag([0.04, 0.09, 0.01])
    model = covariance_noise(cov, 3)
    np.testing.assert_allclose(model.R(), np.diag([5.0, 1.0 / 0.3, 10.0]), rtol=1e-12)
    with pytest.raises(ValueError, match="positive definite"):
        covariance_noise(np.diag([0.04, 0.0, 0.01]), 3)


def test_covariance_noise_accepts_float32_rounding() -> None:
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.02], [0.0, 0.02, 0.01]], dtype=np.float32).astype(np.float64)
    cov[0, 1] *= 1.0 + 1e-7
    assert covariance_noise(cov, 3).dim() == 3


def test_robustify_kernels_and_thresholds() -> None:
    base = sigmas_noise(0.1, 1)
    assert robustify(base, None) is base
    huber = robustify(base, "Huber", 2.0).robust()
    assert huber.weight(4.0) == pytest.approx(0.5) and huber.weight(1.0) == pytest.approx(1.0)
    cauchy = robustify(base, "cauchy").robust()
    assert cauchy.weight(DEFAULT_ROBUST_K["cauchy"]) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="k must be"):
        robustify(base, "huber", 0.0)
