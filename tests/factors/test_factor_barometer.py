"""Barometric altitude factor wrappers (metres / Pa -> GTSAM's kPa) and the bias random walk."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import (
    baro_altitude_factor,
    baro_pressure_factor,
    gtsam_kpa_from_altitude,
    isa_altitude_from_pressure,
    random_walk_factor,
    scalar_prior_factor,
)

X, B = gtsam.symbol("x", 0), gtsam.symbol("b", 0)
UNIT = gtsam.noiseModel.Isotropic.Sigma(1, 1.0)


def test_gtsam_barometric_factor_residual_is_z_plus_b_minus_h(head, values, to_pose) -> None:
    """Pins the built-in's convention: 101.325 kPa -> its own altitude h0; r = z + b - h0."""
    raw = gtsam.BarometricFactor(X, B, 101.325, UNIT)
    h0 = raw.measurementIn()
    assert h0 == pytest.approx(raw.heightOut(101.325)) and 6.0 < h0 < 7.0
    e = raw.unwhitenedError(values({X: to_pose(head(0.3, 0.5, 0.2), [4.0, -1.0, 10.0]), B: 3.0}))
    assert e[0] == pytest.approx(10.0 + 3.0 - h0, abs=1e-12)


def test_gtsam_factor_given_pascal_is_silently_wrong() -> None:
    assert gtsam.BarometricFactor(X, B, 101325.0, UNIT).measurementIn() < -1.0e5


@pytest.mark.parametrize("h", [-400.0, 0.0, 12.3, 850.0, 4500.0])
def test_kpa_encoding_is_the_exact_inverse_of_gtsam(h: float) -> None:
    raw = gtsam.BarometricFactor(X, B, 101.325, UNIT)
    assert float(gtsam_kpa_from_altitude(h)) == pytest.approx(raw.baroOut(h), rel=1e-15)
    assert baro_altitude_factor(X, B, h, 0.5).measurementIn() == pytest.approx(h, abs=1e-9)


def test_isa_altitude_known_values() -> None:
    assert isa_altitude_from_pressure(101325.0) == pytest.approx(0.0, abs=1e-9)
    assert isa_altitude_from_pressure(89874.6) == pytest.approx(1000.0, abs=0.1)
    assert isa_altitude_from_pressure(79495.2) == pytest.approx(2000.0, abs=0.1)
    p = np.array([101325.0, 95000.0, 80000.0])
    assert np.all(np.diff(isa_altitude_from_pressure(p)) > 0.0)


def test_pressure_factor_uses_isa_altitude() -> None:
    f = baro_pressure_factor(X, B, 95000.0, 0.5)
    assert f.measurementIn() == pytest.approx(float(isa_altitude_from_pressure(95000.0)), abs=1e-9)


@pytest.mark.parametrize("bad_pa", [101.325, 1013.25, 1.0e6, float("nan")])
def test_pressure_in_wrong_unit_is_rejected(bad_pa: float) -> None:
    with pytest.raises(ValueError, match="units"):
        baro_pressure_factor(X, B, bad_pa, 0.5)


def test_altitude_in_wrong_unit_is_rejected() -> None:
    with pytest.raises(ValueError, match="units"):
        baro_altitude_factor(X, B, 101325.0, 0.5)


def test_factor_residual_and_jacobians(heads, check_jacobians, values, to_pose) -> None:
    rng = np.random.default_rng(3)
    for R in heads:
        entries = {X: to_pose(R, rng.normal(size=3) * 5.0), B: float(rng.normal() * 2.0)}
        f = baro_altitude_factor(X, B, float(rng.uniform(-5.0, 30.0)), 0.3)
        check_jacobians(f, entries)
        e = f.unwhitenedError(values(entries))
        assert e[0] == pytest.approx(entries[X].translation()[2] + entries[B] - f.measurementIn(), abs=1e-12)


def test_random_walk_factor_residual_and_sigma(values) -> None:
    B1 = gtsam.symbol("b", 1)
    f = random_walk_factor(B, B1, 0.02, 4.0)
    assert f.unwhitenedError(values({B: 1.0, B1: 1.5}))[0] == pytest.approx(0.5)
    assert f.noiseModel().sigmas()[0] == pytest.approx(0.04)
    with pytest.raises(ValueError, match="dt"):
        random_walk_factor(B, B1, 0.02, 0.0)


def _baro_graph(head, to_pose, bias_prior: bool) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values, np.ndarray]:
    """Level heads (body +Y up) whose priors leave world z free, baro factors with a constant
    bias 2.5 m, the bias chained by a random walk. Returns graph, initial values, true z."""
    n = 10
    rng = np.random.default_rng(5)
    z_true = np.cumsum(rng.normal(0.0, 0.2, n))
    graph = gtsam.NonlinearFactorGraph()
    initial = gtsam.Values()
    free_z = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-4, 1e-4, 1e-4, 1e-4, 1e6, 1e-4]))
    if bias_prior:
        graph.add(scalar_prior_factor(gtsam.symbol("b", 0), 2.5, 1e-3))
    for k in range(n):
        x, b = gtsam.symbol("x", k), gtsam.symbol("b", k)
        R = head(rng.uniform(-np.pi, np.pi))
        graph.add(gtsam.PriorFactorPose3(x, to_pose(R, [k * 0.5, 0.0, 0.0]), free_z))
        graph.add(baro_altitude_factor(x, b, z_true[k] + 2.5, 0.05))
        if k:
            graph.add(random_walk_factor(gtsam.symbol("b", k - 1), b, 0.01, 0.1))
        initial.insert(x, to_pose(R, [k * 0.5, 0.0, 3.0]))
        initial.insert(b, 0.0)
    return graph, initial, z_true


def test_graph_baro_fixes_altitude_with_bias_prior(head, to_pose) -> None:
    graph, initial, z_true = _baro_graph(head, to_pose, bias_prior=True)
    result = gtsam.LevenbergMarquardtOptimizer(graph, initial).optimize()
    z = np.array([result.atPose3(gtsam.symbol("x", k)).translation()[2] for k in range(len(z_true))])
    b = np.array([result.atDouble(gtsam.symbol("b", k)) for k in range(len(z_true))])
    np.testing.assert_allclose(z, z_true, atol=1e-6)
    np.testing.assert_allclose(b, 2.5, atol=1e-6)


def test_graph_altitude_and_bias_are_jointly_unobservable_without_a_bias_prior(head, to_pose) -> None:
    """Without the bias prior, raising every z and lowering every b by the same amount costs
    nothing (up to the 1e6 m prior sigma on z)."""
    graph, initial, z_true = _baro_graph(head, to_pose, bias_prior=False)
    keys = [k for i in range(len(z_true)) for k in (gtsam.symbol("x", i), gtsam.symbol("b", i))]
    A, _ = graph.linearize(initial).jacobian(gtsam.Ordering(keys))
    # level heads: world z is body +Y, tangent index 4 of each pose; b follows its pose
    null = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0]), len(z_true))
    eigval = np.linalg.eigvalsh(A.T @ A)
    assert np.linalg.norm(A @ null) / np.linalg.norm(null) < 1e-5
    assert eigval[0] < 1e-10 * eigval[-1] and eigval[1] > 1e9 * eigval[0]
