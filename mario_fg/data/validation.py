"""Content checks on a :class:`Recording`: shapes, monotonic time, finite values, units.

Unit checks are on medians, so they catch whole-stream unit mistakes (hPa instead of Pa,
Tesla or Gauss instead of microtesla, deg/s instead of rad/s, g instead of m/s^2) without
tripping on short transients.
"""

from __future__ import annotations

import numpy as np

from mario_fg.data.quality import warn_degraded
from mario_fg.data.recording import BaroStream, GroundTruth, ImuStream, MagStream, Recording, require

GRAVITY = 9.81
ACCEL_NORM_RANGE = (4.0, 20.0)
"""Median |specific force| in m/s^2 for a head-worn IMU (near g for human motion)."""
GYRO_MEDIAN_MAX = 10.0
"""Median |gyro| in rad/s above which the stream is taken to be in deg/s."""
MAG_NORM_RANGE = (5.0, 500.0)
"""Median |field| in uT: Earth is 25-65 uT; indoor disturbances and hard iron add some."""
PRESSURE_RANGE = (30_000.0, 110_000.0)
"""Median pressure in Pa: from about 9 km altitude to below sea level."""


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


def validate_imu(s: ImuStream, source: str, role: str) -> None:
    stream = s.name or role
    check_times(s.t, source, stream)
    check_values("gyro", s.gyro, len(s.t), 3, source, stream)
    check_values("accel", s.accel, len(s.t), 3, source, stream)
    if s.temperature is not None:
        check_values("temperature", s.temperature, len(s.t), None, source, stream)
    check_extrinsic(s.T_B_S, source, stream)
    acc = float(np.median(np.linalg.norm(s.accel, axis=1)))
    lo, hi = ACCEL_NORM_RANGE
    hint = " (in g? multiply by 9.81)" if acc < lo else ""
    require(lo <= acc <= hi, source, stream, f"median |accel| {acc:.3g} m/s^2 is not near g{hint}")
    gyr = float(np.median(np.linalg.norm(s.gyro, axis=1)))
    require(gyr <= GYRO_MEDIAN_MAX, source, stream, f"median |gyro| {gyr:.3g} rad/s is implausible (in deg/s?)")


def validate_mag(s: MagStream, source: str) -> None:
    stream = s.name or "mag"
    check_times(s.t, source, stream)
    check_values("field", s.field, len(s.t), 3, source, stream)
    check_extrinsic(s.T_B_S, source, stream)
    b = float(np.median(np.linalg.norm(s.field, axis=1)))
    lo, hi = MAG_NORM_RANGE
    hint = ""
    if b < 1e-3:
        hint = " (in Tesla? multiply by 1e6)"
    elif b < lo:
        hint = " (in Gauss? multiply by 100)"
    require(lo <= b <= hi, source, stream, f"median |field| {b:.3g} is not in the microtesla range{hint}")


def validate_baro(s: BaroStream, source: str) -> None:
    stream = s.name or "baro"
    check_times(s.t, source, stream)
    check_values("pressure", s.pressure, len(s.t), None, source, stream)
    if s.temperature is not None:
        check_values("temperature", s.temperature, len(s.t), None, source, stream)
    p = float(np.median(s.pressure))
    lo, hi = PRESSURE_RANGE
    hint = ""
    if 300 <= p <= 1100:
        hint = " (in hPa? multiply by 100)"
    elif 30 <= p <= 110:
        hint = " (in kPa? multiply by 1000)"
    require(lo <= p <= hi, source, stream, f"median pressure {p:.6g} is not in the pascal range{hint}")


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


def validate_recording(rec: Recording, source: str = "recording", warn: bool = True) -> None:
    """Validate every stream of ``rec``; the first problem raises :class:`InputError`.

    A recording that passes is then checked for gaps, clipping and clock offsets, which
    only warn (:func:`mario_fg.data.quality.warn_degraded`; skipped with ``warn=False``).
    """
    validate_imu(rec.imu, source, "imu")
    if rec.imu2 is not None:
        validate_imu(rec.imu2, source, "imu2")
    if rec.mag is not None:
        validate_mag(rec.mag, source)
    if rec.baro is not None:
        validate_baro(rec.baro, source)
    if rec.ground_truth is not None:
        validate_ground_truth(rec.ground_truth, source)
    if warn:
        warn_degraded(rec, source)
