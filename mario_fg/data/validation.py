"""Content checks on a :class:`Recording`: shapes, monotonic time, finite values, units, rates, gaps.

Unit checks are on medians, so they catch whole-stream unit mistakes (hPa instead of Pa,
Tesla or Gauss instead of microtesla, deg/s instead of rad/s, g instead of m/s^2) without
tripping on short transients. A gyro in deg/s on a slow recording (median under
``GYRO_MEDIAN_MAX`` even in deg/s) is caught by comparing the gyro with the tilt rate the
accelerometer sees (:func:`mario_fg.data.quality.gyro_tilt_ratio`).

The primary IMU must pass every check (it is the estimate); a second IMU, magnetometer or
barometer that fails one is left out with a warning naming the problem (the estimate runs
on the other streams). Isolated samples beyond any sensor's range (a flipped bit, a glitch)
are replaced by their neighbours with a warning (:func:`mario_fg.data.quality.repair_spikes`).
"""

from __future__ import annotations

import warnings

import numpy as np

from mario_fg.data.quality import GYRO_TILT_RATIO_MAX, gyro_tilt_ratio, repair_spikes, warn_degraded
from mario_fg.data.recording import SAMPLE_FIELDS, BaroStream, GroundTruth, ImuStream, MagStream, Recording, require, stream_rows
from mario_fg.errors import InputError

GRAVITY = 9.81
ACCEL_NORM_RANGE = (4.0, 20.0)
"""Median |specific force| in m/s^2 for a head-worn IMU (near g for human motion)."""
GYRO_MEDIAN_MAX = 10.0
"""Median |gyro| in rad/s above which the stream is taken to be in deg/s."""
MAG_NORM_RANGE = (5.0, 500.0)
"""Median |field| in uT: Earth is 25-65 uT; indoor disturbances and hard iron add some."""
PRESSURE_RANGE = (30_000.0, 110_000.0)
"""Median pressure in Pa: from about 9 km altitude to below sea level."""
IMU_RATE_RANGE_HZ = (10.0, 20_000.0)
"""Nominal IMU rate (from the median step): outside it the timestamps are in the wrong unit."""
MAX_IMU_GAP_S = 10.0
"""Longest primary-IMU gap estimated through; a longer one is refused (split the recording there)."""


def check_times(t: np.ndarray, source: str, stream: str) -> None:
    """Timestamps must be 1-D, finite and strictly increasing."""
    require(t.ndim == 1 and len(t) >= 1, source, stream, "timestamps must be a non-empty 1-D array")
    require(bool(np.all(np.isfinite(t))), source, stream, "timestamps contain NaN or Inf")
    if len(t) > 1:
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0)
        require(
            len(bad) == 0,
            source,
            stream,
            f"timestamps not strictly increasing at sample {bad[0] + 1 if len(bad) else 0} "
            f"({len(bad)} non-increasing steps)",
        )


def check_values(name: str, x: np.ndarray, n: int, width: int | None, source: str, stream: str) -> None:
    """Array ``x`` must have ``n`` rows (and ``width`` columns when given) and be finite."""
    shape_ok = x.ndim >= 1 and x.shape[0] == n and (x.ndim == 1 if width is None else x.shape[1:] == (width,))
    expected = f"({n},)" if width is None else f"({n}, {width})"
    require(shape_ok, source, stream, f"'{name}' has shape {x.shape}, expected {expected}")
    bad = ~np.isfinite(x)
    if bad.any():
        rows = np.flatnonzero(bad.reshape(n, -1).any(axis=1))
        require(False, source, stream, f"'{name}' has {len(rows)} non-finite samples, first at sample {rows[0]}")


def check_extrinsic(T: np.ndarray, source: str, stream: str) -> None:
    """``T_B_S`` must be a 4x4 rigid transform."""
    require(T.shape == (4, 4) and bool(np.all(np.isfinite(T))), source, stream, "T_B_S must be a finite 4x4 matrix")
    R = T[:3, :3]
    ortho = np.abs(R.T @ R - np.eye(3)).max()
    require(ortho < 1e-6 and np.linalg.det(R) > 0, source, stream, "T_B_S rotation is not a proper rotation")
    require(np.allclose(T[3], [0, 0, 0, 1]), source, stream, "T_B_S last row must be [0 0 0 1]")


def check_noise(values: dict[str, float | None], source: str, stream: str) -> None:
    """Noise parameters (densities, random walks, standard deviations) must be finite and positive."""
    for key, value in values.items():
        if value is not None:
            require(bool(np.isfinite(value) and value > 0), source, stream, f"{key} must be a finite positive number, got {value:g}")


def check_imu_rate(t: np.ndarray, source: str, stream: str) -> None:
    """The nominal IMU rate must be plausible (else the timestamps are in the wrong unit)."""
    rate = float(1.0 / np.median(np.diff(t)))
    lo, hi = IMU_RATE_RANGE_HZ
    hint = ""
    if rate < lo and lo <= rate * 1000 <= hi:
        hint = ": timestamps 1000x too large? (t_ns must be nanoseconds)"
    elif rate > hi and lo <= rate / 1000 <= hi:
        hint = ": timestamps 1000x too small? (t_ns must be nanoseconds)"
    require(lo <= rate <= hi, source, stream, f"rate {rate:.4g} Hz is implausible for an IMU (expected {lo:g}-{hi:g} Hz){hint}")


def check_imu_gaps(t: np.ndarray, source: str, stream: str) -> None:
    """No primary-IMU gap may be longer than ``MAX_IMU_GAP_S`` (nothing integrates across an hour)."""
    dt = np.diff(t)
    i = int(np.argmax(dt))
    require(
        dt[i] <= MAX_IMU_GAP_S,
        source,
        stream,
        f"gap of {dt[i]:.6g} s at t = {t[i]:.3f} s, longer than {MAX_IMU_GAP_S:g} s: the IMU cannot be integrated "
        "across it (split the recording there and estimate each part)",
    )


def validate_imu(s: ImuStream, source: str, role: str) -> None:
    stream = s.name or role
    check_times(s.t, source, stream)
    require(len(s.t) >= 2, source, stream, f"{len(s.t)} sample(s): an IMU stream needs at least 2")
    if role == "imu":
        check_imu_gaps(s.t, source, stream)
    check_values("gyro", s.gyro, len(s.t), 3, source, stream)
    check_values("accel", s.accel, len(s.t), 3, source, stream)
    if s.temperature is not None:
        check_values("temperature", s.temperature, len(s.t), None, source, stream)
    check_extrinsic(s.T_B_S, source, stream)
    if s.noise is not None:
        check_noise(vars(s.noise), source, stream)
    check_imu_rate(s.t, source, stream)
    require(bool(np.any(s.gyro) or np.any(s.accel)), source, stream, "every gyro and accel sample is zero (a dead or unconnected sensor)")
    require(bool(np.any(s.accel)), source, stream, "every accel sample is zero (a dead accelerometer)")
    with np.errstate(over="ignore"):  # a flipped exponent bit is repaired below, after the unit checks
        acc = float(np.median(np.linalg.norm(s.accel, axis=1)))
        gyr = float(np.median(np.linalg.norm(s.gyro, axis=1)))
    lo, hi = ACCEL_NORM_RANGE
    hint = " (in g? multiply by 9.81)" if 0.4 <= acc <= 2.0 else ""
    require(lo <= acc <= hi, source, stream, f"median |accel| {acc:.3g} m/s^2 is not near g{hint}")
    require(gyr <= GYRO_MEDIAN_MAX, source, stream, f"median |gyro| {gyr:.3g} rad/s is implausible (in deg/s? multiply by pi/180)")
    ratio = gyro_tilt_ratio(s)
    require(
        ratio is None or ratio <= GYRO_TILT_RATIO_MAX,
        source,
        stream,
        f"the gyro says the sensor tilts {ratio or 0:.3g}x faster than the accelerometer sees it tilt (rad/s gives under 1): "
        "gyro in deg/s? multiply by pi/180",
    )
    repair_spikes(s, source, role)


def validate_mag(s: MagStream, source: str) -> None:
    stream = s.name or "mag"
    check_times(s.t, source, stream)
    check_values("field", s.field, len(s.t), 3, source, stream)
    check_extrinsic(s.T_B_S, source, stream)
    check_noise({"noise_std": s.noise_std}, source, stream)
    require(bool(np.any(s.field)), source, stream, "every field sample is zero (a dead or unconnected sensor)")
    with np.errstate(over="ignore"):
        b = float(np.median(np.linalg.norm(s.field, axis=1)))
    lo, hi = MAG_NORM_RANGE
    hint = ""
    if b < 1e-3:
        hint = " (in Tesla? multiply by 1e6)"
    elif b < lo:
        hint = " (in Gauss? multiply by 100)"
    require(lo <= b <= hi, source, stream, f"median |field| {b:.3g} is not in the microtesla range{hint}")
    repair_spikes(s, source, "mag")


def validate_baro(s: BaroStream, source: str) -> None:
    stream = s.name or "baro"
    check_times(s.t, source, stream)
    check_values("pressure", s.pressure, len(s.t), None, source, stream)
    if s.temperature is not None:
        check_values("temperature", s.temperature, len(s.t), None, source, stream)
    check_noise({"noise_std": s.noise_std}, source, stream)
    require(bool(np.any(s.pressure)), source, stream, "every pressure sample is zero (a dead or unconnected sensor)")
    p = float(np.median(s.pressure))
    lo, hi = PRESSURE_RANGE
    hint = ""
    if 300 <= p <= 1100:
        hint = " (in hPa? multiply by 100)"
    elif 30 <= p <= 110:
        hint = " (in kPa? multiply by 1000)"
    require(lo <= p <= hi, source, stream, f"median pressure {p:.6g} is not in the pascal range{hint}")
    repair_spikes(s, source, "baro")


def validate_ground_truth(gt: GroundTruth, source: str) -> None:
    stream = "ground_truth"
    check_times(gt.t, source, stream)
    n = len(gt.t)
    check_values("p", gt.p, n, 3, source, stream)
    check_values("q", gt.q, n, 4, source, stream)
    qn = np.linalg.norm(gt.q, axis=1)
    require(bool(np.all(np.abs(qn - 1) < 1e-3)), source, stream, "quaternions are not unit length")
    if gt.v is not None:
        check_values("v", gt.v, n, 3, source, stream)
    if gt.activity is not None:
        check_values("activity", gt.activity, n, None, source, stream)
        k = len(gt.activity_names)
        ok = bool(np.all((gt.activity >= 0) & (gt.activity < max(k, 1))))
        require(ok and k > 0, source, stream, "activity labels must index activity_names")
    lb = gt.lower_body
    if lb is not None:
        stream = "ground_truth/lower_body"
        check_times(lb.t, source, stream)
        m = len(lb.t)
        require(lb.joint_pos.shape == (m, 9, 3), source, stream, f"joint_pos has shape {lb.joint_pos.shape}, expected ({m}, 9, 3)")
        require(lb.joint_rot.shape == (m, 9, 4), source, stream, f"joint_rot has shape {lb.joint_rot.shape}, expected ({m}, 9, 4)")
        finite = np.isfinite(lb.joint_pos).all() and np.isfinite(lb.joint_rot).all()
        require(bool(finite), source, stream, "joint positions or rotations contain NaN or Inf")


AUX_MAX_NONFINITE_FRACTION = 0.05
"""A second IMU, magnetometer or barometer with NaN/Inf in at most this fraction of its samples has
those samples cut out (each a short gap, with a warning); with more, the stream is left out."""


def cut_nonfinite(s, source: str, stream: str):
    """``s`` without its samples that hold a NaN/Inf value, when they are at most
    :data:`AUX_MAX_NONFINITE_FRACTION` of the stream (a warning says how many and where); else ``s``
    unchanged (the stream's checks then refuse it, naming the array)."""
    n = len(s.t)
    bad = np.zeros(n, dtype=bool)
    for name in SAMPLE_FIELDS[1:]:
        x = getattr(s, name, None)
        if x is not None and x.shape[:1] == (n,):
            bad |= ~np.isfinite(x.reshape(n, -1)).all(axis=1)
    if not bad.any() or bad.mean() > AUX_MAX_NONFINITE_FRACTION:
        return s
    first = float(s.t[np.argmax(bad)] - s.t[0])
    warnings.warn(f"{source}: stream '{s.name or stream}': {int(bad.sum())} samples with NaN/Inf values cut out (first {first:.3f} s after "
                  "the stream's start); the stream is used without them", stacklevel=3)
    return stream_rows(s, ~bad)


AUX_VALIDATORS = {
    "imu2": lambda s, source: validate_imu(s, source, "imu2"),
    "mag": validate_mag,
    "baro": validate_baro,
}


def validate_recording(rec: Recording, source: str = "recording", warn: bool = True) -> None:
    """Validate every stream of ``rec``; modifies ``rec`` in place as follows.

    The primary IMU and the ground truth must pass (else :class:`InputError`, one line). A
    second IMU, magnetometer or barometer loses its few samples with NaN/Inf values
    (:func:`cut_nonfinite`); one that then fails is removed from ``rec`` with a warning that
    gives the reason. Isolated samples beyond any sensor's range are repaired with a warning
    (:func:`mario_fg.data.quality.repair_spikes`; too many of them is an :class:`InputError`).
    The primary IMU may have no gap over ``MAX_IMU_GAP_S``. A recording that passes is then
    checked for gaps, clipping, stuck axes and clock offsets, which only warn
    (:func:`mario_fg.data.quality.warn_degraded`; skipped with ``warn=False``).
    """
    validate_imu(rec.imu, source, "imu")
    for role, check in AUX_VALIDATORS.items():
        s = getattr(rec, role)
        if s is None:
            continue
        s = cut_nonfinite(s, source, role)
        setattr(rec, role, s)
        try:
            check(s, source)
        except InputError as exc:
            warnings.warn(f"{exc}: left out (fix the stream to use it)", stacklevel=2)
            setattr(rec, role, None)
    if rec.ground_truth is not None:
        validate_ground_truth(rec.ground_truth, source)
    if warn:
        warn_degraded(rec, source)

