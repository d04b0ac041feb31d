"""The chained initial guess (``graph.chained``) of a learned graph, on an exact kinematic recording."""

from __future__ import annotations

from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import B, X
from synthetic import graph_with_true_displacements, kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.geometry import heading, rot_z, rotation_from_wxyz, wrap_angle
from mario_fg.graph.builder import build_graph
from mario_fg.graph.chained import chained_states, folded_knots, mag_globals
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.learned import keyframe_samples
from mario_fg.graph.smoother import chained_values, chunked_values, heading_drift_rate, solve_graph
from mario_fg.nets.features import recording_streams

CONFIG = GraphConfig(sensors=SENSOR_SETS["base"])


@pytest.fixture(scope="module")
def walk():
    rec = kinematic_recording(duration=12.0)
    start = initial_state(rec)
    gt = ground_truth_trajectory(rec.ground_truth)
    return rec, start, gt


def test_chained_states_recover_the_true_positions_and_velocities(walk):
    rec, start, gt = walk
    cg, p, R = graph_with_true_displacements(rec, start, gt)
    pos, vel = chained_states(cg, R, start, 1e-3, 1e-2, 0.3)
    assert np.max(np.linalg.norm(pos - p, axis=1)) < 0.05
    v_true = gt.v[np.searchsorted(gt.t, cg.kf_t)]
    assert np.sqrt(np.mean(np.sum((vel - v_true) ** 2, axis=1))) < 0.05
    keys, z, W = cg.batches.rows("displacement")
    assert keys.shape == (len(cg.kf_t) - 10, 2) and z.shape == (len(keys), 3) and W.shape == (len(keys), 3, 3)
    np.testing.assert_allclose(W[0], np.eye(3) / 0.05)


def test_chained_guess_converges_to_the_chunked_optimum(walk):
    rec, start, gt = walk
    cg, _, R = graph_with_true_displacements(rec, start, gt, bias_m=0.02)
    tight = replace(CONFIG, rel_tol=1e-9)
    chunks = solve_graph(rec, cg, start, replace(tight, initial_guess="chunks"))
    chained = solve_graph(rec, cg, start, replace(tight, initial_guess="chained"), attitude=R)
    assert chunks.solver["initial_guess"] == "chunks" and chained.solver["initial_guess"] == "chained"
    assert chained.final_error == pytest.approx(chunks.final_error, rel=1e-6)
    np.testing.assert_allclose(chained.trajectory.p, chunks.trajectory.p, atol=1e-4)
    # without an attitude the chained guess is made at the primary IMU's own attitude estimate
    own = solve_graph(rec, cg, start, replace(tight, initial_guess="chained"))
    assert own.solver["initial_guess"] == "chained"
    assert own.final_error == pytest.approx(chunks.final_error, rel=1e-6)


def test_mag_globals_find_north_and_no_hard_iron_at_the_true_attitude(walk):
    rec, start, gt = walk
    cg = build_graph(rec, start, GraphConfig(sensors=SENSOR_SETS["all"]))
    R = rotation_from_wxyz(gt.q[np.searchsorted(gt.t, cg.kf_t)]).as_matrix()
    fit = mag_globals(cg, R, rec.mag.T_B_S[:3, :3], 20.0)
    assert fit.psi0 == pytest.approx(np.pi / 2, abs=np.radians(1.0))  # north at azimuth pi/2 (tests.synthetic)
    assert np.linalg.norm(fit.hard_iron) < 1.0
    assert not fit.heading.any()
    assert mag_globals(build_graph(rec, start, CONFIG), R, rec.mag.T_B_S[:3, :3], 20.0) is None


def test_heading_drift_rate_is_the_slope_of_the_heading_difference():
    t = np.linspace(0.0, 30.0, 301)
    solved = np.stack([rot_z(0.2 * np.sin(0.5 * s)) for s in t]) @ rotation_from_wxyz(np.array([0.5, 0.5, 0.5, 0.5])).as_matrix()
    drifted = np.stack([rot_z(0.004 * s + 3.0) for s in t]) @ solved  # wraps past pi
    assert heading_drift_rate(drifted, solved, t) == pytest.approx(0.004, abs=1e-9)
    assert heading_drift_rate(solved, solved, t) == pytest.approx(0.0, abs=1e-12)


def test_the_bias_prefix_takes_the_gyro_bias_and_its_heading_drift_out_of_the_chained_guess():
    """A gyro bias in the recording makes the IMU attitude's heading run away (as the pipeline's
    chained guess sees it); a 10-s prefix solve moves the bias guess towards the truth and cuts
    the chained guess's heading error by more than half over the 40-s walk."""
    rec = kinematic_recording(duration=40.0)
    bias_S = np.array([0.003, -0.005, 0.002])
    rec = replace(rec, imu=replace(rec.imu, gyro=rec.imu.gyro + bias_S))
    start = initial_state(rec)
    cg, _, R = graph_with_true_displacements(rec, start, ground_truth_trajectory(rec.ground_truth))
    st = recording_streams(rec, "imu", q0=start.q)
    attitude = st.R[np.clip(keyframe_samples(cg.kf_t, rec), 0, len(st) - 1)]
    plain_stats: dict = {}
    prefix_stats: dict = {}
    plain = chained_values(rec, cg, start, CONFIG, attitude, plain_stats)
    prefixed = chained_values(rec, cg, start, replace(CONFIG, bias_prefix_s=10.0), attitude, prefix_stats)
    assert plain_stats["iterations"] == 0 and prefix_stats["iterations"] > 0
    n = len(cg.kf_t)

    def heading_error(values):
        est = np.stack([values.atPose3(X(k)).rotation().matrix() for k in range(n)])
        return np.abs(np.unwrap(heading(est) - heading(R)))

    assert heading_error(plain).max() > 0.1
    assert heading_error(prefixed).max() < 0.5 * heading_error(plain).max()
    bias_B = rec.imu.T_B_S[:3, :3] @ bias_S
    assert not plain.atConstantBias(B(n - 1)).gyroscope().any()
    assert np.linalg.norm(prefixed.atConstantBias(B(n - 1)).gyroscope() - bias_B) < 0.6 * np.linalg.norm(bias_B)


def test_mag_globals_knots_find_the_heading_drift_apart_from_a_hard_iron():
    rec = kinematic_recording(duration=40.0)  # 2.5 turns of the circle
    hard_iron = np.array([12.0, -6.0, 4.0])
    rec = replace(rec, mag=replace(rec.mag, field=rec.mag.field + hard_iron))
    start = initial_state(rec)
    gt = ground_truth_trajectory(rec.ground_truth)
    cg = build_graph(rec, start, GraphConfig(sensors=SENSOR_SETS["all"]))
    R = rotation_from_wxyz(gt.q[np.searchsorted(gt.t, cg.kf_t)]).as_matrix()
    drift = 0.006 * (cg.kf_t - cg.kf_t[0])  # a gyro's heading drift: 14 deg over the recording
    drifted = rot_z(drift) @ R
    fit = mag_globals(cg, drifted, rec.mag.T_B_S[:3, :3], 20.0, knot_s=10.0)
    assert np.max(np.abs(fit.heading + drift)) < np.radians(1.0)
    assert fit.psi0 == pytest.approx(np.pi / 2, abs=np.radians(1.0))
    np.testing.assert_allclose(fit.hard_iron, hard_iron, atol=1.5)
    # without knots the drift has nowhere to go but psi0 and the hard iron
    still = mag_globals(cg, drifted, rec.mag.T_B_S[:3, :3], 20.0)
    assert np.linalg.norm(still.hard_iron - hard_iron) > 3 * np.linalg.norm(fit.hard_iron - hard_iron)


@pytest.mark.slow
def test_mag_globals_knots_follow_a_20_min_walks_drift_of_a_turn_and_a_half():
    from mario_fg.graph.attitude import attitude_at
    from mario_fg.graph.config import CLASSICAL
    from mario_fg.sim import SimConfig, simulate_recording

    rec = simulate_recording(SimConfig(duration=1200.0, seed=9892, scenario="walk"))
    view = replace(rec, ground_truth=None)
    start = initial_state(view)
    cg = build_graph(view, start, CLASSICAL)
    att = attitude_at(view, start, cg.kf_t, "imu")
    gt = ground_truth_trajectory(rec.ground_truth)
    true_R = rotation_from_wxyz(gt.q[np.clip(np.searchsorted(gt.t, cg.kf_t), 0, len(gt.t) - 1)]).as_matrix()
    drift = np.unwrap(heading(att) - heading(true_R))
    assert abs(drift[-1] - drift[0]) > 2 * np.pi  # the gyro's heading ran off by more than a turn
    fit = mag_globals(cg, att, rec.mag.T_B_S[:3, :3], CLASSICAL.hard_iron_sigma_ut, CLASSICAL.mag_heading_knot_s)
    error = fit.heading + drift - drift[0]
    # every knot within degrees of the drift (without the fold the fit settled a whole turn off from 540 s on)
    assert np.max(np.abs(error)) < np.radians(10.0)


def test_folded_knots_take_whole_turns_out_of_knot_to_knot_changes():
    drift = 0.05 * np.arange(1, 21)
    turned = drift.copy()
    turned[8:] -= 2 * np.pi  # a whole turn between knots 8 and 9
    turned[14:] += 4 * np.pi
    np.testing.assert_allclose(folded_knots(turned), drift, atol=1e-12)
    np.testing.assert_array_equal(folded_knots(drift), np.cumsum(wrap_angle(np.diff(np.r_[0.0, drift]))))
