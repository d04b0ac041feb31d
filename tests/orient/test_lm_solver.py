"""The LM loop (mario_fg.solver): re-weighted damping factors give the iterates of fresh ones (to rounding)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors.batched import FactorBatches
from mario_fg import solver


def _problem(seed: int = 0) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
    """A noisy pose chain with velocity (3) and scalar (1) states, started far from its optimum."""
    rng = np.random.default_rng(seed)
    g = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    g.add(gtsam.PriorFactorPose3(0, gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 0.01)))
    for k in range(30):
        step = gtsam.Pose3(gtsam.Rot3.Expmap(0.3 * rng.standard_normal(3)), rng.standard_normal(3))
        g.add(gtsam.BetweenFactorPose3(k, k + 1, step, gtsam.noiseModel.Isotropic.Sigma(6, 0.05)))
        if k % 7 == 3:
            g.add(gtsam.BetweenFactorPose3(k - 3, k + 1, step, gtsam.noiseModel.Isotropic.Sigma(6, 0.5)))
    for k in range(31):
        values.insert(k, gtsam.Pose3(gtsam.Rot3.Expmap(0.5 * rng.standard_normal(3)), 3.0 * rng.standard_normal(3)))
    g.add(gtsam.PriorFactorVector(100, np.array([1.0, -2.0, 0.5]), gtsam.noiseModel.Isotropic.Sigma(3, 0.1)))
    g.add(gtsam.PriorFactorDouble(101, 4.0, gtsam.noiseModel.Isotropic.Sigma(1, 0.2)))
    values.insert(100, np.zeros(3))
    values.insert(101, 0.0)
    return g, values


def _fresh_damping(values: gtsam.Values, lam: float) -> gtsam.GaussianFactorGraph:
    """The damping the loop built before: a sqrt(lam) * I unit-noise factor per variable."""
    damping = gtsam.GaussianFactorGraph()
    zero = values.zeroVectors()
    for key in values.keys():
        d = zero.at(key).shape[0]
        damping.add(key, float(np.sqrt(lam)) * np.eye(d), np.zeros(d), gtsam.noiseModel.Unit.Create(d))
    return damping


def _reference_lm(graph, values, max_iterations, rel_tol):
    """The loop before re-weighted damping (cloned linear graph, fresh damping factors)."""
    ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(graph)
    err, lam, nu = graph.error(values), solver.LAMBDA_INITIAL, 2.0
    zero = values.zeroVectors()
    for _ in range(max_iterations):
        lin = graph.linearize(values)
        model_err = lin.error(zero)
        while True:
            damped = lin.clone()
            damped.push_back(_fresh_damping(values, lam))
            delta = solver.solve_linear(damped, [ordering])
            predicted = model_err - lin.error(delta)
            tol = rel_tol * max(err, 1e-12)
            if predicted <= tol:
                return values
            trial = values.retract(delta)
            trial_err = graph.error(trial)
            if trial_err < err:
                rho = (err - trial_err) / predicted
                lam, nu = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), solver.LAMBDA_MIN), 2.0
                break
            lam, nu = lam * nu, nu * 2.0
            if lam > solver.LAMBDA_MAX:
                return values
        values, decrease, err = trial, err - trial_err, trial_err
        if decrease <= tol:
            break
    return values


@pytest.mark.parametrize("lam", [1e-12, 3.7e-9, 1e-5, 0.123456789, 1.0, 2.0, 77.7, 1e8])
def test_reweighted_damping_solves_like_fresh_factors(lam):
    graph, values = _problem()
    lin = graph.linearize(values)
    ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(graph)
    damping = solver.Damping(values)
    damping.damped(lin, 5.0)  # a previous step's weights must not leak into this one
    fresh = lin.clone()
    fresh.push_back(_fresh_damping(values, lam))
    a = solver.solve_linear(damping.damped(lin, lam), [ordering])
    b = solver.solve_linear(fresh, [ordering])
    scale = max(np.abs(b.at(key)).max() for key in values.keys())
    for key in values.keys():
        np.testing.assert_allclose(a.at(key), b.at(key), rtol=0.0, atol=1e-12 * scale)
    assert lin.size() == graph.size()  # the linearised graph itself is not extended


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lm_iterates_are_identical_to_the_fresh_damping_loop(seed):
    graph, values = _problem(seed)
    ours = solver.levenberg_marquardt(graph, values, 30, 1e-9)
    ref = _reference_lm(graph, values, 30, 1e-9)
    assert ours.equals(ref, 1e-9)
    assert graph.error(ours) < 1e-3 * graph.error(values)


@pytest.mark.parametrize("seed", [0, 3])
def test_batched_factors_give_the_per_factor_iterates(seed):
    """The same graph with its custom factors evaluated in batches: same solution, same iterations."""
    graph, values = _problem(seed)
    rng = np.random.default_rng(seed)
    batches = FactorBatches()
    for k in range(1, 30, 2):
        batches.displacement(graph, k - 1, k + 1, rng.normal(size=3), rng.uniform(0.01, 0.1, 3), "huber")
        batches.heading_velocity(graph, k, 100, rng.normal(size=3), rng.uniform(0.1, 0.3, 3))
    stats_a: dict = {}
    stats_b: dict = {}
    ours = solver.levenberg_marquardt(graph, values, 30, 1e-9, stats_a, batched=batches)
    ref = solver.levenberg_marquardt(graph, values, 30, 1e-9, stats_b)
    assert ours.equals(ref, 1e-9)
    error_a, error_b = stats_a.pop("error"), stats_b.pop("error")
    assert stats_a == stats_b
    assert error_a == pytest.approx(error_b, rel=1e-9) and error_a == pytest.approx(graph.error(ours), rel=1e-9)
    assert graph.error(ours) < 1e-2 * graph.error(values)


def test_after_a_cholesky_failure_the_solves_of_one_run_go_to_qr():
    singular = gtsam.GaussianFactorGraph()
    singular.add(0, np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([1.0, 0.0]), gtsam.noiseModel.Unit.Create(2))
    singular.add(1, np.eye(2), np.array([2.0, -1.0]), gtsam.noiseModel.Unit.Create(2))
    ordering = gtsam.Ordering()
    ordering.push_back(0)
    ordering.push_back(1)
    with pytest.raises(RuntimeError):
        singular.optimize(ordering)
    state: dict = {}
    solver.solve_linear(singular, [ordering], state)
    assert state["qr"]
    graph, values = _problem()
    lin = graph.linearize(values)
    order = gtsam.Ordering.ColamdNonlinearFactorGraph(graph)
    qr, chol = solver.solve_linear(lin, [order], state), solver.solve_linear(lin, [order])
    assert qr.equals(lin.optimize(order, gtsam.EliminateQR), 0.0)
    for key in values.keys():
        np.testing.assert_allclose(qr.at(key), chol.at(key), rtol=0.0, atol=1e-9)
    stats: dict = {}
    solver.levenberg_marquardt(graph, values, 30, 1e-9, stats)
    assert stats["qr"] is False


def test_the_fallback_ordering_is_made_only_when_needed():
    from mario_fg.solver import _LazyOrderings

    made = []

    def fallback():
        made.append(1)
        return "colamd"

    orderings = _LazyOrderings(["first", fallback])
    assert len(orderings) == 2 and orderings[0] == "first" and not made
    assert orderings[-1] == "colamd" and orderings[1] == "colamd" and made == [1]
    assert list(orderings) == ["first", "colamd"] and made == [1]
