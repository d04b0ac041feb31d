"""Each detector flags the injected fault and keeps the clean samples (simulated, seeded)."""

from __future__ import annotations

import numpy as np
import pytest

import factors
from mario_fg.graph import gating
from mario_fg.graph.builder import _keyframe_pressure, keyframe_times
from mario_fg.preprocess.time_offset import estimate_time_offset
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig
from mario_fg.sim.faults import ImuBiasJump, MagDisturbance, PressureStep, TimeOffset


def rec_with(*faults, seed=1, duration=30.0, noise_free=False):
    return simulate_recording(SimConfig(duration=duration, seed=seed, noise_free=noise_free, faults=list(faults)))


def mag_gate(rec):
    up = gating.up_in_body(rec.imu, rec.mag.t)
    return gating.mag_field_gate(rec.mag.field, rec.mag.T_B_S[:3, :3], up, 0.15, 10.0)


def test_mag_gate_rejects_the_steel_disturbance_and_keeps_the_earth_field():
    rec = rec_with(MagDisturbance(t_start_s=10.0, duration_s=6.0, field_w_ut=(30.0, -20.0, 15.0)), noise_free=True)
    gate = mag_gate(rec)
    t = rec.mag.t
    assert not gate.keep[(t >= 10.0) & (t <= 16.0)].any()
    assert gate.keep[(t < 9.0) | (t > 17.0)].all()
    clean = mag_gate(rec_with(noise_free=True))
    assert clean.keep.all()
    assert clean.ref_norm == pytest.approx(48.0, rel=0.05)
    assert clean.ref_dip_deg == pytest.approx(64.0, abs=3.0)


def test_mag_gate_with_hard_iron_and_noise():
    rec = rec_with(MagDisturbance(t_start_s=10.0, duration_s=6.0), seed=4)
    t = rec.mag.t
    gate = mag_gate(rec)
    assert not gate.keep[(t >= 10.0) & (t <= 16.0)].any()
    assert gate.keep[(t < 9.0) | (t > 17.0)].mean() > 0.85


def test_hard_iron_fit_recovers_the_offset_across_up_and_holds_the_rest_at_zero():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    R = Rotation.from_rotvec(rng.normal(size=(400, 3)) * [0.05, 0.05, 2.0]).as_matrix()
    field_w = 48.0 * np.array([np.cos(np.deg2rad(64)), 0.0, -np.sin(np.deg2rad(64))])
    up_s = np.einsum("nji,j->ni", R, [0.0, 0.0, 1.0])
    m = np.einsum("nji,j->ni", R, field_w) + [5.0, -12.0, 7.0] + rng.normal(0, 0.4, (400, 3))
    h = gating.hard_iron_fit(m, up_s)
    np.testing.assert_allclose(h[:2], [5.0, -12.0], atol=0.3)
    assert abs(h[2]) < 0.2


def baro_flags(rec):
    kf = keyframe_times(rec, 10.0)
    p = _keyframe_pressure(rec.baro, kf, 10.0)[0]
    return kf, gating.baro_step_intervals(kf, factors.isa_altitude_from_pressure(p), rec.imu, 6.0, 0.3)


@pytest.mark.parametrize("seed", [1, 2])
def test_baro_step_test_flags_a_door_step_only(seed):
    kf, flags = baro_flags(rec_with(PressureStep(t_s=15.0, step_pa=12.0), seed=seed))
    flagged = kf[:-1][flags]
    assert len(flagged) >= 1 and np.all(np.abs(flagged - 15.0) <= 0.35)
    assert not baro_flags(rec_with(seed=seed))[1].any()


@pytest.mark.parametrize("seed", [1, 2])
def test_bias_jump_test_flags_the_jump_only_and_which_sensor_jumped(seed):
    def flags(rec):
        kf = keyframe_times(rec, 10.0)
        jumps = gating.bias_jump_intervals(rec.imu, rec.imu2, kf, 6.0, 0.01, 0.16)
        return kf[:-1][jumps.gyro], kf[:-1][jumps.accel]

    for fault, gyro, accel in (
        (ImuBiasJump(t_s=15.0), True, True),
        (ImuBiasJump(t_s=15.0, accel_mps2=(0.0, 0.0, 0.0), gyro_rads=(0.0, 0.0, 0.02)), True, False),
        (ImuBiasJump(stream="imu2", t_s=15.0, accel_mps2=(0.0, 0.3, 0.0), gyro_rads=(0.0, 0.0, 0.0)), False, True),
    ):
        g, a = flags(rec_with(fault, seed=seed))
        for found, expected in ((g, gyro), (a, accel)):
            assert (len(found) >= 1) == expected
            assert np.all(np.abs(found - 15.0) <= 0.5)
    g, a = flags(rec_with(seed=seed))
    assert len(g) == len(a) == 0


def test_bias_jump_test_ignores_the_relative_scale_error_in_fast_turns():
    """Two gyros with 1 % relative scale error in a 3 s turn at 2 rad/s differ by 0.02 rad/s:
    a scale error, not a bias jump (the test fits it); a real 0.02 rad/s jump is still found."""
    from mario_fg.data.recording import ImuStream

    rng = np.random.default_rng(0)
    t = np.arange(0.0, 40.0, 0.005)
    w = np.zeros((len(t), 3))
    for t0 in (8.0, 20.0, 31.0):
        w[(t >= t0) & (t < t0 + 3.0), 2] = 2.0
    f = np.tile([0.0, 0.0, 9.81], (len(t), 1))

    def imu(gyro):
        return ImuStream(name="s", t=t, gyro=gyro + rng.normal(0, 2e-3, gyro.shape), accel=f + rng.normal(0, 0.02, f.shape))

    kf = t[::20]
    jumps = gating.bias_jump_intervals(imu(w), imu(1.01 * w), kf, 6.0, 0.01, 0.16)
    assert not jumps.any.any()
    stepped = 1.01 * w + (t >= 25.0)[:, None] * [0.02, 0.0, 0.0]
    jumps = gating.bias_jump_intervals(imu(w), imu(stepped), kf, 6.0, 0.01, 0.16)
    assert np.all(np.abs(kf[:-1][jumps.gyro] - 25.0) <= 0.15) and jumps.gyro.any() and not jumps.accel.any()


def test_gap_intervals_and_fill_gaps():
    t = np.r_[np.arange(0.0, 1.0, 0.01), np.arange(2.0, 3.0, 0.01)]
    kf = gating.fill_gaps(np.r_[np.arange(0.0, 0.95, 0.1), 2.0, 2.1], 10.0)
    np.testing.assert_allclose(kf, np.arange(0.0, 2.15, 0.1), atol=1e-9)
    gaps = gating.gap_intervals(t, kf)
    expected = (kf[:-1] < 2.0) & (kf[1:] > 0.99)
    np.testing.assert_array_equal(gaps, expected)


@pytest.mark.slow
def test_clock_alignment_needs_the_wider_search_for_tens_of_ms():
    rec = rec_with(TimeOffset(stream="imu2", offset_s=0.03), duration=20.0)
    offset = estimate_time_offset(rec.imu, rec.imu2, 0.1)
    assert offset == pytest.approx(0.03, abs=0.002)
    assert estimate_time_offset(rec.imu, rec.imu2) == 0.0


def _office_day(front_rate: float):
    """5 min alternating 20-s sits (quiet) and 20-s walks, one walk up 3 m of stairs, a later one
    down again; baro altitude = head height + a front of ``front_rate`` m/s from 50 to 230 s + noise."""
    kf = np.arange(0.0, 300.0, 0.1)
    t = kf[:-1]
    quiet = (t // 20.0) % 2 == 0
    height = np.clip(kf - 105.0, 0.0, 11.0) * 0.27 - np.clip(kf - 185.0, 0.0, 11.0) * 0.27
    front = np.clip(kf - 50.0, 0.0, 180.0) * front_rate
    baro = height + front + np.random.default_rng(1).normal(0.0, 0.04, len(kf))
    return kf, quiet, height, baro


def test_baro_drift_correction_removes_a_front_seen_while_sitting_and_keeps_the_stairs():
    kf, quiet, height, baro = _office_day(0.14)
    rate = gating.baro_drift_rate(kf, baro, quiet, 60.0, 0.05)
    t = kf[:-1]
    inside = (t > 80.0) & (t < 200.0)
    known = inside & ~np.isnan(rate)
    assert known.sum() > 300 and np.abs(rate[known] - 0.14).max() < 0.01
    drift, flags = gating.baro_drift_correction(kf, baro, quiet, 60.0, 0.05)
    assert flags[inside].all() and not flags[(t < 20.0) | (t > 260.0)].any()
    err = baro - drift - height
    assert np.abs(err - err[0]).max() < 3.5  # the raw error grows to 25 m; the rest is at the front's two ends
    assert np.ptp(err[800:2000]) < 0.3  # inside the front the rate is right
    assert np.abs((baro - drift)[1200] - (baro - drift)[1000] - 3.0) < 0.5  # the 3-m flight survives


def test_baro_drift_correction_takes_no_posture_change_or_stairs_for_a_front():
    kf, quiet, height, baro = _office_day(0.0)
    drift, flags = gating.baro_drift_correction(kf, baro, quiet, 60.0, 0.05)
    assert not flags.any() and not drift.any()
    t = kf[:-1]
    short = quiet & ((t % 40.0) < 5.0)  # only 5-s pauses, one of them sitting down (0.4 m) and one a 2-Pa step
    sit = baro - 0.4 * (kf >= 82.0) + 0.17 * (kf >= 162.0)
    assert not gating.baro_drift_correction(kf, sit, short, 60.0, 0.05)[1].any()
    assert np.isnan(gating.baro_drift_rate(kf, sit, short, 60.0, 0.05)).all()
    assert not gating.baro_drift_correction(kf, baro + 0.14 * kf, np.zeros_like(quiet), 60.0, 0.05)[1].any()  # stairs all day: no reference
    one_sit = (t >= 60.0) & (t < 70.0)
    door = baro + 0.5 * (kf >= 65.0)  # a door's pressure step in the middle of the only 10-s sit: slope 0.075 m/s unsplit
    assert not gating.baro_drift_correction(kf, door, one_sit, 60.0, 0.05)[1].any()


def test_baro_drift_rate_trusts_several_short_pauses_that_agree_not_one():
    kf, _, height, baro = _office_day(0.14)
    t = kf[:-1]
    on_stairs = ((t > 103.0) & (t < 118.0)) | ((t > 183.0) & (t < 198.0))
    pauses = ((t % 15.0) < 2.0) & ~on_stairs  # a 2-s pause every 15 s, the rest walking
    rate = gating.baro_drift_rate(kf, baro, pauses, 60.0, 0.05)
    inside = (t > 90.0) & (t < 190.0)
    assert np.all(np.abs(rate[inside] - 0.14) < 0.02)
    clean = height + np.random.default_rng(2).normal(0.0, 0.04, len(kf)) - 0.4 * (kf >= 151.0)  # sits down in one pause
    assert not gating.baro_drift_correction(kf, clean, pauses, 60.0, 0.05)[1].any()


def test_bias_jump_test_does_not_take_a_dropout_for_a_jump():
    from mario_fg.sim.faults import Dropout

    rec = rec_with(Dropout(stream="imu", t_s=15.0, duration_s=2.0))
    kf = gating.fill_gaps(keyframe_times(rec, 10.0), 10.0)
    jumps = gating.bias_jump_intervals(rec.imu, rec.imu2, kf, 6.0, 0.01, 0.16)
    assert not jumps.gyro.any() and not jumps.accel.any()
    rec = rec_with(Dropout(stream="imu", t_s=8.0, duration_s=2.0), ImuBiasJump(stream="imu", t_s=20.0, accel_mps2=(0.3, 0.0, 0.0), gyro_rads=(0.0, 0.02, 0.0)))
    kf = gating.fill_gaps(keyframe_times(rec, 10.0), 10.0)
    jumps = gating.bias_jump_intervals(rec.imu, rec.imu2, kf, 6.0, 0.01, 0.16)
    for flags in (jumps.gyro, jumps.accel):
        assert flags.any() and np.all(np.abs(kf[:-1][flags] - 20.0) <= 0.35)


def test_in_hole_marks_times_inside_a_gap_of_the_stamps_only():
    t = np.r_[np.arange(0.0, 1.0, 0.01), np.arange(1.5, 2.0, 0.01)]  # 100 Hz with a 0.5 s hole after 0.99 s
    query = np.array([0.5, 0.995, 1.2, 1.49, 1.7, 2.5, -0.1])
    assert gating.in_hole(t, query).tolist() == [False, True, True, True, False, True, True]
    slow = np.arange(0.0, 2.0, 0.05)  # a 20 Hz stream has empty 10 ms bins but no hole
    assert not gating.in_hole(slow, np.arange(0.0, 1.95, 0.01)).any()


def attributed(rec):
    kf = keyframe_times(rec, 10.0)
    jumps = gating.bias_jump_intervals(rec.imu, rec.imu2, kf, 6.0, 0.01, 0.16)
    return jumps, gating.attribute_bias_jumps(rec.imu, rec.imu2, rec.mag, kf, jumps)


@pytest.mark.parametrize("seed", [1, 2])
def test_bias_jump_goes_to_the_imu_whose_gyro_jumped(seed):
    """A 0.02 rad/s gyro jump of either IMU, on a tilt axis or about up, goes to that IMU only,
    with the accelerometer jump that came with it; the other IMU's flags stay clear (60 s: three
    10-s windows on each side of the jump)."""
    for stream, gyro, accel in (
        ("imu", (0.0, 0.02, 0.0), (0.3, 0.0, 0.0)),
        ("imu2", (0.0, 0.0, 0.02), (0.0, 0.0, 0.0)),
        ("imu2", (0.02, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ):
        jumps, (one, two) = attributed(rec_with(ImuBiasJump(stream=stream, t_s=30.0, accel_mps2=accel, gyro_rads=gyro), seed=seed, duration=60.0))
        jumped, other = (one, two) if stream == "imu" else (two, one)
        assert jumps.gyro.any()
        np.testing.assert_array_equal(jumped.gyro, jumps.gyro)
        np.testing.assert_array_equal(jumped.accel, jumps.accel)
        assert not other.any.any()


def test_bias_jump_not_told_apart_stays_on_both_imus():
    """A jump too close to the end for a window after it, and an accelerometer jump alone, widen both IMUs."""
    for fault in (
        ImuBiasJump(stream="imu2", t_s=25.0, accel_mps2=(0.0, 0.0, 0.0), gyro_rads=(0.0, 0.0, 0.02)),
        ImuBiasJump(stream="imu2", t_s=15.0, accel_mps2=(0.0, 0.3, 0.0), gyro_rads=(0.0, 0.0, 0.0)),
    ):
        jumps, (one, two) = attributed(rec_with(fault))
        assert jumps.any.any()
        for imu in (one, two):
            np.testing.assert_array_equal(imu.gyro, jumps.gyro)
            np.testing.assert_array_equal(imu.accel, jumps.accel)
