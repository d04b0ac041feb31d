"""Analytic pedestrian model for the classical graph: step detection, step length, walking
direction and stillness from the primary IMU (and the barometer where the set has one), no
learning, as displacement factors.

What the field uses for head- or body-worn IMUs without learning (pedestrian dead reckoning):

* **Vertical specific force** a_v = f_B . u_B - g (m/s^2) at 100 Hz: the primary IMU at the body
  origin, averaged in 10 ms bins, along the up direction u_B of the gyro/accelerometer
  complementary filter (``graph.gating.up_track``), low-passed at ``ped_lowpass_hz``.
* **Steps**: peaks of a_v (one per foot strike) higher than ``ped_peak_mps2`` and at least
  ``ped_min_step_s`` apart, kept only in runs of at least ``ped_min_run_steps`` with a steady
  cadence (each step interval at most ``ped_max_step_s`` and within a factor
  ``ped_max_interval_ratio`` of the previous one): gait is periodic, other motion's peaks are
  not (a quadrotor's isolated peaks 1-3 s apart had made the IMU-only graph 421 m instead of
  69 m on Blackbird). The step count over a window is the piecewise-linear step phase (one
  step per peak interval; intervals over ``ped_max_step_s`` count as no walking).
* **Step length** L = L0 (f / F_REF)^alpha (m), f the local step frequency (steps/s): longer
  steps come with faster cadence. ``ped_step_length`` = (L0, alpha), fitted by
  ``fit_step_length`` on recordings never used for testing. Scaling by the recording's own
  median cadence (a person with a high cadence has shorter steps) fitted the windows better
  but spread the per-recording distance more (train / val: 0.096 / 0.132 against 0.088 /
  0.116 std of model / true distance), so L depends on the local frequency only.
* **Stairs** (barometer in the set): the barometric height change per step r (m) gives the
  stair fraction clip((r - lo) / (hi - lo), 0, 1) of ``ped_stair_rise_m`` = (lo, hi); on
  stairs a step covers one tread, ``ped_stair_tread_m`` (m, horizontal).
* **Walking direction**: the head looks around, so its yaw is not the direction of travel.
  The horizontal specific force, band-passed at ``ped_direction_band_hz`` in a yaw-fixed frame
  (yaw: the gyro about u_B), sways sideways at the stride frequency: the walk runs
  perpendicular to its principal axis (over the window +- ``ped_direction_margin_s``), on the
  side the head faces. Where the axis is not clear (eigenvalue ratio below
  ``ped_direction_min_ratio``) the head's forward axis stands in.
* **Displacement factor** every ``ped_window_s`` between keyframes i and j (non-overlapping
  windows): d = N L (cos delta, sin delta, free) in the heading frame H_i (x forward, y left,
  z up; delta the walking direction; vertical left to the barometer / IMU), sigma along the
  walk ``ped_sigma_frac`` N L + ``ped_sigma_m``, across it ``ped_lateral_frac`` N L +
  ``ped_sigma_m``, no robust kernel by default (``ped_robust``: with a Huber kernel a 5-min
  solve settled in a minimum that treated the step factors as outliers, ATE 67 km against 13 m).
* **Quiet**: a window without steps whose specific-force spread is below ``ped_quiet_accel_std``
  (standing, sitting, looking around): the head does not climb, the reference of the classical
  graph's baro drift test (``graph.gating.baro_drift_correction``). On simulated ``mixed``
  recordings 20-50 % of windows are quiet; of those, the few with more than 5 cm of true head
  height change were sitting down or standing up.
* **Stillness**: a window without steps whose specific-force and rate spreads are below
  ``ped_still_accel_std`` / ``ped_still_gyro_std`` gets d = 0 (sigma ``ped_still_sigma_m``)
  and a zero-velocity factor at its end keyframe (sigma ``ped_still_velocity_sigma``: head
  sway of a standing person is a few cm/s).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from gtsam.symbol_shorthand import V, X

import factors
from mario_fg.data.recording import BaroStream, ImuStream
from mario_fg.geometry import cross
from mario_fg.graph.config import GraphConfig
from mario_fg.graph.gating import UpTrack, fill_bins, in_hole, keyframes_spanning, up_track
from mario_fg.preprocess.baro import moving_average, pressure_to_altitude
from mario_fg.preprocess.lever_arm import imu_at_body_origin

if TYPE_CHECKING:
    from mario_fg.graph.builder import ClassicalGraph

GRAVITY = 9.81
RATE_HZ = 100.0
F_REF = 1.8
"""Reference step frequency (steps/s) of the step-length model."""
FORWARD_B = np.array([0.0, 0.0, 1.0])
"""The body forward axis (+Z_B, as ``geometry.heading``)."""
BARO_SMOOTH_S = 1.0
"""Moving-average window (s) of the barometric height used for the rise per step."""
FREE_SIGMA = 100.0
"""Sigma (m) of the vertical component: left to the barometer and the IMU."""


@dataclass
class PedestrianSignals:
    """The primary IMU's pedestrian signals on a ``RATE_HZ`` grid: times t (s), low-passed vertical
    specific force a_v (m/s^2), specific-force and rate magnitudes (m/s^2, rad/s), yaw (rad,
    the gyro integrated about up, from 0 at the start), the band-passed horizontal specific
    force (N,2) in the yaw-fixed frame (m/s^2), the detected step times (s), and which bins have
    IMU samples (``measured``: a dropout's bins are interpolated, and no window over them is
    called still or walking)."""

    t: np.ndarray
    a_v: np.ndarray
    f_norm: np.ndarray
    w_norm: np.ndarray
    yaw: np.ndarray
    a_h: np.ndarray
    steps: np.ndarray
    measured: np.ndarray


def pedestrian_signals(imu: ImuStream, config: GraphConfig, up: UpTrack | None = None) -> PedestrianSignals:
    """Vertical and horizontal specific force, yaw and step times of ``imu`` (see the module docstring);
    ``up``: ``imu``'s :func:`~mario_fg.graph.gating.up_track` if the caller has it."""
    from scipy.signal import butter, filtfilt, find_peaks  # here, not at import: 0.6 s the learned graphs never need

    body = imu_at_body_origin(imu)
    edges = np.arange(body.t[0], body.t[-1], 1.0 / RATE_HZ)
    idx = np.clip(np.searchsorted(body.t, edges), 0, len(body.t) - 1)
    empty = np.diff(idx) == 0
    count = np.maximum(np.diff(idx), 1)[:, None]
    means = []
    for x in (body.accel, body.gyro):
        c = np.vstack([np.zeros((1, 3)), np.cumsum(x, axis=0)])
        means.append(fill_bins((c[idx[1:]] - c[idx[:-1]]) / count, empty))
    f, w = means
    t = 0.5 * (edges[1:] + edges[:-1])
    up = (up or up_track(imu)).at(t)
    a_v = np.einsum("ij,ij->i", f, up) - GRAVITY
    yaw = np.cumsum(np.einsum("ij,ij->i", w, up)) / RATE_HZ
    x_h = FORWARD_B - up * (up @ FORWARD_B)[:, None]
    x_h /= np.maximum(np.linalg.norm(x_h, axis=1), 1e-9)[:, None]
    y_h = cross(up, x_h)
    fx, fy = np.einsum("ij,ij->i", f, x_h), np.einsum("ij,ij->i", f, y_h)
    c, s = np.cos(yaw), np.sin(yaw)
    a_h = np.column_stack([c * fx - s * fy, s * fx + c * fy])
    if len(a_v) > 30:
        b, a = butter(2, config.ped_lowpass_hz / (0.5 * RATE_HZ))
        a_v = filtfilt(b, a, a_v)
        b, a = butter(2, np.asarray(config.ped_direction_band_hz) / (0.5 * RATE_HZ), "band")
        a_h = filtfilt(b, a, a_h, axis=0)
    peaks, _ = find_peaks(a_v, height=config.ped_peak_mps2, distance=max(int(round(config.ped_min_step_s * RATE_HZ)), 1))
    steps = regular_steps(t[peaks], config.ped_max_step_s, config.ped_max_interval_ratio, config.ped_min_run_steps)
    return PedestrianSignals(
        t=t, a_v=a_v, f_norm=np.linalg.norm(f, axis=1), w_norm=np.linalg.norm(w, axis=1), yaw=yaw, a_h=a_h, steps=steps,
        measured=~in_hole(body.t, t),
    )


def regular_steps(peaks: np.ndarray, max_step_s: float, max_ratio: float, min_run: int) -> np.ndarray:
    """The peak times (s) that lie in runs of at least ``min_run`` peaks with a steady cadence: every
    interval of the run at most ``max_step_s`` and within a factor ``max_ratio`` of the one before."""
    if min_run <= 1 or len(peaks) == 0:
        return peaks
    dt = np.diff(peaks)
    ok = dt <= max_step_s
    steady = ok[1:] & ok[:-1] & (np.maximum(dt[1:], dt[:-1]) <= max_ratio * np.minimum(dt[1:], dt[:-1]))
    keep = np.zeros(len(peaks), dtype=bool)
    start = 0
    while start < len(dt):
        if not ok[start]:
            start += 1
            continue
        end = start
        while end + 1 < len(dt) and steady[end]:
            end += 1
        if end - start + 2 >= min_run:
            keep[start : end + 2] = True
        start = end + 1
    return peaks[keep]


def step_phase(steps: np.ndarray, t: np.ndarray, max_step_s: float) -> np.ndarray:
    """Cumulative step count at times ``t``: +1 per step, linear between steps closer than
    ``max_step_s``, flat across longer pauses."""
    if len(steps) == 0:
        return np.zeros(len(t))
    phase = np.zeros(len(t))
    for k in range(len(steps) - 1):
        a, b = steps[k], steps[k + 1]
        if b - a <= max_step_s:
            phase += np.clip((t - a) / (b - a), 0.0, 1.0)
        else:
            phase += (t >= b).astype(float)
    return phase


def step_frequency(steps: np.ndarray, t: np.ndarray, max_step_s: float) -> np.ndarray:
    """Local step frequency (steps/s) at ``t``: 1 / the median of the step intervals within 2 s (0 without steps)."""
    out = np.zeros(len(t))
    if len(steps) < 2:
        return out
    mid = 0.5 * (steps[1:] + steps[:-1])
    dt = np.diff(steps)
    ok = dt <= max_step_s
    for k, tk in enumerate(t):
        near = ok & (np.abs(mid - tk) <= 2.0)
        if near.any():
            out[k] = 1.0 / float(np.median(dt[near]))
    return out


def step_length(frequency: np.ndarray, params: tuple[float, float]) -> np.ndarray:
    """Level-ground step length (m) L0 (f / F_REF)^alpha at step frequencies ``frequency`` (steps/s; 0 gives 0)."""
    L0, alpha = params
    f = np.asarray(frequency, dtype=float)
    out = np.zeros(f.shape)
    ok = f > 0
    out[ok] = L0 * (f[ok] / F_REF) ** alpha
    return out


def stair_fraction(rise_per_step_m: np.ndarray, rise_m: tuple[float, float]) -> np.ndarray:
    """Fraction (0..1) of a window's steps on stairs from its barometric height change per step (m, either sign)."""
    lo, hi = rise_m
    return np.clip((np.abs(rise_per_step_m) - lo) / (hi - lo), 0.0, 1.0)


def walking_direction(sig: PedestrianSignals, t0: np.ndarray, t1: np.ndarray, margin_s: float, min_ratio: float) -> np.ndarray:
    """Walking direction (rad) in the heading frame at ``t0`` over each window [t0, t1]: perpendicular
    to the principal axis of the horizontal sway (within +- 90 deg of the head's forward axis;
    0 where the axis is less clear than ``min_ratio``)."""
    c = np.vstack([np.zeros((1, 3)), np.cumsum(np.column_stack([sig.a_h[:, 0] ** 2, sig.a_h[:, 1] ** 2, sig.a_h.prod(axis=1)]), axis=0)])
    m = np.vstack([np.zeros((1, 2)), np.cumsum(sig.a_h, axis=0)])
    a = np.searchsorted(sig.t, t0 - margin_s)
    b = np.searchsorted(sig.t, t1 + margin_s)
    n = np.maximum(b - a, 1)
    mean = (m[b] - m[a]) / n[:, None]
    xx, yy, xy = ((c[b] - c[a]) / n[:, None]).T
    xx, yy, xy = xx - mean[:, 0] ** 2, yy - mean[:, 1] ** 2, xy - mean[:, 0] * mean[:, 1]
    axis = 0.5 * np.arctan2(2.0 * xy, xx - yy)
    half = np.sqrt(0.25 * (xx - yy) ** 2 + xy**2)
    ratio = (0.5 * (xx + yy) + half) / np.maximum(0.5 * (xx + yy) - half, 1e-12)
    yaw0 = sig.yaw[np.clip(np.searchsorted(sig.t, t0), 0, len(sig.t) - 1)]
    delta = np.angle(np.exp(1j * (axis + 0.5 * np.pi - yaw0)))
    delta = np.where(np.abs(delta) > 0.5 * np.pi, np.angle(np.exp(1j * (delta + np.pi))), delta)
    return np.where((ratio >= min_ratio) & (b - a > 2), delta, 0.0)


def baro_rise(baro: BaroStream, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Barometric height change (m) over each window [t0, t1], the altitude smoothed over ``BARO_SMOOTH_S``."""
    rate = 1.0 / float(np.median(np.diff(baro.t))) if len(baro.t) > 1 else 1.0
    h = moving_average(pressure_to_altitude(baro.pressure), max(int(round(BARO_SMOOTH_S * rate)), 1))
    return np.interp(t1, baro.t, h) - np.interp(t0, baro.t, h)


@dataclass
class PedestrianWindows:
    """Per window (keyframes i -> j): steps N, step frequency (Hz), still flag, quiet flag (no
    steps, specific-force spread below ``ped_quiet_accel_std``: standing, sitting, looking
    around; a head that does not climb), stair fraction, walking direction (rad, in H_i), and the
    model's displacement along the walk N L (m)."""

    pairs: list[tuple[int, int]]
    steps: np.ndarray
    frequency: np.ndarray
    still: np.ndarray
    quiet: np.ndarray
    stairs: np.ndarray
    direction: np.ndarray
    forward_m: np.ndarray


def pedestrian_windows(
    imu: ImuStream, kf_t: np.ndarray, config: GraphConfig, baro: BaroStream | None = None, up: UpTrack | None = None
) -> PedestrianWindows:
    """Steps, stillness, stairs (with ``baro``, :func:`with_stairs`) and walking direction over
    non-overlapping ``ped_window_s`` windows of keyframes ``kf_t`` (s) (``up``: see :func:`pedestrian_signals`)."""
    sig = pedestrian_signals(imu, config, up)
    per = keyframes_spanning(config.ped_window_s, kf_t)
    starts = np.arange(0, len(kf_t) - per, per)
    pairs = [(int(i), int(i + per)) for i in starts]
    if not pairs:
        empty = np.zeros(0)
        none = np.zeros(0, dtype=bool)
        return PedestrianWindows([], empty, empty, none, none, empty, empty, empty)
    ti, tj = kf_t[starts], kf_t[starts + per]
    phase = step_phase(sig.steps, np.r_[ti, tj], config.ped_max_step_s)
    n = phase[len(ti) :] - phase[: len(ti)]
    freq = step_frequency(sig.steps, 0.5 * (ti + tj), config.ped_max_step_s)
    still = np.zeros(len(pairs), dtype=bool)
    quiet = np.zeros(len(pairs), dtype=bool)
    for k, (a, b) in enumerate(zip(ti, tj)):
        sel = (sig.t >= a) & (sig.t < b)
        if not sig.measured[sel].all() or sel.sum() < 3:
            n[k] = 0.0  # over a dropout: neither still nor walking, no factor
        elif n[k] == 0.0:
            f_std = sig.f_norm[sel].std()
            quiet[k] = f_std < config.ped_quiet_accel_std
            still[k] = f_std < config.ped_still_accel_std and sig.w_norm[sel].std() < config.ped_still_gyro_std
    length = np.clip(step_length(freq, config.ped_step_length), 0.0, config.ped_max_step_length_m)
    direction = walking_direction(sig, ti, tj, config.ped_direction_margin_s, config.ped_direction_min_ratio)
    win = PedestrianWindows(
        pairs=pairs, steps=n, frequency=freq, still=still, quiet=quiet, stairs=np.zeros(len(pairs)), direction=direction,
        forward_m=n * length,
    )
    return win if baro is None else with_stairs(win, kf_t, baro, config)


def with_stairs(win: PedestrianWindows, kf_t: np.ndarray, baro: BaroStream, config: GraphConfig) -> PedestrianWindows:
    """``win`` with its stair fractions from the barometric height change per step of ``baro``
    and, on stairs, one tread ``ped_stair_tread_m`` per step instead of the level step length."""
    if not win.pairs or len(baro.t) < 2:
        return win
    i, j = np.array(win.pairs).T
    stairs = stair_fraction(baro_rise(baro, kf_t[i], kf_t[j]) / np.maximum(win.steps, 1.0), config.ped_stair_rise_m)
    level = win.forward_m / np.maximum(win.steps, 1e-9)
    forward = win.steps * ((1.0 - stairs) * level + stairs * config.ped_stair_tread_m)
    return replace(win, stairs=stairs, forward_m=np.where(win.steps > 0, forward, 0.0))


def quiet_intervals(win: PedestrianWindows, n_intervals: int) -> np.ndarray:
    """Boolean per keyframe interval (``n_intervals`` of them): inside a quiet window of ``win``."""
    quiet = np.zeros(n_intervals, dtype=bool)
    for (i, j), q in zip(win.pairs, win.quiet):
        quiet[i:j] = q
    return quiet


def fit_step_length(steps: np.ndarray, frequency: np.ndarray, distance_m: np.ndarray) -> tuple[float, float]:
    """Least-squares (L0, alpha) of log(distance / N) = log L0 + alpha log(f / F_REF) over level
    walking windows (N >= 1 step, f > 0, distance > 0)."""
    ok = (steps >= 1.0) & (frequency > 0) & (distance_m > 0)
    A = np.column_stack([np.ones(ok.sum()), np.log(frequency[ok] / F_REF)])
    coef, *_ = np.linalg.lstsq(A, np.log(distance_m[ok] / steps[ok]), rcond=None)
    return float(np.exp(coef[0])), float(coef[1])


def add_pedestrian_factors(cg: ClassicalGraph, win: PedestrianWindows, config: GraphConfig) -> dict[str, int]:
    """Add the pedestrian displacement and stillness factors of the windows ``win``
    (:func:`pedestrian_windows`) to ``cg``; returns counts by name."""
    moving = 0
    for (i, j), n, d, still, delta in zip(win.pairs, win.steps, win.forward_m, win.still, win.direction):
        if still:
            sig = np.array([config.ped_still_sigma_m] * 2 + [FREE_SIGMA])
            z = np.zeros(3)
            cg.interval_factors[j - 1].append(cg.batches.displacement(cg.graph, X(i), X(j), z, np.diag(sig**2), robust=config.ped_robust))
            cg.interval_factors[j - 1].append(cg.graph.size())
            cg.graph.add(factors.zero_velocity_factor(V(j), config.ped_still_velocity_sigma, robust=config.ped_robust))
        elif n >= config.ped_min_steps:
            c, s = np.cos(delta), np.sin(delta)
            R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            sig = np.array(
                [config.ped_sigma_frac * d + config.ped_sigma_m, config.ped_lateral_frac * d + config.ped_sigma_m, FREE_SIGMA]
            )
            z = np.array([d * c, d * s, 0.0])
            cov = R @ np.diag(sig**2) @ R.T
            cg.interval_factors[j - 1].append(cg.batches.displacement(cg.graph, X(i), X(j), z, cov, robust=config.ped_robust))
            moving += 1
    return {
        "pedestrian_step_windows": moving,
        "pedestrian_still_windows": int(win.still.sum()),
        "pedestrian_quiet_windows": int(win.quiet.sum()),
        "pedestrian_steps": int(round(win.steps.sum())),
        "pedestrian_stair_windows": int(np.sum(win.stairs >= 0.5)),
    }
