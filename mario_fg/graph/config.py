"""Configuration of the classical factor graph (dataclasses with working defaults)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mario_fg.data.recording import ImuNoise

SENSOR_SETS: dict[str, frozenset[str]] = {
    "base": frozenset(),
    "sec-imu": frozenset({"imu2"}),
    "baro": frozenset({"baro"}),
    "mag": frozenset({"mag"}),
    "all": frozenset({"imu2", "baro", "mag"}),
}
"""The paper's sensor columns for the analytic factors (the primary IMU is always used)."""

DEFAULT_IMU_NOISE = ImuNoise(
    gyro_noise_density=3e-4,
    accel_noise_density=2e-3,
    gyro_bias_random_walk=2e-5,
    accel_bias_random_walk=3e-4,
)
"""Used when a recording carries no noise spec: BMI055/BMI088-class figures, inflated ~2x."""


@dataclass
class GraphConfig:
    """What the classical graph contains and how much it trusts each sensor.

    Units: Hz, s, m, m/s, rad, rad/s, m/s^2. ``imu_noise_scale`` inflates the datasheet noise
    densities for what the model leaves out: a 0.4 % scale-factor error at 1 rad/s is 4e-3
    rad/s, i.e. about 10x the white-noise density integrated over a 0.1 s keyframe interval.
    ``align_imu2_clock`` estimates the second IMU's clock offset from the gyros first
    (``preprocess.time_offset``): a few ms of offset makes two stiff IMU factors disagree.
    ``zupt`` is off by default: a worn head is rarely still, and zero-velocity factors on head
    sway (seen at 0.02-0.2 m/s in simulated standing) let the accelerometer bias absorb the
    conflict and made the estimate worse; the gait cues of the pose prior replace it.
    ``max_iterations`` / ``rel_tol`` bound each Levenberg-Marquardt solve (``graph.solver``):
    on IMU graphs the error falls by > 90 % in the first few iterations, then crawls (< 0.5 %
    per iteration) along poorly observable directions, so the default stops at 0.1 %.
    """

    keyframe_hz: float = 10.0
    sensors: frozenset[str] = field(default_factory=lambda: SENSOR_SETS["all"])
    imu_noise_scale: float = 5.0
    imu2_noise_scale: float = 5.0
    align_imu2_clock: bool = True
    integration_sigma: float = 1e-3
    initial_pose_sigma: tuple[float, float] = (1e-3, 1e-3)
    initial_velocity_sigma: float = 1e-2
    initial_accel_bias_sigma: float = 0.1
    initial_gyro_bias_sigma: float = 0.01
    baro_sigma_m: float = 0.3
    baro_bias_rw: float = 0.05
    baro_bias_initial_sigma: float = 5.0
    mag_sigma_rad: float = 0.15
    mag_robust: str = "cauchy"
    mag_max_norm_dev_frac: float = 0.5
    hard_iron_sigma_ut: float = 20.0
    zupt: bool = False
    zupt_window_s: float = 0.5
    zupt_gyro_std_max: float = 0.02
    zupt_accel_std_max: float = 0.1
    zupt_sigma: float = 0.05
    chunk_s: float = 5.0
    max_iterations: int = 30
    rel_tol: float = 1e-3
