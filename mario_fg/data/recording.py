"""In-memory model of a head-worn recording: sensor streams, calibration, ground truth.

Conventions (see ``docs/conventions.md``):

* Body frame B is the Aria CPF (+X left, +Y up, +Z forward). Every sensor S has a
  calibrated extrinsic ``T_B_S`` (4x4, maps points in S to points in B).
* World frame W is gravity aligned with +Z up; gravity is (0, 0, -9.81) m/s^2 in W.
* Times are float64 seconds from ``Recording.start_ns`` (int64 ns, device clock).
* Units: rad/s, m/s^2, uT, Pa, degrees Celsius, m, m/s.
* Quaternions are (w, x, y, z), Hamilton, ``q_W_B`` rotates B vectors into W.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from mario_fg.errors import InputError

LOWER_BODY_JOINTS: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_foot",
)
"""The paper's 9 lower-body joints, in the order SMPL joints 0, 1, 4, 7, 10, 2, 5, 8, 11."""

LOWER_BODY_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 0, 5, 6, 7)
"""Parent index of each joint in ``LOWER_BODY_JOINTS`` (-1 for the root)."""


@dataclass
class ImuNoise:
    """Continuous-time IMU noise specification (Kalibr / GTSAM convention).

    Densities: gyro rad/s/sqrt(Hz), accel m/s^2/sqrt(Hz); bias random walks:
    gyro rad/s^2/sqrt(Hz), accel m/s^3/sqrt(Hz).
    """

    gyro_noise_density: float
    accel_noise_density: float
    gyro_bias_random_walk: float
    accel_bias_random_walk: float


class SampledStream:
    """Mixin for streams with timestamps ``t`` (s): the nominal rate."""

    t: np.ndarray

    @property
    def rate_hz(self) -> float:
        """Nominal sample rate in Hz from the median interval."""
        return _rate(self.t)


@dataclass
class ImuStream(SampledStream):
    """One IMU in its own sensor frame S: gyro (N,3) rad/s and specific force (N,3) m/s^2."""

    name: str
    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    T_B_S: np.ndarray = field(default_factory=lambda: np.eye(4))
    noise: ImuNoise | None = None
    temperature: np.ndarray | None = None


@dataclass
class MagStream(SampledStream):
    """Magnetometer in its sensor frame S: field (N,3) in microtesla."""

    name: str
    t: np.ndarray
    field: np.ndarray
    T_B_S: np.ndarray = field(default_factory=lambda: np.eye(4))
    noise_std: float | None = None


@dataclass
class BaroStream(SampledStream):
    """Barometer: static pressure (N,) in Pa, optional temperature (N,) in degrees Celsius."""

    name: str
    t: np.ndarray
    pressure: np.ndarray
    temperature: np.ndarray | None = None
    T_B_S: np.ndarray = field(default_factory=lambda: np.eye(4))
    noise_std: float | None = None


@dataclass
class LowerBodyPose:
    """9-joint lower-body pose (``LOWER_BODY_JOINTS`` order).

    ``joint_pos`` (M,9,3): joint positions in W, m. ``joint_rot`` (M,9,4): local joint
    rotations as (w,x,y,z) quaternions, SMPL style: the pelvis relative to W, every other
    joint relative to its parent (``LOWER_BODY_PARENTS``).
    """

    t: np.ndarray
    joint_pos: np.ndarray
    joint_rot: np.ndarray


@dataclass
class GroundTruth:
    """Device (body frame B) pose and velocity in W, plus optional pose and activity labels.

    ``p`` (N,3) m, ``q`` (N,4) q_W_B (w,x,y,z), ``v`` (N,3) m/s in W.
    ``activity`` (N,) int indices into ``activity_names``.
    """

    t: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray | None = None
    lower_body: LowerBodyPose | None = None
    activity: np.ndarray | None = None
    activity_names: tuple[str, ...] = ()


@dataclass
class Recording:
    """A recording of the glasses: primary IMU (required) and optional auxiliary streams."""

    imu: ImuStream
    imu2: ImuStream | None = None
    mag: MagStream | None = None
    baro: BaroStream | None = None
    ground_truth: GroundTruth | None = None
    start_ns: int = 0
    metadata: dict = field(default_factory=dict)

    def streams(self) -> dict[str, ImuStream | MagStream | BaroStream]:
        """The sensor streams present, keyed by role (``imu``, ``imu2``, ``mag``, ``baro``)."""
        present = {"imu": self.imu, "imu2": self.imu2, "mag": self.mag, "baro": self.baro}
        return {role: s for role, s in present.items() if s is not None}

    @property
    def duration(self) -> float:
        """Seconds covered by the primary IMU."""
        return float(self.imu.t[-1] - self.imu.t[0]) if len(self.imu.t) > 1 else 0.0


def _rate(t: np.ndarray) -> float:
    """Nominal sample rate in Hz from the median interval."""
    if len(t) < 2:
        return 0.0
    return float(1.0 / np.median(np.diff(t)))


def require(condition: bool, source: str, stream: str, problem: str) -> None:
    """Raise an :class:`InputError` formatted as ``source: stream 'x': problem``."""
    if not condition:
        raise InputError(f"{source}: stream '{stream}': {problem}")


SAMPLE_FIELDS = ("t", "gyro", "accel", "field", "pressure", "temperature", "p", "q", "v")
"""Per-sample array fields of the streams and the ground truth."""


def stream_rows(stream, rows):
    """A copy of ``stream`` (any sampled stream or ground truth) with only its samples ``rows`` (a slice, mask or indices)."""
    return replace(stream, **{f: getattr(stream, f)[rows] for f in SAMPLE_FIELDS if getattr(stream, f, None) is not None})
