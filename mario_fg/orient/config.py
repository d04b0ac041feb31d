"""Parameters of the offline orientation estimator (one set for all recordings)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OrientConfig:
    """Offline IMU + magnetometer orientation smoother settings (SI units, angles in rad).

    Noise values describe the sensors' physics plus model error, not any one recording.
    """

    keyframe_period_s: float = 0.05
    """Spacing of the graph's Rot3 states; every IMU sample is interpolated between them."""

    gyro_noise_density: float = 1.5e-4
    """Gyro white noise in the preintegration, rad/(s·√Hz) (BROAD rest data: ≈1.0e-4)."""

    gyro_scale_error: float = 0.002
    """Extra std of each interval's preintegrated rotation per rad rotated, on every axis
    (scale-factor and misalignment errors, which a constant bias cannot absorb)."""

    gyro_bias_sigma: float = 0.02
    """Prior std of the (constant) gyro bias around zero when no rest is detected, rad/s."""

    gyro_bias_rest_sigma: float = 5.0e-4
    """Prior std of the gyro bias around its at-rest estimate (long rests average the noise to
    ≈1e-5 rad/s; the margin covers drift over the recording), rad/s."""

    rest_gyro_max: float = 0.03
    """A sample counts as at rest when the 1 s moving average of |ω| is below this, rad/s."""

    rest_acc_std_max: float = 0.1
    """... and the 1 s moving std of |a| is below this, m/s²."""
    rest_min_s: float = 2.0
    """The at-rest bias estimate needs at least this much rest in total, s. A worn head's brief
    near-stills (sway below ``rest_gyro_max``) gave a bias 0.02 rad/s off on a simulated walk,
    which the tight rest prior then locked in (tilt diverged); below this the bias starts at 0
    with ``gyro_bias_sigma`` and the graph estimates it."""

    acc_window_s: float = 0.05
    """Length of the window over which the world-frame specific force is averaged for each
    gravity factor, s. Longer windows average out linear acceleration (3 s lowered the BROAD
    inclination error but raised the heading error more, see docs/orientation.md)."""

    acc_sigma: float = 0.01
    """Gravity-direction factor std for a keyframe whose mean |a| equals g, rad."""

    acc_sigma_per_deviation: float = 0.3
    """Added to ``acc_sigma`` (in quadrature) per m/s² of ||a| − g| (linear acceleration), rad."""

    acc_gate: float = 1.5
    """Gravity factors are dropped where the window-mean ||a| − g| exceeds this, m/s²."""

    acc_huber_k: float = 1.345
    """Huber threshold of the gravity factors, in standard deviations."""

    mag_model: str = "heading"
    """Magnetometer factor: "heading" (1-D heading of the world-frame field, custom factor) or
    "direction" (2-D direction of the field against the Earth field with the trial's dip)."""

    mag_sigma: float = 0.1
    """Std of one keyframe's magnetometer factor (heading or direction), rad."""

    mag_cauchy_k: float = 1.0
    """Cauchy scale of the magnetometer factors, in standard deviations."""

    mag_norm_gate: float = 0.08
    """Reject keyframes whose field norm differs from the trial's robust norm by more than
    this fraction."""

    mag_dip_gate: float = 0.07
    """Reject keyframes whose dip angle differs from the trial's robust dip by more than this, rad."""

    mag_heading_gates: tuple[float, ...] = (0.8, 0.35, 0.2)
    """Per solve pass: reject keyframes whose field heading residual at the current estimate
    exceeds this, rad. The number of entries is the number of passes."""

    mag_dilate_s: float = 0.5
    """Rejected magnetometer segments are widened by this much on both sides, s."""

    max_iterations: int = 50
    """Levenberg–Marquardt iterations per pass."""

    def __post_init__(self) -> None:
        if self.mag_model not in ("heading", "direction"):
            raise ValueError(f"mag_model must be 'heading' or 'direction', got {self.mag_model!r}")
        if not self.mag_heading_gates:
            raise ValueError("mag_heading_gates needs at least one pass")
        positive = (
            "keyframe_period_s",
            "gyro_noise_density",
            "gyro_bias_sigma",
            "gyro_bias_rest_sigma",
            "acc_sigma",
            "mag_sigma",
            "rest_min_s",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
