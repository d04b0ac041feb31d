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
  itself (``preprocess.time_offset`` with ``GraphConfig.imu2_max_offset_s``): a coarse
  cross-correlation of the two gyros' body-frame rates over ``CLOCK_CHECK_S`` of their
  overlap, on a ``CLOCK_GRID_HZ`` grid;
* stuck axis: one IMU axis repeating the very same value for ``STUCK_MIN_S`` or longer while
  another axis of that sensor moves (real sensor noise never repeats a value that long).

Two helpers for :mod:`mario_fg.data.validation`: :func:`repair_spikes` (isolated samples beyond
any sensor's range, ``SAMPLE_LIMITS``, are replaced by their neighbours with a warning; more
than ``MAX_SPIKES`` or a run longer than ``MAX_SPIKE_RUN`` samples is a refusal) and
:func:`gyro_tilt_ratio` (the gyro's rate against the tilt rate the accelerometer sees).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.ndimage import uniform_filter1d

from mario_fg.data.recording import BaroStream, ImuStream, MagStream, Recording, require

GAP_STEPS = 5.0
MIN_GAP_S = 0.05
SATURATION_MIN_SAMPLES = 5
SATURATION_LEVEL = {"accel": 1.5 * 9.81, "gyro": 5.0}
"""Smallest |extreme| (m/s^2, rad/s) taken as a sensor range limit rather than a motion peak."""
SPAN_TOLERANCE_S = 1.0
IMU2_COMPENSATED_S = 0.1
"""Second-IMU clock offsets the graph removes itself (``graph.config.GraphConfig.imu2_max_offset_s``)."""
STUCK_MIN_S = 0.5
SAMPLE_LIMITS: dict[str, tuple[float, float]] = {
    "accel": (-400.0, 400.0),
    "gyro": (-70.0, 70.0),
    "field": (-5000.0, 5000.0),
    "pressure": (1_000.0, 200_000.0),
}
"""Per-sample (per-axis) plausibility limits: m/s^2 (about 41 g), rad/s (about 4000 deg/s), uT, Pa.
Beyond the range of any MEMS sensor: such a sample is a glitch or a flipped bit, not motion."""
MAX_SPIKES = 10
MAX_SPIKE_FRACTION = 1e-3
MAX_SPIKE_RUN = 5
TILT_GRID_HZ = 20.0
TILT_SMOOTH_S = 0.5
TILT_STATIC_TOL = 1.5
TILT_MIN_RATE = 0.1
GYRO_TILT_RATIO_MAX = 8.0
"""A gyro/tilt rate ratio above this is a gyro in deg/s. Measured (``TILT_SMOOTH_S`` 0.5 s): head motion
in rad/s 0.18-0.98 (simulated walk/stairs/office/mixed, BROAD), the same in deg/s 10.4-26; a quadrotor
(Blackbird, rad/s) 5.7-6.0: its thrust keeps the specific force along the body axis, so tilt is hidden."""
TILT_MIN_STEPS = 50
TILT_CLIP_FACTOR = 10.0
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
            f"clock offset of about {offset:+.2f} s from the primary IMU (the graph searches only "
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
            warn_stuck(s, source)
    if rec.imu2 is not None:
        warn_imu2_clock(rec, source)


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(start, stop) indices of the runs of True in a 1-D boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def warn_stuck(s: ImuStream, source: str) -> None:
    """Warn about an IMU axis that repeats one value for ``STUCK_MIN_S`` while another axis moves."""
    if len(s.t) < 3:
        return
    for name in ("accel", "gyro"):
        x = getattr(s, name)
        same = x[1:] == x[:-1]
        for axis in range(3):
            starts, stops = _runs(same[:, axis])
            if not len(starts):
                continue
            spans = s.t[stops] - s.t[starts]
            k = int(np.argmax(spans))
            if spans[k] < STUCK_MIN_S:
                continue
            a, b = int(starts[k]), int(stops[k]) + 1
            others = [j for j in range(3) if j != axis]
            if not np.any(np.ptp(x[a:b][:, others], axis=0) > 0):
                continue  # the whole sensor is still (noise-free data): not one stuck axis
            unit = "m/s^2" if name == "accel" else "rad/s"
            _warn(
                source,
                s.name,
                f"{name} axis {'xyz'[axis]} stuck at {x[a, axis]:+.6g} {unit} for {spans[k]:.2f} s from t = {s.t[a]:.3f} s "
                "while the other axes move (stuck sensor?): the estimate is wrong there; cut that interval out",
            )


def repair_spikes(s: ImuStream | MagStream | BaroStream, source: str, role: str) -> None:
    """Replace isolated samples beyond ``SAMPLE_LIMITS`` by linear interpolation of their neighbours (warns).

    :class:`InputError` when there are more than ``MAX_SPIKES`` (or ``MAX_SPIKE_FRACTION`` of
    the samples) or a run longer than ``MAX_SPIKE_RUN``: that is a sensor fault, not a glitch.
    """
    stream = s.name or role
    for name in ("accel", "gyro", "field", "pressure"):
        x = getattr(s, name, None)
        if x is None:
            continue
        lo, hi = SAMPLE_LIMITS[name]
        bad = (x < lo) | (x > hi)
        if bad.ndim > 1:
            bad = bad.any(axis=1)
        count = int(np.count_nonzero(bad))
        if count == 0:
            continue
        first = int(np.flatnonzero(bad)[0])
        starts, stops = _runs(bad)
        longest = int(np.max(stops - starts))
        where = f"first at sample {first} (t = {s.t[first]:.3f} s, {np.ravel(x[first])[np.argmax(np.abs(np.ravel(x[first])))]:.4g})"
        limit = max(MAX_SPIKES, int(MAX_SPIKE_FRACTION * len(s.t)))
        require(
            count <= limit and longest <= MAX_SPIKE_RUN and count < len(s.t),
            source,
            stream,
            f"'{name}' has {count} samples outside [{lo:g}, {hi:g}], {where}, longest run {longest}: "
            f"beyond any sensor's range (a sensor fault or wrong units{', e.g. deg/s' if name == 'gyro' else ''})",
        )
        good = ~bad
        fixed = np.array(x, dtype=np.float64, copy=True)
        if fixed.ndim == 1:
            fixed[bad] = np.interp(s.t[bad], s.t[good], x[good])
        else:
            for k in range(fixed.shape[1]):
                fixed[bad, k] = np.interp(s.t[bad], s.t[good], x[good, k])
        setattr(s, name, fixed)
        _warn(source, stream, f"'{name}': {count} sample(s) outside [{lo:g}, {hi:g}], {where}: replaced by their neighbours (glitch or flipped bit?)")


def gyro_tilt_ratio(s: ImuStream) -> float | None:
    """How many times faster the gyro says the sensor tilts than its accelerometer does (RMS ratio).

    A world-fixed vector seen in the sensor frame turns as du/dt = -w x u, so the direction g of
    the low-passed specific force, every 1/``TILT_GRID_HZ`` s (where its norm is within ``TILT_STATIC_TOL`` of g) changes at
    |g_k x g_k+1| / dt = |w_perp|, the gyro rate across g (turns about gravity do not tilt).
    Linear acceleration and noise only add to the accelerometer's side, so a gyro in rad/s gives
    a ratio below 1 on head motion (``GYRO_TILT_RATIO_MAX`` has the figures) and one in deg/s
    about 57 times more. None when shorter than 5 s, with fewer than ``TILT_MIN_STEPS`` quasi-static
    steps, or when the gyro's tilt rate is under ``TILT_MIN_RATE`` (as given) after removing its
    median (the bias).
    """
    t = s.t
    if len(t) < 3 or t[-1] - t[0] < 5.0:
        return None
    rate = s.rate_hz
    width = max(int(round(TILT_SMOOTH_S * rate)), 1)
    step = max(int(round(rate / TILT_GRID_HZ)), 1)
    keep = np.arange(width, len(t) - width, step)  # every ~1/TILT_GRID_HZ s, on the samples (a gap allocates nothing)
    if len(keep) < 3:
        return None
    cols = []
    # a glitch not yet repaired (1e300) cannot dominate the averages; a gyro in deg/s stays whole
    accel = np.clip(s.accel, *(TILT_CLIP_FACTOR * np.array(SAMPLE_LIMITS["accel"])))
    gyro = np.clip(s.gyro, *(TILT_CLIP_FACTOR * np.array(SAMPLE_LIMITS["gyro"])))
    for x in (accel, gyro - np.median(gyro, axis=0)):
        cols.append(uniform_filter1d(x, width, axis=0, mode="nearest")[keep])
    dt = np.diff(t[keep])
    a, w = cols
    norm = np.linalg.norm(a, axis=1)
    g = a / np.maximum(norm, 1e-9)[:, None]
    static = np.abs(norm - 9.81) < TILT_STATIC_TOL
    ok = static[:-1] & static[1:] & (dt < 2.0 / TILT_GRID_HZ)
    if np.count_nonzero(ok) < TILT_MIN_STEPS:
        return None
    tilt = np.linalg.norm(np.cross(g[:-1], g[1:])[ok], axis=1) / dt[ok]
    wm = 0.5 * (w[:-1] + w[1:])[ok]
    gk = g[:-1][ok]
    perp = np.linalg.norm(wm - np.sum(wm * gk, axis=1, keepdims=True) * gk, axis=1)
    rate_gyro, rate_tilt = float(np.sqrt(np.mean(perp**2))), float(np.sqrt(np.mean(tilt**2)))
    if rate_gyro < TILT_MIN_RATE or rate_tilt <= 0:
        return None
    return rate_gyro / rate_tilt
