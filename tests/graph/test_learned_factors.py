"""Learned displacement factors from the shipped TLIO in the classical graph (graph-fused, first cut)."""

from __future__ import annotations

import pytest

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import initial_state, strapdown
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph.builder import build_graph
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.learned import add_displacement_factors
from mario_fg.graph.smoother import solve_graph
from mario_fg.sim import default_recording


def test_displacement_factors_bound_the_drift_of_inertial_integration():
    rec = default_recording(duration=20.0, seed=1)
    gt = ground_truth_trajectory(rec.ground_truth)
    config = GraphConfig(sensors=SENSOR_SETS["base"])
    start = initial_state(rec)
    cg = build_graph(rec, start, config)
    n = add_displacement_factors(cg, rec, start, "tlio-base", config.keyframe_hz)
    # one per keyframe after the first second, less windows that leave the common 200 Hz grid at the ends
    assert len(cg.kf_t) - 12 <= n <= len(cg.kf_t) - 10
    fused = evaluate_trajectories(solve_graph(rec, cg, start, config).trajectory, gt).metrics
    inertial = evaluate_trajectories(strapdown(rec), gt).metrics
    assert fused["ate"] < 0.1 * inertial["ate"]
    assert fused["ate"] < 3.0


def test_only_displacement_backbones_are_accepted():
    rec = default_recording(duration=12.0, seed=2)
    start = initial_state(rec)
    cg = build_graph(rec, start, GraphConfig(sensors=SENSOR_SETS["base"]))
    with pytest.raises(InputError, match="displacement factors need one of tlio"):
        add_displacement_factors(cg, rec, start, "airio-base", 10.0)
