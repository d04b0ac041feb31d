"""Barometer model: ISA static pressure (Pa) of the sensor's altitude, plus errors.

ISA troposphere (docs/simulator.md): p = P0 (1 - L h / T0)^(g0 / (R L)) with P0 = 101325 Pa,
T0 = 288.15 K, L = 0.0065 K/m, R = 287.05 J/(kg K), g0 = 9.80665 m/s^2; h is the site
elevation plus the sensor's height in W. Errors: white noise, slow weather drift (random
walk), sudden persistent steps (doors, HVAC), and a temperature-dependent offset while the
device warms up; the sensor temperature (degC) is reported with the pressure.
"""

from __future__ import annotations

import numpy as np

from mario_fg.data.recording import BaroStream
from mario_fg.sim.config import BaroConfig, SiteConfig
from mario_fg.sim.imu import sample_times
from mario_fg.sim.trajectory import DeviceTrajectory

P0_PA = 101325.0
T0_K = 288.15
LAPSE_K_PER_M = 0.0065
R_AIR = 287.05
G0 = 9.80665
_EXPONENT = G0 / (R_AIR * LAPSE_K_PER_M)


def altitude_to_pressure(h_m: np.ndarray | float) -> np.ndarray:
    """ISA static pressure (Pa) at altitude ``h_m`` (m above mean sea level)."""
    return P0_PA * (1.0 - LAPSE_K_PER_M * np.asarray(h_m, dtype=np.float64) / T0_K) ** _EXPONENT


def device_temperature(t: np.ndarray, cfg: BaroConfig) -> np.ndarray:
    """Device temperature (degC) warming from ambient by ``warmup_delta_c`` with ``warmup_tau_s``."""
    return cfg.ambient_temperature_c + cfg.warmup_delta_c * (1.0 - np.exp(-np.asarray(t) / cfg.warmup_tau_s))


def simulate_barometer(
    traj: DeviceTrajectory,
    T_B_S: np.ndarray,
    cfg: BaroConfig,
    site: SiteConfig,
    rng: np.random.Generator,
    noise_free: bool,
) -> tuple[BaroStream, dict]:
    """50 Hz pressure stream; returns the stream and the drawn steps (times s, sizes Pa)."""
    t = sample_times(traj.t1 - traj.t0, cfg.rate_hz, rng)
    p_b, R_W_B = traj.pose(t + traj.t0)
    z = p_b[:, 2] + R_W_B[:, 2, :] @ T_B_S[:3, 3]
    pressure = altitude_to_pressure(site.elevation_m + z)
    temp = device_temperature(t, cfg)
    info: dict = {"step_times_s": [], "step_sizes_pa": []}
    if not noise_free:
        dt = 1.0 / cfg.rate_hz
        drift = np.cumsum(rng.standard_normal(len(t))) * cfg.weather_drift_std_pa_per_sqrt_s * np.sqrt(dt)
        n_steps = rng.poisson(cfg.step_rate_per_min * (t[-1] - t[0]) / 60.0)
        times = np.sort(rng.uniform(t[0], t[-1], n_steps))
        sizes = rng.normal(0.0, cfg.step_std_pa, n_steps)
        steps = np.zeros(len(t))
        for ts, size in zip(times, sizes, strict=True):
            steps[t >= ts] += size
        temp_offset = cfg.temperature_coeff_pa_per_k * (temp - cfg.ambient_temperature_c)
        pressure = pressure + drift + steps + temp_offset + rng.normal(0.0, cfg.noise_std, len(t))
        temp = temp + rng.normal(0.0, 0.02, len(t))
        info = {"step_times_s": times.tolist(), "step_sizes_pa": sizes.tolist()}
    stream = BaroStream(
        name="baro0",
        t=t,
        pressure=pressure,
        temperature=temp,
        T_B_S=T_B_S.copy(),
        noise_std=None if noise_free else cfg.noise_std,
    )
    return stream, info
