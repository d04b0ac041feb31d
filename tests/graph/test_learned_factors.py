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


@pytest.fixture(scope="module")
def front_office():
    """90 s of office work (sits: quiet windows) with a -300 Pa front from 10 s to 80 s, and without."""
    from mario_fg.sim import simulate_recording
    from mario_fg.sim.config import SimConfig
    from mario_fg.sim.faults import WeatherFront

    rec = simulate_recording(SimConfig(duration=90.0, seed=2, scenario="office", faults=[WeatherFront(t_start_s=10.0, duration_s=70.0, delta_pa=-300.0)]))
    clean = simulate_recording(SimConfig(duration=90.0, seed=2, scenario="office"))
    return rec, initial_state(rec), clean


def _baro_walk_density(cg) -> np.ndarray:
    """The baro-bias random-walk density (m/sqrt(s)) of each keyframe interval."""
    return np.array([cg.graph.at(cg.baro_walk[k]).noiseModel().sigmas()[0] / np.sqrt(cg.kf_t[k + 1] - cg.kf_t[k]) for k in range(len(cg.kf_t) - 1)])


def test_a_learned_graph_takes_a_drift_the_quiet_windows_show_out_of_the_barometer(front_office):
    rec, start, clean = front_office
    config = GraphConfig(sensors=SENSOR_SETS["baro"])
    cg = build_graph(rec, start, config)
    walk = _baro_walk_density(cg)
    flags = np.isclose(walk, config.baro_drift_corrected_sigma_m) & ~np.isclose(walk, config.baro_bias_rw)
    assert cg.detections["baro_drift_intervals"] == int(flags.sum()) > 0
    t = cg.kf_t[:-1]
    assert flags[(t > 10.0) & (t < 80.0)].mean() > 0.5
    # the baro factors read the barometer with the drift removed: the altitude they hold moves far less than the front's ~25 m
    truth = np.interp(cg.kf_t, rec.ground_truth.t, rec.ground_truth.p[:, 2])
    assert np.abs(cg.baro_altitude - cg.baro_altitude[0] - (truth - truth[0])).max() < 3.0
    plain = build_graph(rec, start, config.without_protection("baro_drift"))
    assert np.abs(plain.baro_altitude - plain.baro_altitude[0] - (truth - truth[0])).max() > 15.0
    assert "baro_drift_intervals" not in plain.detections
    assert build_graph(clean, start, config).detections["baro_drift_intervals"] == 0


def test_the_drift_test_reads_the_primary_imu_and_the_barometer_only(front_office):
    rec, start, _ = front_office
    config = GraphConfig(sensors=SENSOR_SETS["all"])
    scrambled = replace(rec, mag=replace(rec.mag, field=rec.mag.field[::-1].copy()), imu2=replace(rec.imu2, gyro=-rec.imu2.gyro))
    built, blind = build_graph(rec, start, config), build_graph(scrambled, start, config)
    assert built.detections["baro_drift_intervals"] == blind.detections["baro_drift_intervals"] > 0
    np.testing.assert_array_equal(built.baro_altitude, blind.baro_altitude)
