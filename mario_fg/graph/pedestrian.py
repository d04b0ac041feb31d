"""Analytic pedestrian model for the classical graph: step detection, step length and stillness
from the primary IMU alone (no learning), as displacement factors.

What the field uses for head- or body-worn IMUs without learning (pedestrian dead reckoning):

* **Vertical specific force** a_v = f_B . u_B - g (m/s^2) at 100 Hz: the primary IMU at the body
  origin, averaged in 10 ms bins, along the up direction u_B of the gyro/accelerometer
  complementary filter (``graph.gating.up_in_body``), low-passed at ``ped_lowpass_hz``.
* **Steps**: peaks of a_v (one per foot strike) higher than ``ped_peak_mps2`` and at least
  ``ped_min_step_s`` apart. The step count over a window is the piecewise-linear step phase
  (one step per peak interval; intervals over ``ped_max_step_s`` count as no walking).
* **Step length** L = a + b f (m), f the local step frequency (steps/s): longer steps come with
  faster cadence (``ped_step_length``, fitted by ``fit_step_length`` on recordings that are
  never used for testing).
* **Displacement factor** every ``ped_window_s`` between keyframes i and j (non-overlapping
  windows): d = (N L, 0, free) in the heading frame H_i (x forward, y left, z up; vertical
  left to the barometer / IMU), sigma_forward = ``ped_sigma_frac`` |d| + ``ped_sigma_m``,
  sigma_lateral = ``ped_lateral_frac`` |d| + ``ped_sigma_m`` (the head looks around while
  walking), no robust kernel by default (``ped_robust``: with a Huber kernel a 5-min solve
  settled in a minimum that treated the step factors as outliers, ATE 67 km against 13 m).
* **Stillness**: a window without steps whose specific-force and rate spreads are below
  ``ped_still_accel_std`` / ``ped_still_gyro_std`` gets d = 0 (sigma ``ped_still_sigma_m``)
  and a zero-velocity factor at its end keyframe (sigma ``ped_still_velocity_sigma``: head
  sway of a standing person is a few cm/s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from gtsam.symbol_shorthand import V, X
from scipy.signal import butter, filtfilt, find_peaks

import factors
from mario_fg.data.recording import ImuStream
from mario_fg.graph.config import GraphConfig
from mario_fg.graph.gating import up_in_body
from mario_fg.preprocess.lever_arm import imu_at_body_origin

if TYPE_CHECKING:
    from mario_fg.graph.builder import ClassicalGraph

GRAVITY = 9.81
RATE_HZ = 100.0
FREE_SIGMA = 100.0
"""Sigma (m) of the vertical component: left to the barometer and the IMU."""


@dataclass
class PedestrianSignals:
    """The primary IMU's pedestrian signals on a ``RATE_HZ`` grid: times t (s), low-passed vertical
    specific force a_v (m/s^2), specific-force and rate magnitudes (m/s^2, rad/s), and the
    detected step times (s)."""

    t: np.ndarray
    a_v: np.ndarray
    f_norm: np.ndarray
    w_norm: np.ndarray
    steps: np.ndarray


def pedestrian_signals(imu: ImuStream, lowpass_hz: float, peak_mps2: float, min_step_s: float) -> PedestrianSignals:
    """Vertical specific force and step times of ``imu`` (see the module docstring)."""
    body = imu_at_body_origin(imu)
    edges = np.arange(body.t[0], body.t[-1], 1.0 / RATE_HZ)
    idx = np.clip(np.searchsorted(body.t, edges), 0, len(body.t) - 1)
    count = np.maximum(np.diff(idx), 1)[:, None]
    means = []
    for x in (body.accel, body.gyro):
        c = np.vstack([np.zeros((1, 3)), np.cumsum(x, axis=0)])
        means.append((c[idx[1:]] - c[idx[:-1]]) / count)
    f, w = means
    t = 0.5 * (edges[1:] + edges[:-1])
    up = up_in_body(imu, t)
    a_v = np.einsum("ij,ij->i", f, up) - GRAVITY
    if len(a_v) > 30:
        b, a = butter(2, lowpass_hz / (0.5 * RATE_HZ))
        a_v = filtfilt(b, a, a_v)
    peaks, _ = find_peaks(a_v, height=peak_mps2, distance=max(int(round(min_step_s * RATE_HZ)), 1))
    return PedestrianSignals(t=t, a_v=a_v, f_norm=np.linalg.norm(f, axis=1), w_norm=np.linalg.norm(w, axis=1), steps=t[peaks])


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


@dataclass
class PedestrianWindows:
    """Per window (keyframes i -> j): steps N, step frequency (Hz), still flag, and the model's
    forward displacement N L (m)."""

    pairs: list[tuple[int, int]]
    steps: np.ndarray
    frequency: np.ndarray
    still: np.ndarray
    forward_m: np.ndarray


def pedestrian_windows(imu: ImuStream, kf_t: np.ndarray, config: GraphConfig) -> PedestrianWindows:
    """Step count, frequency and stillness over non-overlapping ``ped_window_s`` windows of keyframes ``kf_t``."""
    sig = pedestrian_signals(imu, config.ped_lowpass_hz, config.ped_peak_mps2, config.ped_min_step_s)
    per = max(int(round(config.ped_window_s / float(np.median(np.diff(kf_t))))), 1) if len(kf_t) > 1 else 1
    starts = np.arange(0, len(kf_t) - per, per)
    pairs = [(int(i), int(i + per)) for i in starts]
    if not pairs:
        return PedestrianWindows([], np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0))
    ti, tj = kf_t[starts], kf_t[starts + per]
    phase = step_phase(sig.steps, np.r_[ti, tj], config.ped_max_step_s)
    n = phase[len(ti) :] - phase[: len(ti)]
    freq = step_frequency(sig.steps, 0.5 * (ti + tj), config.ped_max_step_s)
    still = np.zeros(len(pairs), dtype=bool)
    for k, (a, b) in enumerate(zip(ti, tj)):
        sel = (sig.t >= a) & (sig.t < b)
        if sel.sum() >= 3 and n[k] == 0.0:
            still[k] = sig.f_norm[sel].std() < config.ped_still_accel_std and sig.w_norm[sel].std() < config.ped_still_gyro_std
    a0, a1 = config.ped_step_length
    length = np.clip(a0 + a1 * freq, 0.0, config.ped_max_step_length_m)
    return PedestrianWindows(pairs=pairs, steps=n, frequency=freq, still=still, forward_m=n * length)


def fit_step_length(steps: np.ndarray, frequency: np.ndarray, distance_m: np.ndarray) -> tuple[float, float]:
    """Least-squares (a, b) of distance = N (a + b f) over walking windows (N >= 1 step)."""
    walk = steps >= 1.0
    A = np.column_stack([steps[walk], steps[walk] * frequency[walk]])
    coef, *_ = np.linalg.lstsq(A, distance_m[walk], rcond=None)
    return float(coef[0]), float(coef[1])


def add_pedestrian_factors(cg: ClassicalGraph, imu: ImuStream, config: GraphConfig) -> dict[str, int]:
    """Add the pedestrian displacement and stillness factors of ``imu`` to ``cg``; returns counts by name."""
    win = pedestrian_windows(imu, cg.kf_t, config)
    moving = 0
    for (i, j), n, d, still in zip(win.pairs, win.steps, win.forward_m, win.still):
        if still:
            sig = np.array([config.ped_still_sigma_m] * 2 + [FREE_SIGMA])
            z = np.zeros(3)
            cg.interval_factors[j - 1].append(cg.batches.displacement(cg.graph, X(i), X(j), z, np.diag(sig**2), robust=config.ped_robust))
            cg.interval_factors[j - 1].append(cg.graph.size())
            cg.graph.add(factors.zero_velocity_factor(V(j), config.ped_still_velocity_sigma, robust=config.ped_robust))
        elif n >= config.ped_min_steps:
            sig = np.array(
                [config.ped_sigma_frac * d + config.ped_sigma_m, config.ped_lateral_frac * d + config.ped_sigma_m, FREE_SIGMA]
            )
            z = np.array([d, 0.0, 0.0])
            cg.interval_factors[j - 1].append(cg.batches.displacement(cg.graph, X(i), X(j), z, np.diag(sig**2), robust=config.ped_robust))
            moving += 1
    return {"pedestrian_step_windows": moving, "pedestrian_still_windows": int(win.still.sum()), "pedestrian_steps": int(round(win.steps.sum()))}
