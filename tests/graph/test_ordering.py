"""The keyframe graphs' elimination ordering (``graph.ordering``) and the Cholesky cascade it feeds."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import B, C, V, X
from synthetic import graph_with_true_displacements, kinematic_recording

from mario_fg import pipeline, solver
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.graph.builder import HARD_IRON_KEY, PSI0_KEY, baro_bias_key
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.ordering import backwards_in_time, keyframe_orderings, root_keys
from mario_fg.graph.smoother import chunked_values
from mario_fg.sim import SimConfig, simulate_recording


def _keys(ordering: gtsam.Ordering) -> list[int]:
    return [ordering.at(i) for i in range(ordering.size())]


KEYS = [X(0), X(1), V(0), V(1), B(0), B(1), C(1), C(0), baro_bias_key(1), baro_bias_key(0), PSI0_KEY, HARD_IRON_KEY]


def test_backwards_in_time_goes_from_the_last_keyframe_to_the_first_biases_first_globals_last():
    order = _keys(backwards_in_time(reversed(KEYS)))
    assert order[:5] == [B(1), C(1), baro_bias_key(1), V(1), X(1)]
    assert order[5:10] == [B(0), C(0), baro_bias_key(0), V(0), X(0)]
    assert set(order[10:]) == {PSI0_KEY, HARD_IRON_KEY}


def test_the_constrained_colamd_ordering_ends_on_the_first_keyframe_and_the_globals():
    graph = gtsam.NonlinearFactorGraph()
    unit = gtsam.noiseModel.Unit
    for k in range(5):
        graph.add(gtsam.BetweenFactorPose3(X(k), X(k + 1), gtsam.Pose3(), unit.Create(6)))
        graph.add(gtsam.BetweenFactorVector(V(k), V(k + 1), np.zeros(3), unit.Create(3)))
    graph.add(gtsam.PriorFactorDouble(PSI0_KEY, 0.0, unit.Create(1)))
    keys = list(graph.keyVector())
    assert set(root_keys(keys)) == {X(0), V(0), PSI0_KEY}
    colamd_last, backwards = keyframe_orderings(graph, keys)
    assert set(_keys(colamd_last)[-3:]) == {X(0), V(0), PSI0_KEY} and sorted(_keys(colamd_last)) == sorted(keys)
    assert _keys(backwards)[:2] == [V(5), X(5)]


@pytest.fixture(scope="module")
def minute_walk_first_system():
    """The first damped linear system of the whole graph of graph-fused TLIO +all on a 60-s simulated walk, and its LM stats."""
    captured: dict = {}
    original = solver.solve_linear

    def capture(lin, orderings, state=None):
        if len(lin.keys()) > len(captured.get("keys", ())):  # the first system of the whole graph (after the bias prefix's)
            captured["chol"] = []
            for ordering in orderings:
                try:
                    captured["chol"].append(lin.optimize(ordering))
                except RuntimeError:
                    captured["chol"].append(None)
            captured["qr"] = lin.optimize(orderings[-1], gtsam.EliminateQR)
            captured["keys"] = list(lin.keys())
        return original(lin, orderings, state)

    solver.solve_linear = capture
    try:
        rec = simulate_recording(SimConfig(duration=60.0, seed=102))  # COLAMD fails on 102-105; 101 passes it since Base = base-ft
        est = pipeline.estimate(rec, pipeline.EstimatorSpec(method="graph-fused", sensors="all", backbone="tlio", init_from_truth=True))
    finally:
        solver.solve_linear = original
    return captured, est.solution.solver


def test_cholesky_solves_the_minute_long_learned_graph_on_the_keyframe_orderings(minute_walk_first_system):
    """Plain COLAMD's Cholesky fails on this graph (why the orderings exist); both keyframe orderings' agree with QR."""
    captured, stats = minute_walk_first_system
    *keyframe, colamd = captured["chol"]
    assert colamd is None
    assert len(keyframe) == 2 and all(solution is not None for solution in keyframe)
    scale = max(np.abs(captured["qr"].at(k)).max() for k in captured["keys"])
    for solution in keyframe:
        for key in captured["keys"]:
            np.testing.assert_allclose(solution.at(key), captured["qr"].at(key), rtol=0.0, atol=1e-6 * scale)
    assert stats["qr"] is False and stats["cholesky_failed"] == 0 and stats["stop"] == "tolerance"


def test_a_failed_ordering_hands_the_run_to_colamd_with_the_same_iterates():
    """On this 8-s learned graph of an exact kinematic walk Cholesky fails on the backwards-in-time
    ordering and passes on COLAMD: the run moves to COLAMD after the first failure and gives
    exactly COLAMD's iterates."""
    rec = kinematic_recording(duration=8.0)
    start = initial_state(rec)
    cg, _, _ = graph_with_true_displacements(rec, start, ground_truth_trajectory(rec.ground_truth), bias_m=0.02)
    values, _ = chunked_values(rec, cg, start, GraphConfig(sensors=SENSOR_SETS["base"]))
    stats_a: dict = {}
    stats_b: dict = {}
    keyframe = [backwards_in_time(values.keys())]
    ours = solver.levenberg_marquardt(cg.graph, values, 30, 1e-9, stats_a, batched=cg.batches, orderings=keyframe)
    ref = solver.levenberg_marquardt(cg.graph, values, 30, 1e-9, stats_b, batched=cg.batches)
    assert ours.equals(ref, 1e-12)
    assert stats_a["cholesky_failed"] == 1 and stats_b["cholesky_failed"] == 0
    assert stats_a["qr"] is False and stats_b["qr"] is False
    assert stats_a["iterations"] == stats_b["iterations"]
