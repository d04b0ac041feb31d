"""Property tests of :func:`mario_fg.data.resample.resample`: grid, constants, band-limited signals."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mario_fg.data.recording import BaroStream, ImuStream, Recording
from mario_fg.data.resample import resample

SETTINGS = settings(max_examples=20, derandomize=True, database=None, deadline=None)


def _times(rng: np.random.Generator, rate: float, duration: float, jitter: float) -> np.ndarray:
    n = int(duration * rate)
    return np.arange(n) / rate + rng.uniform(-jitter, jitter, n) / rate


def _recording(imu_rate: float, duration: float, seed: int, gyro, accel, pressure=None) -> Recording:
    rng = np.random.default_rng(seed)
    t = _times(rng, imu_rate, duration, 0.03)  # 3 % timestamp jitter, as on the real Aria IMU
    rec = Recording(imu=ImuStream("imu", t, gyro(t), accel(t)))
    if pressure is not None:
        tb = _times(rng, 50.0, duration, 0.2)
        rec.baro = BaroStream("baro", tb, pressure(tb))
    return rec


rates = st.sampled_from([100.0, 200.0, 400.0, 800.0, 1000.0])


@SETTINGS
@given(imu_rate=rates, out_rate=st.sampled_from([50.0, 100.0, 200.0]), duration=st.floats(1.0, 6.0), seed=st.integers(0, 10**6))
def test_grid_is_uniform_monotonic_and_inside_every_stream(imu_rate, out_rate, duration, seed):
    rec = _recording(imu_rate, duration, seed, lambda t: np.zeros((len(t), 3)), lambda t: np.tile([0, 9.81, 0], (len(t), 1)), lambda t: 1e5 + 0 * t)
    out = resample(rec, out_rate)
    dt = np.diff(out.t)
    np.testing.assert_allclose(dt, 1.0 / out_rate, rtol=0, atol=1e-9)
    assert out.t[0] >= max(rec.imu.t[0], rec.baro.t[0]) and out.t[-1] <= min(rec.imu.t[-1], rec.baro.t[-1]) + 1e-12
    assert out.rate_hz == out_rate and len(out.imu.gyro) == len(out.t) == len(out.pressure)


@SETTINGS
@given(
    imu_rate=rates,
    gyro=st.tuples(*[st.floats(-5, 5)] * 3),
    accel=st.tuples(*[st.floats(-20, 20)] * 3),
    pressure=st.floats(50_000, 110_000),
    seed=st.integers(0, 10**6),
)
def test_constant_signals_are_preserved(imu_rate, gyro, accel, pressure, seed):
    rec = _recording(imu_rate, 2.0, seed, lambda t: np.tile(gyro, (len(t), 1)), lambda t: np.tile(accel, (len(t), 1)), lambda t: pressure + 0 * t)
    out = resample(rec, 200.0, frame="sensor")
    np.testing.assert_allclose(out.imu.gyro, np.tile(gyro, (len(out.t), 1)), atol=1e-12)
    np.testing.assert_allclose(out.imu.accel, np.tile(accel, (len(out.t), 1)), atol=1e-12)
    np.testing.assert_allclose(out.pressure, pressure, rtol=1e-15)


@SETTINGS
@given(imu_rate=st.sampled_from([400.0, 800.0, 1000.0]), freq=st.floats(0.1, 10.0), phase=st.floats(0, 2 * np.pi), seed=st.integers(0, 10**6))
def test_band_limited_signals_are_preserved(imu_rate, freq, phase, seed):
    """A sinusoid at up to 1/20 of the 200 Hz output rate comes through within 1 % of its amplitude
    (linear interpolation and the anti-alias box filter both attenuate it by well under that)."""

    def wave(t):
        s = np.sin(2 * np.pi * freq * t + phase)
        return np.column_stack([s, 2 * s, -3 * s])

    rec = _recording(imu_rate, 3.0, seed, wave, lambda t: wave(t) + [0, 9.81, 0])
    out = resample(rec, 200.0, frame="sensor")
    inner = (out.t > out.t[0] + 0.05) & (out.t < out.t[-1] - 0.05)  # away from the filter's edge padding
    amplitude = np.array([1.0, 2.0, 3.0])
    expected = wave(out.t[inner])
    assert np.max(np.abs(out.imu.gyro[inner] - expected) / amplitude) < 0.01
    assert np.max(np.abs(out.imu.accel[inner] - [0, 9.81, 0] - expected) / amplitude) < 0.01
