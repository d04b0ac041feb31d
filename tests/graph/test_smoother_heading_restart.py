"""The second solve of ``graph.smoother`` where the first left the magnetometer factors far off."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from synthetic import graph_with_true_displacements, kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.graph import smoother
from mario_fg.graph.config import SENSOR_SETS, GraphConfig

CONFIG = GraphConfig(sensors=SENSOR_SETS["all"])
"""The graph of ``synthetic.graph_with_true_displacements`` with every sensor (bias nodes every 1 s)."""


@pytest.fixture(scope="module")
def walk():
    rec = kinematic_recording(duration=12.0)
    start = initial_state(rec)
    return rec, start, ground_truth_trajectory(rec.ground_truth)


def _graph(walk):
    rec, start, gt = walk
    return graph_with_true_displacements(rec, start, gt, sensors="all")


def test_mag_mean_error_is_the_mean_of_the_field_heading_factors(walk):
    rec, start, _ = walk
    cg, _, R = _graph(walk)
    values = smoother.chained_values(rec, cg, start, CONFIG, R)
    indices = cg.batches.family_indices("mag_field_heading")
    assert len(indices) > 50
    expected = np.mean([cg.graph.at(i).error(values) for i in indices])
    assert smoother.mag_mean_error(cg, values) == pytest.approx(expected, rel=1e-9)
    base, _, _ = graph_with_true_displacements(rec, start, walk[2])
    assert smoother.mag_mean_error(base, values) is None


def test_a_clean_solve_is_kept_and_a_flagged_one_solved_again(walk):
    rec, start, _ = walk
    cg, _, R = _graph(walk)
    clean = smoother.solve_graph(rec, cg, start, CONFIG, attitude=R)
    assert clean.solver["heading_restart"] is None  # no false alarm on the exact recording
    cg, _, R = _graph(walk)
    flagged = smoother.solve_graph(rec, cg, start, replace(CONFIG, heading_restart_mag_error=-1.0), attitude=R)  # every solve flagged
    restart = flagged.solver["heading_restart"]
    assert restart["kept"] == ("prefix guess" if restart["prefix_error"] < restart["first_error"] else "first")
    assert flagged.solver["iterations"] > clean.solver["iterations"]
    assert flagged.final_error <= max(restart["first_error"], restart["prefix_error"]) * (1 + 1e-6)
    np.testing.assert_allclose(flagged.trajectory.p, clean.trajectory.p, atol=0.05)
