"""Learned factors of every backbone in the graph, and the calibration math."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from synthetic import kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import initial_state, strapdown
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph.builder import build_graph
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.learned import (
    Calibration,
    LearnedMeasurements,
    add_learned_factors,
    add_measurements,
    coverage,
    fit_calibration,
    keyframe_samples,
    learned_measurements,
    load_calibration,
    nees,
    network_streams,
    protect_baro_drift,
    vertical_reference,
    without_vertical,
)
from mario_fg.graph.smoother import solve_graph
from mario_fg.sim import default_recording

CONFIG = GraphConfig(sensors=SENSOR_SETS["base"])


@pytest.fixture(scope="module")
def short():
    rec = default_recording(duration=7.0, seed=1)
    start = initial_state(rec)
    return rec, start, network_streams(rec, start), ground_truth_trajectory(rec.ground_truth)


@pytest.mark.parametrize(("backbone", "kind"), [("tlio", "displacement"), ("eqnio", "displacement"), ("ronin", "heading_velocity"), ("airio", "body_velocity")])
def test_each_backbone_adds_its_factors_and_the_graph_solves(short, backbone, kind):
    rec, start, st, gt = short
    cg = build_graph(rec, start, CONFIG)
    meas = learned_measurements(st, keyframe_samples(cg.kf_t, rec), f"{backbone}-base", CONFIG.keyframe_hz)
    assert meas.kind == kind
    # every keyframe whose window lies on the 200 Hz grid (displacements and RoNIN start after 1 s)
    assert len(cg.kf_t) - (12 if backbone != "airio" else 2) <= len(meas.pairs) <= len(cg.kf_t)
    assert np.all(np.linalg.eigvalsh(meas.cov) > 0)
    before = cg.graph.size()
    n = add_learned_factors(cg, rec, start, f"{backbone}-base", CONFIG.keyframe_hz, st)
    assert cg.graph.size() - before == n == len(meas.pairs)
    fused = evaluate_trajectories(solve_graph(rec, cg, start, CONFIG).trajectory, gt).metrics
    assert fused["ate"] < 0.3 * evaluate_trajectories(strapdown(rec), gt).metrics["ate"]
    assert fused["ate"] < 2.0


@pytest.fixture(scope="module")
def exact():
    rec = kinematic_recording(duration=6.0, seed=0, noise=False)
    start = initial_state(rec)
    return rec, start, network_streams(rec, start), ground_truth_trajectory(rec.ground_truth)


@pytest.mark.parametrize("backbone", ["tlio", "ronin", "airio"])
def test_exact_measurements_recover_the_truth(exact, backbone):
    """Noise-free IMU (no heading drift): exact learned measurements pin the trajectory."""
    rec, start, st, gt = exact
    cg = build_graph(rec, start, CONFIG)
    meas = learned_measurements(st, keyframe_samples(cg.kf_t, rec), f"{backbone}-base", CONFIG.keyframe_hz)
    exact = replace(meas, mean=meas.truth, cov=np.tile(1e-4 * np.eye(3), (len(meas.pairs), 1, 1)))
    add_measurements(cg, exact)
    fused = evaluate_trajectories(solve_graph(rec, cg, start, CONFIG).trajectory, gt).metrics
    assert fused["ate"] < 0.02


def test_calibration_recovers_a_known_scale_and_correlation_time():
    rng = np.random.default_rng(0)
    scale, rho, T = 4.0, 0.8, 4000
    errors, covs = [], []
    for _ in range(3):
        sig = rng.uniform(0.05, 0.3, (T, 3))
        white = np.zeros((T, 3))
        white[0] = rng.standard_normal(3)
        for t in range(1, T):
            white[t] = rho * white[t - 1] + np.sqrt(1 - rho**2) * rng.standard_normal(3)
        errors.append(white * sig * np.sqrt(scale))
        covs.append(sig[:, :, None] ** 2 * np.eye(3))
    cal = fit_calibration(errors, covs, keyframe_hz=10.0, max_lag=50)
    assert cal.nees_scale == pytest.approx(scale, rel=0.1)
    assert cal.correlation_s * 10.0 == pytest.approx((1 + rho) / (1 - rho), rel=0.2)
    n = np.concatenate([nees(e, c * cal.nees_scale) for e, c in zip(errors, covs)])
    cov = coverage(n, 3)
    assert cov["1sigma"] == pytest.approx(0.683, abs=0.03) and cov["3sigma"] == pytest.approx(0.997, abs=0.01)
    assert cal.variance_scale(10.0) == pytest.approx(cal.nees_scale * cal.correlation_s * 10.0)


def test_calibration_file_is_read_and_missing_entries_fall_back_with_a_warning(tmp_path):
    f = tmp_path / "calibration.json"
    f.write_text(json.dumps({"models": {"tlio-base": {"nees_scale": 2.0, "correlation_s": 0.5}}}))
    assert load_calibration("tlio-base", f).variance_scale(10.0) == pytest.approx(10.0)
    with pytest.warns(UserWarning, match="no entry for 'ronin-base'"):
        assert load_calibration("ronin-base", f) == Calibration()


def test_posenet_is_not_a_backbone(short):
    rec, start, st, _ = short
    with pytest.raises(InputError, match="learned factors need one of tlio"):
        learned_measurements(st, np.array([400]), "posenet", 10.0)


def test_without_vertical_keeps_the_horizontal_information_and_drops_the_vertical():
    """Sigma + s^2 u u^T: no information along u; along directions orthogonal to u the
    information is that of the measurement with u marginalised out (here: the xy block)."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    cov = A @ A.T + 0.1 * np.eye(3)
    out = without_vertical(cov[None], np.array([[0.0, 0.0, 2.0]]))[0]
    info = np.linalg.inv(out)
    np.testing.assert_allclose(info[2], 0.0, atol=1e-4 * np.abs(info).max())
    np.testing.assert_allclose(info[:2, :2], np.linalg.inv(cov[:2, :2]), rtol=1e-4)
    tilted = np.array([0.0, np.sin(0.3), np.cos(0.3)])
    out = without_vertical(cov[None], tilted[None])[0]
    assert abs(tilted @ np.linalg.inv(out) @ tilted) < 1e-3


def test_the_graph_with_a_barometer_leaves_the_learned_vertical_to_it(short):
    rec, start, st, _ = short
    with_baro = build_graph(rec, start, replace(CONFIG, sensors=SENSOR_SETS["baro"]))
    kept = build_graph(rec, start, replace(CONFIG, sensors=SENSOR_SETS["baro"], learned_vertical_with_baro=True))
    assert not with_baro.learned_vertical and kept.learned_vertical and build_graph(rec, start, CONFIG).learned_vertical


def test_vertical_reference_averages_overlapping_displacements_and_integrates_velocities():
    kf = np.arange(6) * 0.5
    up = np.tile([0.0, 0.0, 1.0], (3, 1))
    disp = LearnedMeasurements("displacement", [(0, 2), (1, 3), (3, 5)], np.array([[0, 0, 1.0], [0, 0, 2.0], [0, 0, -1.0]]), np.zeros((3, 3, 3)), np.zeros((3, 3)))
    z, measured = vertical_reference(disp, up, kf)
    # rates: (0,2) 1 m/s, (1,3) 2 m/s, (3,5) -1 m/s; interval 1 is the mean of the first two
    assert np.allclose(np.diff(z) / 0.5, [1.0, 1.5, 2.0, -1.0, -1.0])
    assert measured.all()
    vel = LearnedMeasurements("body_velocity", [(2, 2), (3, 3)], np.array([[0.0, 0.0, 0.4], [0.3, 0.0, 0.0]]), np.zeros((2, 3, 3)), np.zeros((2, 3)))
    up_body = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # the world vertical in each body frame
    z, measured = vertical_reference(vel, up_body, kf)
    assert np.allclose(z, [0.0, 0.0, 0.2, 0.35, 0.35, 0.35]) and measured.tolist() == [False, True, True, False, False]


def test_baro_drift_protection_frees_the_baro_bias_and_keeps_the_learned_vertical_where_the_baro_drifts():
    from mario_fg.sim.config import SimConfig
    from mario_fg.sim import simulate_recording
    from mario_fg.sim.faults import WeatherFront

    rec = simulate_recording(SimConfig(duration=40.0, seed=3, scenario="walk", faults=[WeatherFront(t_start_s=15.0, duration_s=15.0, delta_pa=-150.0)]))
    config = GraphConfig(sensors=SENSOR_SETS["baro"], baro_drift_window_s=5.0)
    cg = build_graph(rec, initial_state(rec), config)
    n = len(cg.kf_t)
    pairs = [(k, k + 10) for k in range(n - 10)]
    flat = LearnedMeasurements("displacement", pairs, np.zeros((len(pairs), 3)), np.tile(np.eye(3), (len(pairs), 1, 1)), np.zeros((len(pairs), 3)))
    keep = protect_baro_drift(cg, flat, np.tile([0.0, 0.0, 1.0], (len(pairs), 1)))
    t = cg.kf_t[:-1]
    sigma = np.array([cg.graph.at(cg.baro_walk[k]).noiseModel().sigmas()[0] / np.sqrt(cg.kf_t[k + 1] - cg.kf_t[k]) for k in range(n - 1)])
    assert np.allclose(sigma[(t > 17.0) & (t < 28.0)], config.baro_drift_sigma_m)
    assert np.allclose(sigma[(t < 9.0) | (t > 36.0)], config.baro_bias_rw)
    assert cg.detections["baro_drift_intervals"] == int((sigma > config.baro_bias_rw).sum())
    first = np.array([i for i, _ in pairs])
    assert keep[(cg.kf_t[first] > 17.0) & (cg.kf_t[first] < 26.0)].all() and not keep[cg.kf_t[first] < 8.0].any()
    off = build_graph(rec, initial_state(rec), config.without_protection("baro_drift"))
    assert not protect_baro_drift(off, flat, np.tile([0.0, 0.0, 1.0], (len(pairs), 1))).any() and "baro_drift_intervals" not in off.detections
