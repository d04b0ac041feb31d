"""The analytic pedestrian model: step phase, step length, stairs, walking direction, step detection
on synthetic and simulated walks, stillness, and its factors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mario_fg.data.recording import BaroStream, ImuStream
from mario_fg.estimate.strapdown import initial_state
from mario_fg.graph import pedestrian as P
from mario_fg.graph.builder import build_graph, keyframe_times
from mario_fg.graph.config import CLASSICAL, SENSOR_SETS
from mario_fg.preprocess.baro import altitude_to_pressure
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig


def test_step_phase_counts_steps_and_stays_flat_over_pauses():
    steps = np.array([0.0, 0.5, 1.0, 4.0, 4.5])
    t = np.array([0.0, 0.25, 1.0, 2.0, 3.9, 4.5])
    np.testing.assert_allclose(P.step_phase(steps, t, 1.2), [0.0, 0.5, 2.0, 2.0, 2.0, 4.0])
    np.testing.assert_allclose(P.step_frequency(steps, np.array([0.5, 10.0]), 1.2), [2.0, 0.0])


def test_only_steady_runs_of_peaks_count_as_steps():
    walk = 10.0 + 0.5 * np.arange(6)  # six steps at 2 steps/s
    isolated = np.array([1.0, 2.9, 5.8])  # a quadrotor's peaks: too far apart
    irregular = np.array([20.0, 20.3, 21.2, 21.4])  # intervals 0.3, 0.9, 0.2 s: no cadence
    short = np.array([30.0, 30.5, 31.0])  # three steps: under the run of four
    peaks = np.sort(np.r_[walk, isolated, irregular, short])
    np.testing.assert_array_equal(P.regular_steps(peaks, 1.2, 1.5, 4), walk)
    np.testing.assert_array_equal(P.regular_steps(peaks, 1.2, 1.5, 3), np.r_[walk, short])
    np.testing.assert_array_equal(P.regular_steps(peaks, 1.2, 1.5, 1), peaks)


def test_step_length_model_and_its_fit_recover_known_parameters():
    params = (0.65, 0.8)
    np.testing.assert_allclose(P.step_length(np.array([P.F_REF, 0.0]), params), [0.65, 0.0])
    assert P.step_length(np.array([2.0]), params)[0] == pytest.approx(0.65 * (2.0 / P.F_REF) ** 0.8)
    rng = np.random.default_rng(0)
    f = rng.uniform(1.5, 2.2, 400)
    steps = rng.integers(1, 3, 400).astype(float)
    dist = steps * P.step_length(f, params)
    np.testing.assert_allclose(P.fit_step_length(steps, f, dist), params, atol=1e-9)


def test_stair_fraction_ramps_between_its_two_rises():
    np.testing.assert_allclose(P.stair_fraction(np.array([0.0, 0.085, -0.2, 0.12]), (0.05, 0.12)), [0.0, 0.5, 1.0, 1.0])


def _sway_signals(delta: float, yaw0: float, cadence: float = 1.8) -> P.PedestrianSignals:
    """Signals of a walk at ``delta`` (rad) left of a head at yaw ``yaw0``, with sideways sway at the stride frequency."""
    t = np.arange(0.0, 10.0, 0.01)
    across = yaw0 + delta + 0.5 * np.pi
    sway = np.sin(np.pi * cadence * t) + 0.1 * np.sin(2 * np.pi * cadence * t)
    a_h = np.column_stack([np.cos(across) * sway, np.sin(across) * sway])
    zero = np.zeros(len(t))
    return P.PedestrianSignals(t=t, a_v=zero, f_norm=zero, w_norm=zero, yaw=np.full(len(t), yaw0), a_h=a_h, steps=np.zeros(0), measured=np.ones(len(t), dtype=bool))


@pytest.mark.parametrize("delta", [0.0, 0.5, -1.2])
def test_walking_direction_is_perpendicular_to_the_sway(delta):
    sig = _sway_signals(delta, yaw0=2.0)
    out = P.walking_direction(sig, np.array([3.0, 5.0]), np.array([4.0, 6.0]), margin_s=1.0, min_ratio=3.0)
    np.testing.assert_allclose(out, [delta, delta], atol=1e-6)


def test_walking_direction_falls_back_to_the_head_without_a_clear_sway():
    sig = _sway_signals(0.7, yaw0=0.0)
    sig.a_h = np.random.default_rng(1).normal(size=sig.a_h.shape)
    out = P.walking_direction(sig, np.array([3.0]), np.array([4.0]), margin_s=1.0, min_ratio=3.0)
    np.testing.assert_allclose(out, [0.0])


def _bouncing_imu(cadence: float, duration: float = 12.0) -> ImuStream:
    """A level, non-rotating IMU (B = S, +Y up) whose vertical specific force bounces once per step at ``cadence`` steps/s."""
    t = np.arange(0.0, duration, 0.005)
    accel = np.zeros((len(t), 3))
    accel[:, 1] = P.GRAVITY + 2.0 * np.cos(2 * np.pi * cadence * t)
    return ImuStream(name="imu", t=t, gyro=np.zeros((len(t), 3)), accel=accel)


def test_a_known_cadence_gives_the_known_step_count_and_length():
    imu = _bouncing_imu(2.0)
    kf = np.arange(0.0, 12.0, 0.1)
    win = P.pedestrian_windows(imu, kf, CLASSICAL)
    inner = slice(2, -2)
    np.testing.assert_allclose(win.steps[inner], 2.0, atol=1e-6)
    np.testing.assert_allclose(win.frequency[inner], 2.0, atol=1e-6)
    expected = 2.0 * P.step_length(np.array([2.0]), CLASSICAL.ped_step_length)[0]
    np.testing.assert_allclose(win.forward_m[inner], expected, rtol=1e-6)
    assert not win.still.any() and not win.stairs.any()


def test_the_barometer_turns_a_climb_into_one_tread_per_step():
    imu = _bouncing_imu(1.6)
    kf = np.arange(0.0, 12.0, 0.1)
    tb = np.arange(0.0, 12.0, 0.02)
    baro = BaroStream(name="baro", t=tb, pressure=altitude_to_pressure(100.0 + 0.16 * 1.6 * tb))
    win = P.pedestrian_windows(imu, kf, CLASSICAL, baro)
    inner = slice(2, -2)
    np.testing.assert_allclose(win.stairs[inner], 1.0)
    np.testing.assert_allclose(win.forward_m[inner], win.steps[inner] * CLASSICAL.ped_stair_tread_m, rtol=1e-6)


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
    assert np.all(win.steps[walking] >= 1.0) and not win.still[walking].any() and not win.quiet[walking].any()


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
    assert np.all(win.quiet[win.still]) and np.all(moved[win.quiet] < 0.3)


def test_the_classical_graph_gets_the_factors_only_when_asked(walk):
    start = initial_state(walk)
    on = build_graph(walk, start, replace(CLASSICAL, sensors=SENSOR_SETS["base"]))
    off = build_graph(walk, start, replace(CLASSICAL, sensors=SENSOR_SETS["base"], pedestrian=False))
    assert on.detections["pedestrian_step_windows"] >= 20
    assert "pedestrian_step_windows" not in off.detections
    assert on.graph.size() > off.graph.size()


def test_windows_over_an_imu_dropout_are_neither_still_nor_walking():
    from mario_fg.graph import gating
    from mario_fg.graph.builder import keyframe_times
    from mario_fg.graph.config import CLASSICAL
    from mario_fg.sim import simulate_recording
    from mario_fg.sim.config import SimConfig
    from mario_fg.sim.faults import Dropout

    rec = simulate_recording(SimConfig(duration=20.0, seed=4, scenario="walk", faults=[Dropout(stream="imu", t_s=8.0, duration_s=3.0)]))
    kf = gating.fill_gaps(keyframe_times(rec, 10.0), 10.0)
    win = P.pedestrian_windows(rec.imu, kf, CLASSICAL)
    t0 = kf[[i for i, _ in win.pairs]]
    over = (t0 > 7.9) & (t0 < 10.5)  # walking there on the clean recording (the walk ends at ~10 s)
    assert over.sum() == 3 and not win.still[over].any() and np.all(win.steps[over] == 0.0)
    assert (win.steps[(t0 > 2.9) & (t0 < 7.5)] >= 1.0).all()
