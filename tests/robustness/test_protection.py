"""End to end on short faulty recordings: what each protection changes in the graph and the estimate.

Closer to the truth (classical graph, no pedestrian model, 20 s, seed 1): the baro
step test and the IMU2 clock alignment. The bias-jump test flags the jump and the classical graph
gives it to the IMU that jumped (tests/robustness/test_gating.py, tests/cli/test_fault_warnings.py;
the estimates on 5-min recordings: results/robustness.md). The magnetometer gate and gap bridging did not bring this 20 s
classical estimate closer; their tests check what they do to the graph (60 s results, which
differ: results/robustness.md, docs/robustness.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph.builder import build_graph
from mario_fg.graph.config import GraphConfig
from mario_fg.graph.smoother import solve_batch
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig
from mario_fg.sim.faults import Dropout, MagDisturbance, PressureStep, TimeOffset

CLOSER = {
    "baro_step": (PressureStep(t_s=10.0, step_pa=12.0), "ate_v"),
    "clock": (TimeOffset(stream="imu2", offset_s=0.03), "ate"),
}


@pytest.mark.slow
@pytest.mark.parametrize("protection", list(CLOSER))
def test_protection_brings_the_estimate_closer_to_truth(protection):
    fault, metric = CLOSER[protection]
    rec = simulate_recording(SimConfig(duration=20.0, seed=1, faults=[fault]))
    gt = ground_truth_trajectory(rec.ground_truth)
    base = GraphConfig()
    on = evaluate_trajectories(solve_batch(rec, base).trajectory, gt).metrics[metric]
    off = evaluate_trajectories(solve_batch(rec, base.without_protection(protection)).trajectory, gt).metrics[metric]
    assert on < off


def test_mag_gate_drops_the_heading_factors_of_the_disturbance():
    rec = simulate_recording(SimConfig(duration=24.0, seed=1, faults=[MagDisturbance(t_start_s=8.0, duration_s=4.0)]))
    config = GraphConfig(sensors=frozenset({"mag"}))
    on = build_graph(rec, initial_state(rec), config)
    off = build_graph(rec, initial_state(rec), config.without_protection("mag"))
    inside = ((rec.mag.t >= 8.0) & (rec.mag.t <= 12.0)).sum()
    assert off.graph.size() - on.graph.size() >= inside
    assert on.graph.size() >= len(on.keyframe_factors[0]) + len(rec.mag.t) // 2


@pytest.mark.slow
def test_gap_bridging_keeps_keyframes_through_an_imu_dropout():
    rec = simulate_recording(SimConfig(duration=12.0, seed=1, faults=[Dropout(stream="imu", t_s=5.0, duration_s=2.0)]))
    gt = ground_truth_trajectory(rec.ground_truth)
    config = GraphConfig(sensors=frozenset({"mag", "baro"}))
    on = solve_batch(rec, config).trajectory
    off = solve_batch(rec, config.without_protection("gaps")).trajectory
    assert np.diff(on.t).max() < 0.11
    assert np.diff(off.t).max() > 2.0
    assert np.all(np.isfinite(on.p)) and evaluate_trajectories(on, gt).metrics["ate_v"] < 0.5


def test_classical_drift_test_flags_a_weather_front_seen_while_standing():
    from mario_fg.graph.config import CLASSICAL
    from mario_fg.sim.faults import WeatherFront

    def built(faults):
        rec = simulate_recording(SimConfig(duration=90.0, seed=2, scenario="office", faults=faults))
        return build_graph(rec, initial_state(rec), CLASSICAL)

    front = built([WeatherFront(t_start_s=10.0, duration_s=70.0, delta_pa=-300.0)])
    quiet_s = front.detections["pedestrian_quiet_windows"] * CLASSICAL.ped_window_s
    assert quiet_s > 0.1 * (front.kf_t[-1] - front.kf_t[0])
    assert front.detections["baro_drift_intervals"] > 0
    assert built([]).detections["baro_drift_intervals"] == 0


def test_a_bridged_gap_tightens_the_solve_tolerance():
    from dataclasses import replace

    from mario_fg.graph.config import CLASSICAL
    from mario_fg.graph.smoother import solve_tolerance

    clean = simulate_recording(SimConfig(duration=8.0, seed=1))
    holed = simulate_recording(SimConfig(duration=8.0, seed=1, faults=[Dropout(stream="imu", t_s=4.0, duration_s=1.0)]))
    assert solve_tolerance(build_graph(clean, initial_state(clean), CLASSICAL), CLASSICAL) == CLASSICAL.rel_tol == 1e-4
    cg = build_graph(holed, initial_state(holed), CLASSICAL)
    assert cg.detections["imu_gap_intervals"] > 0
    assert solve_tolerance(cg, CLASSICAL) == CLASSICAL.gap_rel_tol == 1e-6
    assert solve_tolerance(cg, replace(CLASSICAL, gap_rel_tol=None)) == 1e-4
    off = CLASSICAL.without_protection("gaps")  # no bridging, so no gap is found and the tolerance stays
    assert solve_tolerance(build_graph(holed, initial_state(holed), off), off) == 1e-4
