"""The analytic pedestrian model: step phase, step detection on a simulated walk, stillness, and its factors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mario_fg.estimate.strapdown import initial_state
from mario_fg.graph import pedestrian as P
from mario_fg.graph.builder import build_graph, keyframe_times
from mario_fg.graph.config import CLASSICAL, SENSOR_SETS
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig


def test_step_phase_counts_steps_and_stays_flat_over_pauses():
    steps = np.array([0.0, 0.5, 1.0, 4.0, 4.5])
    t = np.array([0.0, 0.25, 1.0, 2.0, 3.9, 4.5])
    np.testing.assert_allclose(P.step_phase(steps, t, 1.2), [0.0, 0.5, 2.0, 2.0, 2.0, 4.0])
    np.testing.assert_allclose(P.step_frequency(steps, np.array([0.5, 10.0]), 1.2), [2.0, 0.0])


@pytest.fixture(scope="module")
def walk():
    return simulate_recording(SimConfig(duration=30.0, seed=3, scenario="walk"))


def test_steps_and_distance_of_a_simulated_walk(walk):
    kf = keyframe_times(walk, 10.0)
    win = P.pedestrian_windows(walk.imu, kf, CLASSICAL)
    gt = walk.ground_truth
    true = np.linalg.norm(np.diff(np.column_stack([np.interp(kf[[i for i, _ in win.pairs] + [win.pairs[-1][1]]], gt.t, gt.p[:, k]) for k in range(2)]), axis=0), axis=1)
    assert win.forward_m.sum() == pytest.approx(true.sum(), rel=0.25)
    walking = true > 0.5
    assert np.all(win.steps[walking] >= 1.0) and not win.still[walking].any()


def test_still_person_gets_zero_displacement_windows():
    rec = simulate_recording(SimConfig(duration=20.0, seed=5, scenario="office"))
    kf = keyframe_times(rec, 10.0)
    win = P.pedestrian_windows(rec.imu, kf, CLASSICAL)
    gt = rec.ground_truth
    ends = np.array([[i, j] for i, j in win.pairs])
    p = np.column_stack([np.interp(kf[ends.ravel()], gt.t, gt.p[:, k]) for k in range(2)]).reshape(-1, 2, 2)
    moved = np.linalg.norm(p[:, 1] - p[:, 0], axis=1)
    assert win.still.any()
    assert np.all(moved[win.still] < 0.3)


def test_the_classical_graph_gets_the_factors_only_when_asked(walk):
    start = initial_state(walk)
    on = build_graph(walk, start, replace(CLASSICAL, sensors=SENSOR_SETS["base"]))
    off = build_graph(walk, start, replace(CLASSICAL, sensors=SENSOR_SETS["base"], pedestrian=False))
    assert on.detections["pedestrian_step_windows"] >= 20
    assert "pedestrian_step_windows" not in off.detections
    assert on.graph.size() > off.graph.size()
