"""Simulator configuration: dataclasses whose defaults give a realistic Aria-like recording.

Noise magnitudes and their sources:

* IMU white noise: Bosch BMI270-class datasheet (gyro output noise 0.008 deg/s/sqrt(Hz)
  = 1.4e-4 rad/s/sqrt(Hz); accel noise density 160 ug/sqrt(Hz) = 1.6e-3 m/s^2/sqrt(Hz)).
  The left temple IMU is given a slightly noisier figure (another part of the same class).
* Turn-on bias: magnitudes of the per-axis biases in the real Aria online calibration
  (``gen1_mps_sample/online_calibration.jsonl``): gyro 0.001-0.007 rad/s, accel 0.01-0.25
  m/s^2, hence per-axis standard deviations 0.004 rad/s and 0.1 m/s^2.
* Bias random walk: typical consumer-MEMS values used by Kalibr/TLIO-style configs
  (gyro 2e-5 rad/s^2/sqrt(Hz), accel 4e-4 m/s^3/sqrt(Hz)); consistent with the online
  calibration's bias estimates moving by ~2e-4 rad/s and ~5e-3 m/s^2 over 12 s.
* Scale factor error 0.4 % and misalignment 0.2 %: BMI270 datasheet sensitivity tolerance.
* Saturation: BMI270 ranges +-2000 deg/s and +-16 g.
* Time offsets: the online calibration's TimeOffsetSec_Device_{Gyro,Accel} are 0.4-4 ms.
  Timestamp jitter: 29 us on imu-right and ~0 on imu-left, measured on the real Gen1 sample
  (``results/aria_sensor_check.md``).
* Magnetometer: BMM150-class noise 0.3-0.6 uT RMS; hard iron of a few to tens of uT and
  soft iron of a few percent are typical for a magnetometer next to electronics.
* Barometer: BMP390-class RMS noise about 1 Pa at moderate oversampling, relative accuracy
  +-3 Pa, temperature coefficient of offset up to +-0.6 Pa/K (0.3 Pa/K used). Weather:
  synoptic pressure changes of ~1 hPa per hour or less (0.1 Pa/sqrt(s) random walk);
  door and HVAC steps of a few Pa.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from mario_fg.sim.faults import Fault, fault_to_dict

SCENARIOS: tuple[str, ...] = ("walk", "stairs", "office", "mixed")


@dataclass
class ImuConfig:
    """One IMU: rate (Hz), noise densities, bias model, scale/misalignment, saturation, time offset."""

    rate_hz: float = 1000.0
    gyro_noise_density: float = 1.4e-4
    accel_noise_density: float = 1.6e-3
    gyro_bias_random_walk: float = 2e-5
    accel_bias_random_walk: float = 4e-4
    gyro_turn_on_bias_std: float = 0.004
    accel_turn_on_bias_std: float = 0.1
    scale_error_std: float = 0.004
    misalignment_std: float = 0.002
    gyro_range: float = 34.9
    accel_range: float = 156.9
    time_offset_std: float = 0.002
    clock_jitter_s: float = 2e-6


@dataclass
class MagConfig:
    """Magnetometer: rate (Hz), noise (uT), hard/soft iron, indoor disturbances."""

    rate_hz: float = 10.0
    noise_std: float = 0.4
    hard_iron_std: float = 8.0
    soft_iron_std: float = 0.03
    disturbance_spacing_m: float = 8.0
    disturbance_moment_range: tuple[float, float] = (5.0, 200.0)
    """Dipole moments, A m^2 (a 100 A m^2 dipole gives 10 uT at 1 m)."""


@dataclass
class BaroConfig:
    """Barometer: rate (Hz), noise (Pa), weather drift, door/HVAC steps, temperature."""

    rate_hz: float = 50.0
    noise_std: float = 1.0
    weather_drift_std_pa_per_sqrt_s: float = 0.1
    step_rate_per_min: float = 0.3
    step_std_pa: float = 2.0
    temperature_coeff_pa_per_k: float = 0.3
    ambient_temperature_c: float = 22.0
    warmup_delta_c: float = 10.0
    warmup_tau_s: float = 300.0


@dataclass
class SiteConfig:
    """Where the recording happens: Earth field (uT, deg), world north, elevation (m)."""

    field_strength_ut: float = 48.0
    inclination_deg: float = 64.0
    declination_deg: float = 3.0
    north_yaw_deg: float = 90.0
    """Azimuth of geographic north in W, degrees CCW from +X (90: north along +Y)."""
    elevation_m: float = 400.0


@dataclass
class SimConfig:
    """A whole simulated recording.

    ``noise_free`` switches every sensor error off (white noise, biases, scale, time
    offsets, jitter, hard/soft iron, disturbances, weather, steps): the physics tests use it.
    ``faults`` are injected on top (``sim.faults``; applied with ``noise_free`` too).
    """

    scenario: str = "walk"
    duration: float = 60.0
    seed: int = 0
    subject_id: int | None = None
    noise_free: bool = False
    kin_rate_hz: float = 100.0
    gt_rate_hz: float = 1000.0
    lower_body_rate_hz: float = 100.0
    imu: ImuConfig = field(default_factory=lambda: ImuConfig(clock_jitter_s=3e-5))
    imu2: ImuConfig = field(
        default_factory=lambda: ImuConfig(
            rate_hz=800.0, gyro_noise_density=1.7e-4, accel_noise_density=1.9e-3, clock_jitter_s=1e-6
        )
    )
    mag: MagConfig = field(default_factory=MagConfig)
    baro: BaroConfig = field(default_factory=BaroConfig)
    site: SiteConfig = field(default_factory=SiteConfig)
    faults: list[Fault] = field(default_factory=list)
    leg_scale: float = 1.0
    """Thigh and shank lengths times this factor (leg length independent of height; 1: Winter's proportions)."""
    fit_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Device fit: constant offsets (deg) added to the glasses' roll, pitch and yaw angles about the head
    (glasses sitting tilted or lower on the nose); 0: the nominal fit."""

    def to_dict(self) -> dict:
        """JSON-serialisable copy (for ``Recording.metadata``); faults carry their ``kind``."""
        d = asdict(self)
        d["faults"] = [fault_to_dict(f) for f in self.faults]
        return d
