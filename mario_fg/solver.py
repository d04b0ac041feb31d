"""Levenberg-Marquardt in the calling thread, Cholesky with a QR fallback.

gtsam's optimisers call Python ``CustomFactor``s from worker threads, which measured ~25x
slower here than this loop (see docs/orientation.md); Cholesky can fail on stiff IMU models
("Indeterminate linear system", docs/graph.md) depending on the elimination ordering, so a
failed solve is repeated on the next ordering, and with QR when none is left.

Damping is lambda * I on every variable's tangent (gtsam's default, non-diagonal mode), added
as unit-noise Jacobian factors to the linearised graph. Plain Gauss-Newton with step halving
stalled on the IMU-only graph of a 60 s walk (every step halved 5-7 times, 30 iterations,
error 1109), where this loop reached error 196 in 5 iterations (gtsam's LM: 192 after 81).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import gtsam
import numpy as np

LAMBDA_INITIAL = 1e-5
LAMBDA_MIN = 1e-12
LAMBDA_MAX = 1e8


def solve_linear(lin: gtsam.GaussianFactorGraph, orderings: Sequence[gtsam.Ordering], state: dict | None = None) -> gtsam.VectorValues:
    """The least-squares solution of ``lin``: Cholesky on each of ``orderings`` in turn, QR on the
    last one when Cholesky failed on all.

    gtsam's Cholesky fails ("Indeterminate linear system") when, inside a clique, the last pivot
    is 2^12 below the one before (``graph.ordering``), so whether it passes depends on the
    ordering. ``state``, shared by the solves of one LM run, counts in ``state["failed"]`` the
    orderings on which Cholesky failed; later solves skip them, and once all have failed
    (``state["qr"]``) go to QR directly. The failures come from the graph's conditioning, which
    the iterates barely change (on a 300-s learned graph every COLAMD solve after the first
    failed, near the same variable), so each further attempt was a wasted factorisation.
    """
    state = {} if state is None else state
    while not state.get("qr"):
        try:
            return lin.optimize(orderings[state.get("failed", 0)])
        except RuntimeError:
            state["failed"] = state.get("failed", 0) + 1
            state["qr"] = state["failed"] >= len(orderings)
    return lin.optimize(orderings[-1], gtsam.EliminateQR)


class Damping:
    """The damping factors lambda * I of one LM solve, built once and re-weighted per step.

    One identity ``JacobianFactor`` per variable; each step only sets their isotropic noise
    models to sigma = 1/sqrt(lambda) (one shared sigma array per tangent dimension), and the
    damped system shares the linearised graph's factors instead of cloning them. Building a
    fresh sqrt(lambda) * np.eye(d) factor per variable per step took 23 ms on a 3002-variable
    graph, 40 % of one sparse solve; re-weighting takes 4.5 ms. The solves agree with the
    fresh factors' to rounding (~1e-14 relative: gtsam whitens a non-unit model on a
    different code path), so the iterates are the same (``tests/orient/test_lm_solver.py``).
    """

    def __init__(self, values: gtsam.Values) -> None:
        zero = values.zeroVectors()
        self._factors: list[tuple[gtsam.JacobianFactor, int]] = []
        self._graph = gtsam.GaussianFactorGraph()
        parts: dict[int, tuple] = {}
        for key in values.keys():
            d = int(zero.at(key).shape[0])
            if d not in parts:
                parts[d] = (np.eye(d), np.zeros(d), gtsam.noiseModel.Unit.Create(d))
            factor = gtsam.JacobianFactor(key, *parts[d])
            self._factors.append((factor, d))
            self._graph.push_back(factor)

    def damped(self, lin: gtsam.GaussianFactorGraph, lam: float) -> gtsam.GaussianFactorGraph:
        """``lin`` plus lam * ||delta||^2 (sharing ``lin``'s factors; valid until the next call)."""
        sigma = 1.0 / float(np.sqrt(lam))
        sigmas: dict[int, np.ndarray] = {}
        for factor, d in self._factors:
            if d not in sigmas:
                sigmas[d] = np.full(d, sigma)
            factor.setModel(False, sigmas[d])
        damped = gtsam.GaussianFactorGraph()
        damped.push_back(lin)
        damped.push_back(self._graph)
        return damped


class BoundBatched(Protocol):
    """Batched factors bound to one key layout (``factors.batched.BoundBatches``)."""

    def error(self, values: gtsam.Values) -> float: ...

    def linearize(self, values: gtsam.Values, out: gtsam.GaussianFactorGraph) -> None: ...


class Batched(Protocol):
    """Factors of a graph that are also evaluated in batches (``factors.batched.FactorBatches``)."""

    @property
    def indices(self) -> Sequence[int]: ...

    def bind(self, values: gtsam.Values) -> BoundBatched: ...


class _Problem:
    """The graph's error and linearisation, with ``batched``'s factors evaluated in batches."""

    def __init__(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, batched: Batched | None) -> None:
        self.bound = None
        self.graph = graph
        if batched is not None and len(batched.indices) > 0:
            self.graph = gtsam.NonlinearFactorGraph()
            self.graph.push_back(graph)  # shares the factors; removed slots are skipped
            for i in batched.indices:
                self.graph.remove(i)
            self.bound = batched.bind(values)

    def error(self, values: gtsam.Values) -> float:
        err = self.graph.error(values)
        return err if self.bound is None else err + self.bound.error(values)

    def linearize(self, values: gtsam.Values) -> gtsam.GaussianFactorGraph:
        lin = self.graph.linearize(values)
        if self.bound is not None:
            self.bound.linearize(values, lin)
        return lin


class _LazyOrderings(Sequence):
    """Orderings, each either a ``gtsam.Ordering`` or a function making one, made on first use and
    kept: the fallback COLAMD of a whole graph (0.24 CPU-s on a 20-min classical graph) is only
    needed where Cholesky fails on every ordering before it."""

    def __init__(self, items: list) -> None:
        self._items = items

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, i: int):
        item = self._items[i]
        if callable(item):
            item = self._items[i] = item()
        return item


def graph_error(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, batched: Batched | None = None) -> float:
    """The error of ``graph`` at ``values`` (``batched``'s factors evaluated in batches), as :func:`levenberg_marquardt` counts it."""
    return _Problem(graph, values, batched).error(values)


def levenberg_marquardt(
    graph: gtsam.NonlinearFactorGraph,
    values: gtsam.Values,
    max_iterations: int = 30,
    rel_tol: float = 1e-6,
    stats: dict | None = None,
    batched: Batched | None = None,
    orderings: Sequence[gtsam.Ordering] = (),
) -> gtsam.Values:
    """Minimise ``graph`` from ``values`` with Nielsen's damping update.

    After a step with gain ratio rho = actual / predicted decrease > 0, lambda is multiplied by
    max(1/3, 1 - (2 rho - 1)^3); after a rejected step by nu (2, doubling on each rejection):
    plain 10x up / 10x down oscillated between accepted and rejected steps on IMU graphs.
    Stops when the linearised model predicts a decrease below ``rel_tol`` of the error, when
    an accepted step lowers the error by less than that, when lambda exceeds ``LAMBDA_MAX``,
    or after ``max_iterations`` linearisations. ``stats``, if given, receives ``iterations``
    (linearisations), ``stop`` (``tolerance``, ``lambda`` or ``max_iterations``), ``qr``
    (whether Cholesky failed on every ordering and the solves went to QR, :func:`solve_linear`),
    ``cholesky_failed`` (on how many orderings it failed) and ``error`` (the returned values' error).
    ``batched``: factors of ``graph`` (by index) to evaluate in vectorised batches instead of
    one by one (``factors.batched``); the elimination ordering still comes from the whole graph.
    ``orderings``: elimination orderings to try Cholesky on before COLAMD of ``graph`` (the
    keyframe graphs pass ``graph.ordering.keyframe_orderings``).
    """
    stats = {} if stats is None else stats
    orderings = _LazyOrderings([*orderings, lambda: gtsam.Ordering.ColamdNonlinearFactorGraph(graph)])
    problem = _Problem(graph, values, batched)
    err = problem.error(values)
    lam, nu = LAMBDA_INITIAL, 2.0
    zero = values.zeroVectors()
    damping = Damping(values)
    linear: dict = {}
    stats.update(iterations=0, stop="max_iterations", qr=False, cholesky_failed=0, error=err)
    for it in range(max_iterations):
        stats["iterations"] = it + 1
        lin = problem.linearize(values)
        model_err = lin.error(zero)
        while True:
            delta = solve_linear(damping.damped(lin, lam), orderings, linear)
            stats.update(qr=bool(linear.get("qr")), cholesky_failed=linear.get("failed", 0))
            predicted = model_err - lin.error(delta)
            tol = rel_tol * max(err, 1e-12)
            if predicted <= tol:
                stats["stop"] = "tolerance"
                return values
            trial = values.retract(delta)
            trial_err = problem.error(trial)
            if trial_err < err:
                rho = (err - trial_err) / predicted
                lam, nu = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), LAMBDA_MIN), 2.0
                break
            lam, nu = lam * nu, nu * 2.0
            if lam > LAMBDA_MAX:
                stats["stop"] = "lambda"
                return values
        values, decrease, err = trial, err - trial_err, trial_err
        stats["error"] = err
        if decrease <= tol:
            stats["stop"] = "tolerance"
            break
    return values
