"""Warnings on recordings that can be estimated but not as well: gaps, clipping, clock offsets.

:mod:`mario_fg.data.validation` refuses what cannot be estimated at all; these checks let the
estimate run and say, one line per finding (``source: stream 'x': ...``), what will be worse:

* gaps: intervals longer than ``GAP_STEPS`` median steps (and ``MIN_GAP_S``); the graph
  preintegrates the IMU across them and has no aux factors inside;
* saturation: ``SATURATION_MIN_SAMPLES`` or more samples of an IMU axis sitting exactly at
  that axis's extreme value, when the extreme is large enough to be a sensor range
  (``SATURATION_LEVEL``); the clipped intervals under-report the motion;
* clock span: an aux stream starting or ending more than ``SPAN_TOLERANCE_S`` away from the
  primary IMU (a clock offset or a cut), or not overlapping it at all;
* second-IMU clock offset beyond the +-``IMU2_COMPENSATED_S`` that the graph estimates
  itself (``preprocess.time_offset``): a coarse cross-correlation of the two gyros' body-frame
  rates over ``CLOCK_CHECK_S`` of their overlap, on a ``CLOCK_GRID_HZ`` grid.
"""

from __future__ import annotations

import warnings

import numpy as np

from mario_fg.data.recording import ImuStream, Recording

GAP_STEPS = 5.0
MIN_GAP_S = 0.05
SATURATION_MIN_SAMPLES = 5
SATURATION_LEVEL = {"accel": 1.5 * 9.81, "gyro": 5.0}
"""Smallest |extreme| (m/s^2, rad/s) taken as a sensor range limit rather than a motion peak."""
SPAN_TOLERANCE_S = 1.0
IMU2_COMPENSATED_S = 0.02
CLOCK_CHECK_S = 30.0
CLOCK_GRID_HZ = 100.0
CLOCK_MAX_LAG_S = 1.0
CLOCK_MIN_CORRELATION = 0.9


def _warn(source: str, stream: str, message: str) -> None:
    warnings.warn(f"{source}: stream '{stream}': {message}", stacklevel=3)


def find_gaps(t: np.ndarray) -> np.ndarray:
    """Indices i where the step t[i+1] - t[i] is a gap (see the module docstring)."""
    if len(t) < 3:
        return np.zeros(0, dtype=np.int64)
    dt = np.diff(t)
    return np.flatnonzero(dt > max(GAP_STEPS * float(np.median(dt)), MIN_GAP_S))


def warn_gaps(t: np.ndarray, source: str, stream: str) -> None:
    gaps = find_gaps(t)
    if len(gaps):
        dt = np.diff(t)[gaps]
        i = int(gaps[np.argmax(dt)])
        _warn(
            source,
            stream,
            f"{len(gaps)} gap(s) in the samples, longest {dt.max():.3f} s at t = {t[i]:.3f} s: estimating through them",
        )


def saturated_samples(x: np.ndarray, level: float) -> list[tuple[int, float, int]]:
    """(axis, clip value, samples at it) for every axis of ``x`` (N,3) that looks clipped."""
    found = []
    for axis in range(x.shape[1]):
        col = x[:, axis]
        for extreme in (col.max(), col.min()):
            if abs(extreme) < level:
                continue
            count = int(np.count_nonzero(col == extreme))
            if count >= SATURATION_MIN_SAMPLES:
                found.append((axis, float(extreme), count))
    return found


def warn_saturation(s: ImuStream, source: str) -> None:
    for name in ("accel", "gyro"):
        for axis, value, count in saturated_samples(getattr(s, name), SATURATION_LEVEL[name]):
            unit = "m/s^2" if name == "accel" else "rad/s"
            _warn(source, s.name, f"{name} axis {'xyz'[axis]} clipped at {value:+.4g} {unit} on {count} samples (saturated?)")


def warn_span(t: np.ndarray, ref: np.ndarray, source: str, stream: str) -> None:
    """An aux stream's time span against the primary IMU's."""
    if t[-1] < ref[0] or t[0] > ref[-1]:
        _warn(
            source,
            stream,
            f"covers [{t[0]:.3f}, {t[-1]:.3f}] s, no overlap with the primary IMU [{ref[0]:.3f}, {ref[-1]:.3f}] s "
            "(clock offset?): it contributes nothing",
        )
    elif t[0] - ref[0] > SPAN_TOLERANCE_S or ref[-1] - t[-1] > SPAN_TOLERANCE_S:
        _warn(
            source,
            stream,
            f"covers [{t[0]:.3f}, {t[-1]:.3f}] s of the primary IMU's [{ref[0]:.3f}, {ref[-1]:.3f}] s "
            "(clock offset or cut?)",
        )


def _body_rates(t: np.ndarray, w_B: np.ndarray, grid: np.ndarray) -> np.ndarray:
    w = np.column_stack([np.interp(grid, t, w_B[:, k]) for k in range(3)])
    return w - w.mean(axis=0)


def _cropped_body_rates(s: ImuStream, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and body-frame angular rates of ``s`` on [a, b] (one sample beyond each end)."""
    lo, hi = max(int(np.searchsorted(s.t, a)) - 1, 0), int(np.searchsorted(s.t, b)) + 1
    return s.t[lo:hi], s.gyro[lo:hi] @ s.T_B_S[:3, :3].T


def coarse_clock_offset(imu: ImuStream, imu2: ImuStream) -> float | None:
    """Offset (s) of ``imu2``'s clock (its time = imu time + offset) within +-``CLOCK_MAX_LAG_S``; None if unclear."""
    start = max(imu.t[0], imu2.t[0]) + CLOCK_MAX_LAG_S
    end = min(imu.t[-1], imu2.t[-1], start + CLOCK_CHECK_S) - CLOCK_MAX_LAG_S
    if end - start < 2.0:
        return None
    grid = np.arange(start, end, 1.0 / CLOCK_GRID_HZ)
    a = _body_rates(*_cropped_body_rates(imu, start, end), grid)
    t2, w2 = _cropped_body_rates(imu2, start - CLOCK_MAX_LAG_S, end + CLOCK_MAX_LAG_S)
    lags = np.arange(-int(CLOCK_MAX_LAG_S * CLOCK_GRID_HZ), int(CLOCK_MAX_LAG_S * CLOCK_GRID_HZ) + 1)
    scores = []
    for lag in lags:
        b = _body_rates(t2, w2, grid + lag / CLOCK_GRID_HZ)
        scores.append(float(np.sum(a * b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12)))
    k = int(np.argmax(scores))
    if k in (0, len(lags) - 1) or scores[k] < CLOCK_MIN_CORRELATION:
        return None
    return float(lags[k] / CLOCK_GRID_HZ)


def warn_imu2_clock(rec: Recording, source: str) -> None:
    offset = coarse_clock_offset(rec.imu, rec.imu2)
    if offset is not None and abs(offset) > IMU2_COMPENSATED_S:
        _warn(
            source,
            rec.imu2.name,
            f"clock offset of about {offset:+.2f} s from the primary IMU (the graph compensates only "
            f"+-{IMU2_COMPENSATED_S * 1e3:.0f} ms): fix its timestamps",
        )


def warn_degraded(rec: Recording, source: str = "recording") -> None:
    """Warn (one line each) about gaps, clipping and clock problems of a validated ``rec``."""
    ref = rec.imu.t
    for role, s in rec.streams().items():
        warn_gaps(s.t, source, s.name or role)
        if role != "imu":
            warn_span(s.t, ref, source, s.name or role)
        if isinstance(s, ImuStream):
            warn_saturation(s, source)
    if rec.imu2 is not None:
        warn_imu2_clock(rec, source)
