"""Each fault injector changes exactly its stream, by the stated amount."""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.errors import InputError
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig
from mario_fg.sim.faults import (
    Dropout,
    ImuBiasJump,
    MagDisturbance,
    PressureStep,
    TimeOffset,
    WeatherFront,
    fault_from_dict,
    fault_to_dict,
    parse_fault,
    window_weight,
)

DURATION = 12.0


@pytest.fixture(scope="module")
def clean():
    return simulate_recording(SimConfig(duration=DURATION, seed=3))


def faulty(*faults):
    return simulate_recording(SimConfig(duration=DURATION, seed=3, faults=list(faults)))


def unchanged(a, b, roles):
    for role in roles:
        sa, sb = a.streams()[role], b.streams()[role]
        np.testing.assert_array_equal(sa.t, sb.t)
        for name in ("gyro", "accel", "field", "pressure"):
            if hasattr(sa, name):
                np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))


def test_pressure_step_adds_the_step_in_pa_from_its_time(clean):
    rec = faulty(PressureStep(t_s=5.0, step_pa=12.0))
    d = rec.baro.pressure - clean.baro.pressure
    np.testing.assert_allclose(d[rec.baro.t >= 5.0], 12.0, atol=1e-9)
    np.testing.assert_allclose(d[rec.baro.t < 5.0], 0.0, atol=1e-9)
    unchanged(rec, clean, ("imu", "imu2", "mag"))


def test_weather_front_is_a_linear_ramp(clean):
    rec = faulty(WeatherFront(t_start_s=2.0, duration_s=8.0, delta_pa=-200.0))
    d = rec.baro.pressure - clean.baro.pressure
    t = rec.baro.t
    expected = -200.0 * np.clip((t - 2.0) / 8.0, 0.0, 1.0)
    np.testing.assert_allclose(d, expected, atol=1e-9)
    assert d[t >= 10.0].min() == pytest.approx(-200.0)
    unchanged(rec, clean, ("imu", "imu2", "mag"))


def test_mag_disturbance_adds_the_world_field_in_its_window(clean):
    fault = MagDisturbance(t_start_s=4.0, duration_s=3.0, field_w_ut=(30.0, -40.0, 0.0), ramp_s=1.0)
    rec = faulty(fault)
    extra = np.linalg.norm(rec.mag.field - clean.mag.field, axis=1)
    t = rec.mag.t
    np.testing.assert_allclose(extra[(t >= 4.0) & (t <= 7.0)], 50.0, rtol=1e-9)
    np.testing.assert_allclose(extra[(t < 3.0) | (t > 8.0)], 0.0, atol=1e-9)
    edge = (t > 3.0) & (t < 4.0)
    assert np.all((extra[edge] > 0) & (extra[edge] < 50.0))
    unchanged(rec, clean, ("imu", "imu2", "baro"))


def test_window_weight_is_one_inside_zero_outside_and_smooth():
    t = np.array([0.0, 1.0, 1.5, 2.0, 5.0, 5.5, 6.0, 8.0])
    w = window_weight(t, 2.0, 3.0, 1.0)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.5, 1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-12)


def test_imu_bias_jump_shifts_one_imu_from_its_time(clean):
    rec = faulty(ImuBiasJump(stream="imu2", t_s=6.0, accel_mps2=(0.3, 0.0, -0.1), gyro_rads=(0.0, 0.02, 0.0)))
    after = rec.imu2.t >= 6.0
    np.testing.assert_allclose((rec.imu2.accel - clean.imu2.accel)[after], np.tile([0.3, 0.0, -0.1], (after.sum(), 1)), atol=1e-12)
    np.testing.assert_allclose((rec.imu2.gyro - clean.imu2.gyro)[after], np.tile([0.0, 0.02, 0.0], (after.sum(), 1)), atol=1e-12)
    np.testing.assert_array_equal(rec.imu2.accel[~after], clean.imu2.accel[~after])
    unchanged(rec, clean, ("imu", "mag", "baro"))


@pytest.mark.parametrize("role", ["imu", "imu2", "mag", "baro"])
def test_dropout_removes_the_samples_of_its_window(clean, role):
    rec = faulty(Dropout(stream=role, t_s=4.0, duration_s=2.5))
    before, after = clean.streams()[role], rec.streams()[role]
    inside = (before.t >= 4.0) & (before.t < 6.5)
    np.testing.assert_array_equal(after.t, before.t[~inside])
    assert inside.sum() == pytest.approx(2.5 * before.rate_hz, abs=2)
    gap = np.diff(after.t).max()
    assert 2.5 <= gap <= 2.5 + 2.5 / before.rate_hz
    unchanged(rec, clean, [r for r in ("imu", "imu2", "mag", "baro") if r != role])


def test_time_offset_delays_the_stamps_only(clean):
    rec = faulty(TimeOffset(stream="baro", offset_s=0.05))
    n = len(rec.baro.t)
    np.testing.assert_allclose(rec.baro.t, clean.baro.t[:n] + 0.05, atol=1e-12)
    np.testing.assert_array_equal(rec.baro.pressure, clean.baro.pressure[:n])
    assert rec.baro.t[-1] <= clean.baro.t[-1]
    unchanged(rec, clean, ("imu", "imu2", "mag"))


def test_faults_serialise_and_parse():
    cfg = SimConfig(faults=[ImuBiasJump(), Dropout(stream="baro")])
    d = cfg.to_dict()["faults"]
    assert [f["kind"] for f in d] == ["imu-bias-jump", "dropout"]
    assert fault_from_dict(fault_to_dict(ImuBiasJump())) == ImuBiasJump()
    assert parse_fault("imu-bias-jump:stream=imu2,accel_mps2=0.1/0/0,t_s=3") == ImuBiasJump(stream="imu2", t_s=3.0, accel_mps2=(0.1, 0.0, 0.0))
    for bad in ("nope", "dropout:stream=gps", "dropout:t_s=x", "dropout:len=3", "mag-steel:field_w_ut=1/2"):
        with pytest.raises(InputError):
            parse_fault(bad)


def test_cli_fault_option(tmp_path, capsys):
    from mario_fg.data.h5format import load_recording

    out = tmp_path / "rec.h5"
    assert main(["simulate", "--duration", "4", "--fault", "pressure-step:t_s=1,step_pa=20", "--out", str(out)]) == 0
    rec = load_recording(out)
    assert rec.metadata["sim_config"]["faults"][0]["step_pa"] == 20.0
    assert main(["simulate", "--duration", "4", "--fault", "bogus", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown fault 'bogus'" in err[0]
