"""Batched linearisation (factors.batched) against the per-factor CustomFactors it replaces."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import I, M, V, X

from factors.batched import FactorBatches, _weight_and_loss
from factors.mag_field import _scalar_residual, mag_field_residual

N = 12


def _cov(rng: np.random.Generator, full: bool) -> np.ndarray:
    if not full:
        return rng.uniform(0.01, 0.2, 3)
    L = np.tril(rng.normal(size=(3, 3))) * 0.1 + np.eye(3) * 0.1
    return L @ L.T


def _values(rng: np.random.Generator, heads: list[np.ndarray]) -> gtsam.Values:
    values = gtsam.Values()
    for k in range(N):
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(heads[k % len(heads)]), rng.normal(size=3) * 3.0))
        values.insert(V(k), rng.normal(size=3))
    values.insert(M(0), 1.3)
    values.insert(I(0), rng.normal(size=3) * 5.0)
    return values


def _graph(rng: np.random.Generator, robust: str | None) -> tuple[gtsam.NonlinearFactorGraph, FactorBatches]:
    """Every family, with diagonal and full covariances and a robust kernel or none; rows far
    enough from the measurement that the kernels are past their thresholds on some of them."""
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1.0)))
    b = FactorBatches()
    for k in range(1, N):
        b.displacement(g, X(k - 1), X(k), rng.normal(size=3), _cov(rng, k % 2 == 0), robust)
        b.body_velocity(g, X(k), V(k), rng.normal(size=3), _cov(rng, k % 3 == 0), robust)
        b.heading_velocity(g, X(k), V(k), rng.normal(size=3), _cov(rng, k % 2 == 1), robust, robust_k=0.8)
        b.mag_yaw(g, X(k), M(0), rng.uniform(-np.pi, np.pi), 0.2, robust)
        R_B_S = gtsam.Rot3.Expmap(rng.normal(size=3)).matrix()
        for _ in range(1 + k % 3):  # several samples per keyframe share one linear factor
            b.mag_field_heading(g, X(k), M(0), I(0), rng.normal(size=3) * 40.0, R_B_S, 0.15, robust)
    g.add(gtsam.PriorFactorVector(V(0), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, 1.0)))
    return g, b


def _batched_linear(g: gtsam.NonlinearFactorGraph, b: FactorBatches, values: gtsam.Values) -> gtsam.GaussianFactorGraph:
    rest = gtsam.NonlinearFactorGraph()
    for i in range(g.size()):
        if i not in set(b.indices):
            rest.push_back(g.at(i))
    lin = rest.linearize(values)
    b.bind(values).linearize(values, lin)
    return lin


@pytest.mark.parametrize("robust", [None, "huber", "cauchy"])
def test_error_equals_the_per_factor_errors(heads, robust):
    rng = np.random.default_rng(3)
    g, b = _graph(rng, robust)
    values = _values(rng, heads)
    per_factor = sum(g.at(i).error(values) for i in b.indices)
    assert len(b) == len(b.indices) > 4 * (N - 1)
    assert b.bind(values).error(values) == pytest.approx(per_factor, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("robust", [None, "huber", "cauchy"])
def test_linear_system_equals_the_per_factor_linearisation(heads, robust):
    """Same information matrix and vector [A b]^T [A b] as gtsam's linearisation of each factor."""
    rng = np.random.default_rng(4)
    g, b = _graph(rng, robust)
    values = _values(rng, heads)
    ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(g)
    ref = g.linearize(values).augmentedHessian(ordering)
    ours = _batched_linear(g, b, values).augmentedHessian(ordering)
    np.testing.assert_allclose(ours, ref, rtol=0.0, atol=1e-12 * np.abs(ref).max())
    assert _batched_linear(g, b, values).size() < g.size()  # the magnetometer rows were grouped


def test_each_linear_factor_equals_gtsams(heads):
    """Row by row (families without shared keys): whitened [A | b] of gtsam's own linearisation."""
    rng = np.random.default_rng(5)
    g = gtsam.NonlinearFactorGraph()
    b = FactorBatches()
    for k in range(1, N):
        b.displacement(g, X(k - 1), X(k), rng.normal(size=3), _cov(rng, True), "cauchy")
    values = _values(rng, heads)
    lin = gtsam.GaussianFactorGraph()
    b.bind(values).linearize(values, lin)
    for n in range(lin.size()):
        ours = lin.at(n)
        keys = ours.keys()
        ref = g.at(keys[1] - X(0) - 1).linearize(values)
        assert list(ref.keys()) == list(keys)
        A_ours, b_ours = ours.jacobian()
        A_ref, b_ref = ref.jacobian()
        np.testing.assert_allclose(A_ours, A_ref, rtol=0.0, atol=1e-12 * np.abs(A_ref).max())
        np.testing.assert_allclose(b_ours, b_ref, rtol=0.0, atol=1e-12 * max(np.abs(b_ref).max(), 1.0))


def test_kernels_match_gtsams_mestimators():
    e = np.r_[0.0, np.geomspace(1e-3, 1e3, 200)]
    for name, k, est in (
        ("huber", 1.345, gtsam.noiseModel.mEstimator.Huber.Create(1.345)),
        ("cauchy", 2.3849, gtsam.noiseModel.mEstimator.Cauchy.Create(2.3849)),
    ):
        w, loss = _weight_and_loss((name, k), e)
        np.testing.assert_allclose(w, [est.weight(x) for x in e], rtol=1e-14)
        np.testing.assert_allclose(loss, [est.loss(x) for x in e], rtol=1e-14)
        w_inst, loss_inst = _weight_and_loss(est, e)  # an mEstimator object: gtsam's own functions
        np.testing.assert_allclose(w_inst, w, rtol=1e-14)
        np.testing.assert_allclose(loss_inst, loss, rtol=1e-14)


def test_mestimator_instance_kernel(heads):
    rng = np.random.default_rng(6)
    g = gtsam.NonlinearFactorGraph()
    b = FactorBatches()
    tukey = gtsam.noiseModel.mEstimator.Tukey.Create(2.0)
    for k in range(1, N):
        b.heading_velocity(g, X(k), V(k), rng.normal(size=3), _cov(rng, False), tukey)
    values = _values(rng, heads)
    assert b.bind(values).error(values) == pytest.approx(sum(g.at(i).error(values) for i in b.indices), rel=1e-12)


def test_restrict_renumbers_to_the_subgraph(heads):
    rng = np.random.default_rng(7)
    g, b = _graph(rng, "huber")
    values = _values(rng, heads)
    picked = [i for i in range(g.size()) if i % 3 != 1]
    sub = gtsam.NonlinearFactorGraph()
    for i in picked:
        sub.push_back(g.at(i))
    rb = b.restrict(picked)
    assert sorted(rb.indices) == [n for n, i in enumerate(picked) if i in set(b.indices)]
    assert rb.bind(values).error(values) == pytest.approx(sum(sub.at(n).error(values) for n in rb.indices), rel=1e-12)


def test_missing_key_is_reported(heads):
    rng = np.random.default_rng(8)
    g = gtsam.NonlinearFactorGraph()
    b = FactorBatches()
    b.displacement(g, X(0), X(N + 5), np.zeros(3), np.ones(3))
    with pytest.raises(KeyError, match="Pose3 key"):
        b.bind(_values(rng, heads))


def test_batched_mag_field_residual_equals_the_scalar_path(heads):
    rng = np.random.default_rng(9)
    R = np.array(heads)
    n = len(R)
    psi0, m, hi = rng.uniform(-3, 3, n), rng.normal(size=(n, 3)) * 40, rng.normal(size=(n, 3)) * 5
    R_B_S = gtsam.Rot3.Expmap(rng.normal(size=3)).matrix()
    batched = mag_field_residual(R, psi0, m, hi, R_B_S)
    for k in range(n):
        for got, want in zip(batched, _scalar_residual(R[k], float(psi0[k]), m[k], hi[k], R_B_S), strict=True):
            np.testing.assert_allclose(got[k], want, rtol=1e-13, atol=1e-15)
