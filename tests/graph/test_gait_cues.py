"""PoseNet gait cues: stance and stillness detection, stance-leg velocity, factors in the graph."""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.data.resample import resample
from mario_fg.estimate.strapdown import initial_state
from mario_fg.geometry import heading, rot_z
from mario_fg.graph.builder import build_graph
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.gait import (
    FEET,
    GaitConfig,
    add_gait_factors,
    gait_cues,
    imu_quiet,
    predict_joint_positions,
    true_joint_positions,
    velocity_cue_covariance,
)
from mario_fg.graph.learned import network_streams
from mario_fg.graph.smoother import solve_graph
from mario_fg.sim import default_recording


def _streams(scenario: str, seed: int, duration: float):
    rec = default_recording(duration=duration, seed=seed, scenario=scenario)
    return rec, network_streams(rec, initial_state(rec))


def test_stance_foot_and_head_velocity_from_true_leg_kinematics_while_walking():
    _, st = _streams("walk", 1, 10.0)
    cues = gait_cues(true_joint_positions(st), st.R, GaitConfig())
    planted = np.linalg.norm(np.gradient(st.joint_pos[:, FEET], axis=0) * 200.0, axis=2) < 0.05
    single = planted.sum(axis=1) == 1
    assert single.mean() > 0.3
    assert np.mean(planted[single, cues.stance[single]]) > 0.9
    v_H = np.einsum("kji,kj->ki", rot_z(heading(st.R_gt)), st.v)
    walking = np.linalg.norm(v_H, axis=1) > 0.5
    assert walking.mean() > 0.5
    assert np.sqrt(np.mean((cues.velocity_H[walking] - v_H[walking]) ** 2)) < 0.05
    assert cues.still[walking].mean() < 0.02


def test_standing_and_sitting_are_still():
    rec, st = _streams("office", 3, 10.0)
    cues = gait_cues(true_joint_positions(st), st.R, GaitConfig(still_speed_max=0.15))
    gt = rec.ground_truth
    t = resample(rec, 200.0).t
    act = np.rint(np.interp(t, gt.t, gt.activity)).astype(int)
    quiet = np.isin(act, [gt.activity_names.index("stand"), gt.activity_names.index("sit")])
    assert quiet.mean() > 0.3
    assert cues.still[quiet].mean() > 0.75
    assert cues.still[~quiet].mean() < 0.2


def test_the_head_imu_is_quiet_when_standing_or_sitting_and_not_while_walking():
    rec, st = _streams("office", 3, 10.0)
    gt = rec.ground_truth
    t = resample(rec, 200.0).t
    act = np.rint(np.interp(t, gt.t, gt.activity)).astype(int)
    quiet = np.isin(act, [gt.activity_names.index("stand"), gt.activity_names.index("sit")])
    imu = imu_quiet(st, GaitConfig())
    assert imu[quiet].mean() > 0.8
    _, walk = _streams("walk", 1, 10.0)
    speed = np.linalg.norm(walk.v[:, :2], axis=1)
    assert (speed > 0.5).mean() > 0.5
    assert imu_quiet(walk, GaitConfig())[speed > 0.5].mean() < 0.02


def test_posenet_gait_factors_enter_the_graph_and_it_solves():
    rec, st = _streams("walk", 2, 6.0)
    joints = predict_joint_positions(st)
    assert joints.shape == (len(st), 9, 3) and np.all(np.isfinite(joints))
    start = initial_state(rec)
    config = GraphConfig(sensors=SENSOR_SETS["base"])
    cg = build_graph(rec, start, config)
    zero, vel = add_gait_factors(cg, rec, st, GaitConfig(still_speed_max=0.1))
    assert zero + vel == len(cg.kf_t) - 1  # every keyframe on the 200 Hz grid (the first lies before it)
    solution = solve_graph(rec, cg, start, config)
    assert np.all(np.isfinite(solution.trajectory.p))


def test_the_barometer_governs_the_vertical_of_the_gait_velocity_cue():
    config = GaitConfig(sigma=[0.1, 0.2, 0.3], correlation_s=2.0)
    with_z = velocity_cue_covariance(config, 10.0, vertical=True)
    np.testing.assert_allclose(with_z, np.diag([0.01, 0.04, 0.09]) * 20.0)
    no_z = velocity_cue_covariance(config, 10.0, vertical=False)
    info = np.linalg.inv(no_z)
    assert info[2, 2] < 1e-3 * np.linalg.inv(with_z)[2, 2]
    np.testing.assert_allclose(info[:2, :2], np.linalg.inv(with_z)[:2, :2], rtol=1e-12)
    assert velocity_cue_covariance(GaitConfig(correlation_s=0.01), 10.0, True)[0, 0] == pytest.approx(GaitConfig().sigma[0] ** 2)


def test_disabled_cues_add_nothing():
    rec, st = _streams("walk", 2, 6.0)
    start = initial_state(rec)
    cg = build_graph(rec, start, GraphConfig(sensors=SENSOR_SETS["base"]))
    n = cg.graph.size()
    assert add_gait_factors(cg, rec, st, GaitConfig(still_speed_max=0.0, velocity_cue=False)) == (0, 0)
    assert cg.graph.size() == n


def test_posenet_runs_on_estimated_attitude_only():
    _, st = _streams("walk", 4, 3.0)
    st.R_gt[:] = np.eye(3)  # truth fields must not be used by the prediction
    st.joint_pos[:] = 0.0
    a = predict_joint_positions(st)
    _, st2 = _streams("walk", 4, 3.0)
    np.testing.assert_allclose(a, predict_joint_positions(st2), atol=1e-6)
