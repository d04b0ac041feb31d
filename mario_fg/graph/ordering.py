"""Elimination orderings of the keyframe graphs, on which gtsam's Cholesky does not give up.

gtsam's sparse Cholesky declares a system "indeterminate" when, inside one clique, the last
pivot of R is more than 2^12 below the one before it (``choleskyPartial``'s exponent test),
whether or not the system is positive definite. With plain COLAMD the learned graphs of a
minute or more end on a late keyframe whose position carries the chain's drift mode (a smooth
position ramp, 1e-10 of the largest eigenvalue after Jacobi scaling on a 60-s walk): every
Cholesky solve failed and LM ran on QR, 5-10x slower per solve. Leaving the prior-anchored
first keyframe and the global states (psi0, hard iron) for the root, whose pivots are all well
determined, passed: COLAMD with those keys last (the least fill), else the keyframes
eliminated from the last back to the first. ``mario_fg.solver`` tries them in this order,
then plain COLAMD, then QR (docs/graph.md "Elimination ordering").
"""

from __future__ import annotations

from collections.abc import Iterable

import gtsam
from gtsam.symbol_shorthand import B, C, V, X

from mario_fg.graph.builder import HARD_IRON_KEY, PSI0_KEY, baro_bias_key

KEYFRAME_FAMILIES = "bchvx"
"""Per-keyframe state letters, in their order inside one keyframe: IMU 1 bias, IMU 2 bias,
baro bias, velocity, pose (``graph.builder``)."""


def root_keys(keys: Iterable[int]) -> list[int]:
    """Of ``keys``, the first keyframe's states and the global states: the ones to eliminate last."""
    present = set(keys)
    return [k for k in (B(0), C(0), baro_bias_key(0), V(0), X(0), PSI0_KEY, HARD_IRON_KEY) if k in present]


def backwards_in_time(keys: Iterable[int]) -> gtsam.Ordering:
    """The keyframe states from the last keyframe back to the first (biases before velocity and
    pose), then every other key."""

    def rank(key: int) -> tuple[int, int, int]:
        symbol = gtsam.Symbol(key)
        letter = chr(symbol.chr())
        if letter in KEYFRAME_FAMILIES:
            return (0, -int(symbol.index()), KEYFRAME_FAMILIES.index(letter))
        return (1, int(symbol.index()), symbol.chr())

    ordering = gtsam.Ordering()
    for key in sorted(keys, key=rank):
        ordering.push_back(key)
    return ordering


def keyframe_orderings(graph: gtsam.NonlinearFactorGraph, keys: Iterable[int]) -> list[gtsam.Ordering]:
    """The orderings to try Cholesky on, best first: COLAMD with :func:`root_keys` last, then
    :func:`backwards_in_time`. ``keys``: the variables of ``graph``."""
    keys = list(keys)
    last = gtsam.KeyVector(root_keys(keys))
    return [gtsam.Ordering.ColamdConstrainedLastNonlinearFactorGraph(graph, last), backwards_in_time(keys)]
