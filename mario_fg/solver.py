"""Levenberg-Marquardt in the calling thread, Cholesky with a QR fallback.

gtsam's optimisers call Python ``CustomFactor``s from worker threads, which measured ~25x
slower here than this loop (see docs/orientation.md); Cholesky can fail on stiff IMU models
("Indeterminate linear system", DESIGN.md), so a failed solve is repeated with QR.

Damping is lambda * I on every variable's tangent (gtsam's default, non-diagonal mode), added
as unit-noise Jacobian factors to the linearised graph. Plain Gauss-Newton with step halving
stalled on the IMU-only graph of a 60 s walk (every step halved 5-7 times, 30 iterations,
error 1109), where this loop reached error 196 in 5 iterations (gtsam's LM: 192 after 81).
"""

from __future__ import annotations

import gtsam
import numpy as np

LAMBDA_INITIAL = 1e-5
LAMBDA_MIN = 1e-12
LAMBDA_MAX = 1e8


def solve_linear(lin: gtsam.GaussianFactorGraph, ordering: gtsam.Ordering) -> gtsam.VectorValues:
    """The least-squares solution of ``lin`` (Cholesky; QR when Cholesky fails)."""
    try:
        return lin.optimize(ordering)
    except RuntimeError:
        return lin.optimize(ordering, gtsam.EliminateQR)


def _damping(dims: list[tuple[int, int]], lam: float) -> gtsam.GaussianFactorGraph:
    damping = gtsam.GaussianFactorGraph()
    s = float(np.sqrt(lam))
    for key, d in dims:
        damping.add(key, s * np.eye(d), np.zeros(d), gtsam.noiseModel.Unit.Create(d))
    return damping


def levenberg_marquardt(
    graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, max_iterations: int = 30, rel_tol: float = 1e-6
) -> gtsam.Values:
    """Minimise ``graph`` from ``values`` with Nielsen's damping update.

    After a step with gain ratio rho = actual / predicted decrease > 0, lambda is multiplied by
    max(1/3, 1 - (2 rho - 1)^3); after a rejected step by nu (2, doubling on each rejection):
    plain 10x up / 10x down oscillated between accepted and rejected steps on IMU graphs.
    Stops when the linearised model predicts a decrease below ``rel_tol`` of the error, when
    an accepted step lowers the error by less than that, when lambda exceeds ``LAMBDA_MAX``,
    or after ``max_iterations`` linearisations.
    """
    ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(graph)
    err = graph.error(values)
    lam, nu = LAMBDA_INITIAL, 2.0
    zero = values.zeroVectors()
    dims = [(int(k), int(zero.at(k).shape[0])) for k in values.keys()]
    for _ in range(max_iterations):
        lin = graph.linearize(values)
        model_err = lin.error(zero)
        while True:
            damped = lin.clone()
            damped.push_back(_damping(dims, lam))
            delta = solve_linear(damped, ordering)
            predicted = model_err - lin.error(delta)
            tol = rel_tol * max(err, 1e-12)
            if predicted <= tol:
                return values
            trial = values.retract(delta)
            trial_err = graph.error(trial)
            if trial_err < err:
                rho = (err - trial_err) / predicted
                lam, nu = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), LAMBDA_MIN), 2.0
                break
            lam, nu = lam * nu, nu * 2.0
            if lam > LAMBDA_MAX:
                return values
        values, decrease, err = trial, err - trial_err, trial_err
        if decrease <= tol:
            break
    return values
