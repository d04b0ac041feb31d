"""IMU measurement model: exact rigid-body specific force and rate at the sensor, plus errors.

For a sensor S at lever arm r = t_B_S (m, in B) on the moving body:

    a_S   = a_B + R_W_B (alpha_B x r + omega_B x (omega_B x r))      (W, m/s^2)
    f_S   = R_W_S^T (a_S - g_W)                                      (S, m/s^2; +9.81 up at rest)
    w_S   = R_B_S^T omega_B                                          (S, rad/s)

Measured = saturate(M (true) + turn-on bias + bias random walk + white noise), with M =
I + scale error + misalignment. A sample of the motion at time ``t`` is stamped
``t + time_offset`` (the sensor clock leads the motion by ``time_offset`` s), plus a small
timestamp jitter (noise on the stamps, not on the sampling instants).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mario_fg.data.recording import ImuNoise, ImuStream
from mario_fg.geometry import GRAVITY_W
from mario_fg.sim.config import ImuConfig
from mario_fg.sim.trajectory import DeviceTrajectory, Kinematics, rotate, rotate_inverse


@dataclass
class ImuErrors:
    """Drawn error parameters of one IMU (SI units; matrices act on 3-vectors in S)."""

    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    gyro_matrix: np.ndarray
    accel_matrix: np.ndarray
    time_offset: float

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}


def draw_errors(cfg: ImuConfig, rng: np.random.Generator, noise_free: bool) -> ImuErrors:
    """Turn-on biases, scale/misalignment matrices and time offset for one IMU."""
    if noise_free:
        return ImuErrors(np.zeros(3), np.zeros(3), np.eye(3), np.eye(3), 0.0)

    def matrix() -> np.ndarray:
        m = np.eye(3) + np.diag(rng.normal(0.0, cfg.scale_error_std, 3))
        off = rng.normal(0.0, cfg.misalignment_std, (3, 3))
        np.fill_diagonal(off, 0.0)
        return m + off

    return ImuErrors(
        gyro_bias=rng.normal(0.0, cfg.gyro_turn_on_bias_std, 3),
        accel_bias=rng.normal(0.0, cfg.accel_turn_on_bias_std, 3),
        gyro_matrix=matrix(),
        accel_matrix=matrix(),
        time_offset=float(rng.normal(0.0, cfg.time_offset_std)),
    )


def sample_times(duration: float, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    """Sample times (s) in [0, duration]: a random start phase, then 1/rate steps."""
    dt = 1.0 / rate_hz
    t = rng.uniform(0.0, dt) + np.arange(int(np.floor(duration * rate_hz)) + 1) * dt
    return t[t <= duration]


def ideal_imu(kin: Kinematics, T_B_S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free gyro (N,3) rad/s and specific force (N,3) m/s^2 in S from body kinematics."""
    R_B_S = T_B_S[:3, :3]
    r = T_B_S[:3, 3]
    w, al = kin.omega, kin.alpha
    # alpha x r + omega x (omega x r) = alpha x r + omega (omega . r) - r |omega|^2
    alpha_x_r = np.column_stack(
        [al[:, 1] * r[2] - al[:, 2] * r[1], al[:, 2] * r[0] - al[:, 0] * r[2], al[:, 0] * r[1] - al[:, 1] * r[0]]
    )
    lever = alpha_x_r + w * (w @ r)[:, None] - np.outer(np.einsum("ni,ni->n", w, w), r)
    a_s_w = kin.a + rotate(kin.R, lever)
    a_s_w -= GRAVITY_W
    f_b = rotate_inverse(kin.R, a_s_w)
    return w @ R_B_S, f_b @ R_B_S


def _random_walk(n: int, dt: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    steps = rng.standard_normal((n, 3)) * (sigma * np.sqrt(dt))
    steps[0] = 0.0
    return np.cumsum(steps, axis=0)


def simulate_imu(
    traj: DeviceTrajectory,
    name: str,
    T_B_S: np.ndarray,
    cfg: ImuConfig,
    rng: np.random.Generator,
    noise_free: bool,
    temperature: np.ndarray | None = None,
) -> tuple[ImuStream, ImuErrors]:
    """One IMU stream over the trajectory's span, in its sensor frame S."""
    err = draw_errors(cfg, rng, noise_free)
    span = traj.t1 - traj.t0
    t_sample = sample_times(span, cfg.rate_hz, rng)
    t = t_sample
    if not noise_free and cfg.clock_jitter_s > 0:
        dt = 1.0 / cfg.rate_hz
        t = t_sample + np.clip(rng.normal(0.0, cfg.clock_jitter_s, len(t)), -0.2 * dt, 0.2 * dt)
    t_motion = np.clip(t_sample - err.time_offset, 0.0, span) + traj.t0
    gyro, accel = ideal_imu(traj.evaluate(t_motion), T_B_S)
    noise = None
    if not noise_free:
        dt = 1.0 / cfg.rate_hz
        n = len(t)
        gyro = gyro @ err.gyro_matrix.T
        gyro += err.gyro_bias
        gyro += _random_walk(n, dt, cfg.gyro_bias_random_walk, rng)
        gyro += rng.standard_normal((n, 3)) * (cfg.gyro_noise_density / np.sqrt(dt))
        accel = accel @ err.accel_matrix.T
        accel += err.accel_bias
        accel += _random_walk(n, dt, cfg.accel_bias_random_walk, rng)
        accel += rng.standard_normal((n, 3)) * (cfg.accel_noise_density / np.sqrt(dt))
        np.clip(gyro, -cfg.gyro_range, cfg.gyro_range, out=gyro)
        np.clip(accel, -cfg.accel_range, cfg.accel_range, out=accel)
        noise = ImuNoise(
            cfg.gyro_noise_density, cfg.accel_noise_density, cfg.gyro_bias_random_walk, cfg.accel_bias_random_walk
        )
    temp = None if temperature is None else np.interp(t, np.linspace(0.0, span, len(temperature)), temperature)
    return ImuStream(name=name, t=t, gyro=gyro, accel=accel, T_B_S=T_B_S.copy(), noise=noise, temperature=temp), err
