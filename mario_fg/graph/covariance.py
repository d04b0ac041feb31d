"""Marginal covariances of graph states at the solution, by QR elimination.

gtsam's ``Marginals`` factorises with Cholesky, which raised "Indeterminate linear system" on
the stiff IMU graphs here (docs/graph.md); eliminating the linearised graph with QR into a Bayes
tree and asking it for each variable's marginal works on the same graphs. Covariances are in
each variable's tangent space at the estimate (gtsam's right perturbation): for a pose,
[rotation (rad), translation (m)] with T_true = T_est Exp(xi); for a velocity, m/s in W.
"""

from __future__ import annotations

from collections.abc import Iterable

import gtsam
import numpy as np


def marginal_covariances(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, keys: Iterable[int]) -> dict[int, np.ndarray]:
    """Marginal covariance of each of ``keys`` at linearisation point ``values``."""
    lin = graph.linearize(values)
    tree = lin.eliminateMultifrontal(gtsam.Ordering.ColamdNonlinearFactorGraph(graph), gtsam.EliminateQR)
    out = {}
    for key in keys:
        info = tree.marginalFactor(key, gtsam.EliminateQR).information()
        out[key] = np.linalg.inv(info)
    return out
