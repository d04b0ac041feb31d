"""Gauss-Newton with step halving, in the calling thread, Cholesky with a QR fallback.

gtsam's optimisers call Python ``CustomFactor``s from worker threads, which measured ~25x
slower here than this loop (see docs/orientation.md); Cholesky can fail on stiff IMU models
("Indeterminate linear system", DESIGN.md), so a failed step is re-solved by QR.
"""

from __future__ import annotations

import gtsam


def gauss_newton_step(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, ordering: gtsam.Ordering) -> gtsam.VectorValues:
    """The Gauss-Newton update at ``values`` (Cholesky; QR when Cholesky fails)."""
    lin = graph.linearize(values)
    try:
        return lin.optimize(ordering)
    except RuntimeError:
        return lin.optimize(ordering, gtsam.EliminateQR)


def gauss_newton(
    graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, max_iterations: int = 30, rel_tol: float = 1e-6
) -> gtsam.Values:
    """Minimise ``graph`` from ``values``: GN steps, halved (up to 10 times) until the error drops.

    Stops when an iteration lowers the error by less than ``rel_tol`` (relative), when no
    halved step lowers it, or after ``max_iterations``.
    """
    ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(graph)
    err = graph.error(values)
    for _ in range(max_iterations):
        delta = gauss_newton_step(graph, values, ordering)
        for _ in range(10):
            trial = values.retract(delta)
            trial_err = graph.error(trial)
            if trial_err <= err:
                break
            delta = delta.scale(0.5)
        else:
            break
        values, decrease, err = trial, err - trial_err, trial_err
        if decrease <= rel_tol * max(err, 1e-12):
            break
    return values
