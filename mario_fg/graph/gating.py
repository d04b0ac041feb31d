"""Fault detectors of the classical graph: which samples or keyframe intervals to distrust.

All run before the solve, from the raw streams, so they cost a few vectorised passes.

* Magnetometer (``mag_field_gate``): the hard iron is removed by a robust fit of the raw
  field (uT) to a sphere with a constant vertical component (``hard_iron_fit``); the corrected field's norm and its dip below the horizontal (up
  direction in B from a gyro/accelerometer complementary filter, ``up_in_body``) must stay within
  tolerances of a reference: the recording's robust median, or the site field of the
  recording metadata. A steel beam changes norm or dip (or both); the Earth field does not.
* Barometer (``baro_step_intervals``): baro altitude increments between keyframes minus
  the IMU's vertical displacement (specific force along the local up, its 1 s mean removed,
  integrated twice) are locally constant for any head motion; an increment far (robust
  k-sigma) from its neighbours' median is a pressure step (door, HVAC) not a movement.
* Barometer (``baro_drift_correction``): over ``window_s`` the baro altitude's slope over the
  quiet runs of the pedestrian model (no steps, a still head: it does not climb) is a pressure
  drift no head motion explains (a weather front, building air handling) where it exceeds
  ``min_rate_mps``; it is removed from the barometer before any factor reads it.
* IMU (``bias_jump_intervals``): with two IMUs on one rigid body the difference of their
  body-frame angular rates (rad/s) and body-origin specific forces (m/s^2) is the bias
  difference plus their relative scale / misalignment times the motion (fitted over the
  recording and removed) plus noise; a jump (the largest within 2 s) of its median between
  the 2 s before and after a keyframe, larger than robust k-sigma and a floor, is a bias
  jump of one of them, of the gyro or of the accelerometer (flagged separately).
  ``attribute_bias_jumps`` tells which one: before and after a gyro jump each IMU's gyro bias is
  estimated against the up direction and the magnetic field (hard iron removed), from how far its
  gyro alone turns the references seen at a window's end off those seen at its start; the IMU
  whose gyro jumped changes its bias by about the jump, the other by the references' noise.
* Gaps (``gap_intervals``): keyframe intervals that overlap a hole of more than
  ``gap_factor`` nominal sample periods in a stream.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import sqrt

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import ImuStream, MagStream
from mario_fg.estimate.strapdown import cumulative_quat_product
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation
from mario_fg.preprocess.lever_arm import imu_at_body_origin

GRAVITY = 9.81
MAD_TO_SIGMA = 1.4826
ATTRIBUTION_WINDOWS = 4
"""Windows on each side of a jump in :func:`attribute_bias_jumps`, half a window apart."""
NEAR_JUMP_S = 2.0
"""An accelerometer jump within this many seconds of a gyro jump is taken to be of the same IMU."""


def robust_sigma(x: np.ndarray) -> float:
    """1.4826 x median absolute deviation (a Gaussian's sigma, insensitive to outliers)."""
    return float(MAD_TO_SIGMA * np.median(np.abs(x - np.median(x)))) if len(x) else 0.0


def hard_iron_fit(field_S: np.ndarray, up_S: np.ndarray, prior_sigma_ut: float = 20.0, iterations: int = 8) -> np.ndarray:
    """Hard iron (3,) uT of raw samples ``field_S`` (N,3) across the mean up direction of ``up_S`` (N,3).

    Linear equations per sample in (h, d = F^2 - |h|^2, c = vertical field), Cauchy-reweighted:
    the sphere |m - h| = F as (2 m.h + d - |m|^2) / (2 |m|), and the constant vertical
    component (m - h).u = c. A worn head turns mostly about up, so the component of h along
    the mean up is unobservable (it trades with F and c): it is held at 0 by a tight prior,
    the other two by a weak one (``prior_sigma_ut``); the gate then uses only what is observed.
    """
    n = len(field_S)
    u_mean = up_S.mean(axis=0) / max(float(np.linalg.norm(up_S.mean(axis=0))), 1e-9)
    basis = np.linalg.svd(np.eye(3) - np.outer(u_mean, u_mean))[0][:, :2]
    scale = 1.0 / (2.0 * np.maximum(np.linalg.norm(field_S, axis=1), 1e-9))
    A = np.zeros((2 * n + 3, 5))
    y = np.zeros(2 * n + 3)
    A[:n, :3] = 2.0 * field_S * scale[:, None]
    A[:n, 3] = scale
    y[:n] = np.einsum("ij,ij->i", field_S, field_S) * scale
    A[n : 2 * n, :3] = -up_S
    A[n : 2 * n, 4] = -1.0
    y[n : 2 * n] = -np.einsum("ij,ij->i", field_S, up_S)
    A[2 * n, :3] = u_mean / 0.01
    A[2 * n + 1 :, :3] = basis.T / prior_sigma_ut
    w = np.ones(2 * n + 3)
    for _ in range(iterations):
        sol, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
        res = A @ sol - y
        for part in (slice(0, n), slice(n, 2 * n)):
            c = max(2.0 * robust_sigma(res[part]), 0.1)
            w[part] = 1.0 / np.sqrt(1.0 + (res[part] / c) ** 2)
    return sol[:3]


@dataclass
class UpTrack:
    """The up direction in B of :func:`up_track`'s filter: unit vectors ``up`` (M,3) at the bin midpoints ``mid`` (M,) s."""

    mid: np.ndarray
    up: np.ndarray

    def at(self, t: np.ndarray) -> np.ndarray:
        """Unit up direction in B (N,3) at times ``t`` (s), interpolated."""
        up = np.column_stack([np.interp(t, self.mid, self.up[:, k]) for k in range(3)])
        return up / np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-9)


def up_track(imu: ImuStream, tau_s: float = 2.0, rate_hz: float = 100.0) -> UpTrack:
    """The up direction in B over ``imu``: a complementary filter of gyro and accelerometer.

    At ``rate_hz`` the up vector is carried by the angular rate (du/dt = -w x u) and pulled
    toward the specific-force direction with time constant ``tau_s``: head accelerations
    (a 1 s mean of the specific force is off by up to ~7 deg in turns) average out, and a
    gyro bias b tilts it by only ~b tau. One pass serves every reader of the same IMU
    (the graph builder's magnetometer gate and pedestrian model: 0.5 CPU-s each on 20 min).
    """
    R = imu.T_B_S[:3, :3]
    dt = 1.0 / rate_hz
    edges = np.arange(imu.t[0], imu.t[-1] + dt, dt)
    idx = np.clip(np.searchsorted(imu.t, edges), 0, len(imu.t) - 1)
    cw = np.vstack([np.zeros((1, 3)), np.cumsum(imu.gyro @ R.T, axis=0)])
    cf = np.vstack([np.zeros((1, 3)), np.cumsum(imu.accel @ R.T, axis=0)])
    count = np.maximum(np.diff(idx), 1)[:, None]
    w = (cw[idx[1:]] - cw[idx[:-1]]) / count
    f = (cf[idx[1:]] - cf[idx[:-1]]) / count
    f_dir = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
    u = f_dir[:20].mean(axis=0)
    out = _complementary(w, f_dir, u / np.linalg.norm(u), dt, min(dt / tau_s, 1.0))
    return UpTrack(mid=0.5 * (edges[1:] + edges[:-1]), up=out)


def up_in_body(imu: ImuStream, t: np.ndarray, tau_s: float = 2.0, rate_hz: float = 100.0) -> np.ndarray:
    """Unit up direction in B (N,3) at times ``t``: :func:`up_track` there."""
    return up_track(imu, tau_s, rate_hz).at(t)


def _complementary(w: np.ndarray, f_dir: np.ndarray, u0: np.ndarray, dt: float, alpha: float) -> np.ndarray:
    """The filter of :func:`up_track` (N,3) from ``u0``: per step u <- u - (w x u) dt, then
    u <- u + alpha (f_dir - u), normalised. The recursion is sequential (the normalisation makes
    it nonlinear), so it runs on Python floats: ``np.cross`` and ``np.linalg.norm`` on (3,) arrays
    cost 41 us a step (0.25 CPU-s per 60 s of recording at 100 Hz), these 2.6 us, same result."""
    ux, uy, uz = (float(x) for x in u0)
    rows = []
    for (wx, wy, wz), (fx, fy, fz) in zip(w.tolist(), f_dir.tolist()):
        cx, cy, cz = wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux
        ux, uy, uz = ux - cx * dt, uy - cy * dt, uz - cz * dt
        ux, uy, uz = ux + alpha * (fx - ux), uy + alpha * (fy - uy), uz + alpha * (fz - uz)
        norm = sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / norm, uy / norm, uz / norm
        rows.append((ux, uy, uz))
    return np.array(rows, dtype=float).reshape(-1, 3)


@dataclass
class MagGate:
    """Outcome of :func:`mag_field_gate`: kept samples, hard iron (uT, S), norms (uT), dips (deg), references."""

    keep: np.ndarray
    hard_iron: np.ndarray
    norm: np.ndarray
    dip_deg: np.ndarray
    ref_norm: float
    ref_dip_deg: float


def mag_field_gate(
    field_S: np.ndarray,
    R_B_S: np.ndarray,
    up_B: np.ndarray,
    norm_tol_frac: float,
    dip_tol_deg: float,
) -> MagGate:
    """Keep samples whose hard-iron-corrected norm (uT) and dip (deg) are near their robust medians."""
    hard = hard_iron_fit(field_S, up_B @ R_B_S)
    m_B = (field_S - hard) @ R_B_S.T
    norm = np.linalg.norm(m_B, axis=1)
    dip = np.rad2deg(np.arcsin(np.clip(-np.einsum("ij,ij->i", m_B, up_B) / np.maximum(norm, 1e-9), -1.0, 1.0)))
    ref_norm, ref_dip = float(np.median(norm)), float(np.median(dip))
    keep = (np.abs(norm - ref_norm) <= norm_tol_frac * ref_norm) & (np.abs(dip - ref_dip) <= dip_tol_deg)
    return MagGate(keep=keep, hard_iron=hard, norm=norm, dip_deg=dip, ref_norm=ref_norm, ref_dip_deg=ref_dip)


def _imu_vertical_position(imu: ImuStream, t: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """Vertical displacement (m) at ``t`` from the IMU alone, up to a linear trend of unknown velocity.

    Specific force along the local up minus its ``window_s`` mean (which also removes the bias
    and gravity), integrated twice.
    """
    f_B = imu.accel @ imu.T_B_S[:3, :3].T
    n = max(int(round(window_s * imu.rate_hz)), 1)
    mean = uniform_filter1d(f_B, n, axis=0, mode="nearest")
    up = mean / np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-9)
    a = np.einsum("ij,ij->i", f_B, up)
    a = a - uniform_filter1d(a, n, mode="nearest")
    dt = np.diff(imu.t, prepend=imu.t[0])
    v = np.cumsum(a * dt)
    z = np.cumsum(v * dt)
    return np.interp(t, imu.t, z)


def baro_step_intervals(
    kf_t: np.ndarray, altitude: np.ndarray, imu: ImuStream, k_sigma: float, min_step_m: float, window_s: float = 1.0
) -> np.ndarray:
    """Boolean per keyframe interval: a barometric altitude jump (m) the IMU does not explain, and its neighbours."""
    if len(kf_t) < 3:
        return np.zeros(max(len(kf_t) - 1, 0), dtype=bool)
    r = np.diff(altitude - _imu_vertical_position(imu, kf_t, window_s))
    half = keyframes_spanning(window_s, kf_t)
    padded = np.pad(r, half, mode="edge")
    local = np.median(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=-1)
    dev = r - local
    threshold = max(k_sigma * robust_sigma(dev), min_step_m)
    return _dilate(np.abs(dev) > threshold)


MIN_AGREEING_RUNS = 3
"""Pauses (quiet runs of two or more seconds) that, agreeing, make a drift rate known without a long one."""
MIN_AGREEING_RUN_S = 1.5
BARO_RUN_ERROR_M = 0.1
"""Error (m) of the baro height change over a quiet run from what is not weather: a posture change
(sitting down drops the head 0.3-0.4 m, partly inside a run) or a 2-Pa door / air-handling step."""


def keyframes_spanning(seconds: float, kf_t: np.ndarray, minimum: int = 1) -> int:
    """How many keyframe intervals of ``kf_t`` (s, at its median spacing) come closest to
    ``seconds``, at least ``minimum`` (``minimum`` where there are fewer than two keyframes)."""
    if len(kf_t) < 2:
        return minimum
    return max(int(round(seconds / float(np.median(np.diff(kf_t))))), minimum)


def _cells(kf_t: np.ndarray) -> np.ndarray:
    """1-s cell edges (s) over the keyframe span."""
    return np.arange(kf_t[0], kf_t[-1] + 1.0, 1.0)


def _on_intervals(kf_t: np.ndarray, edges: np.ndarray, per_cell: np.ndarray) -> np.ndarray:
    mid = 0.5 * (kf_t[1:] + kf_t[:-1])
    return per_cell[np.clip(np.floor(mid - edges[0]).astype(int), 0, len(per_cell) - 1)]


QUIET_STEP_HALF_S = 0.5
"""Seconds of keyframes either side of a baro step in :func:`_quiet_steps` (5 keyframes at 10 Hz).
As a count it had doubled to 1 s at 5 Hz, where a weather front's steady 0.36 m/s then read as
steps everywhere (a 90-s ``office`` recording, ``tests/robustness/test_protection.py``)."""


def _quiet_steps(altitude: np.ndarray, quiet: np.ndarray, half: int, k_sigma: float = 6.0) -> np.ndarray:
    """Boolean per keyframe interval: a step of the barometric ``altitude`` (m, at the keyframes)
    inside the ``quiet`` intervals, where the head is still: the median of the ``half`` keyframes
    after minus that of the ``half`` before (:data:`QUIET_STEP_HALF_S` each) is over ``k_sigma`` robust sigmas
    of that statistic in the quiet intervals (a door's 2-Pa step, 0.17 m, or sitting down), with
    ``half`` intervals either side. Such steps split the quiet runs: they are not weather."""
    n = len(altitude) - 1
    if n < 2 * half + 1:
        return np.zeros(max(n, 0), dtype=bool)
    windows = np.lib.stride_tricks.sliding_window_view(altitude, half)
    before = np.full(n, np.nan)
    after = np.full(n, np.nan)
    med = np.median(windows, axis=1)
    before[half - 1 :] = med[: n - half + 1]
    after[: n - half + 1] = med[1:]
    jump = after - before
    ok = quiet & ~np.isnan(jump)
    if ok.sum() < 10:
        return np.zeros(n, dtype=bool)
    step = ok & (np.abs(jump) > k_sigma * robust_sigma(jump[ok]))
    return maximum_filter1d(step.astype(np.uint8), 2 * half + 1) > 0


def baro_drift_rate(kf_t: np.ndarray, altitude: np.ndarray, quiet: np.ndarray, window_s: float, min_rate_mps: float) -> np.ndarray:
    """Per keyframe interval: the rate (m/s) at which the barometric ``altitude`` (m, at the
    keyframes ``kf_t``) changes while the head does not climb (the ``quiet`` intervals), over the
    ``window_s`` centred on it; nan where that is not known well enough.

    Each run of consecutive quiet intervals, L s long, gives a least-squares slope of the altitude
    over its keyframes; the rate is the median of the slopes of the runs centred within the
    window, weighted by L^2. A run's slope is off by about ``BARO_RUN_ERROR_M`` / L where a posture
    change or a small pressure step falls inside it, so the rate is known where either
    ``BARO_RUN_ERROR_M`` / sqrt(sum L^2) <= ``min_rate_mps`` / 4 (one 8-s sit at 0.05 m/s), or at
    least ``MIN_AGREEING_RUNS`` pauses of two or more seconds all lie within ``min_rate_mps`` / 2 of
    the median, plus twice their slope's noise (the median residual of the runs' fits over
    sqrt(sum (t - mean t)^2)): one corrupted pause cannot fake a drift that several independent
    ones agree on.
    """
    runs = []
    if len(kf_t) > 1:
        half = keyframes_spanning(QUIET_STEP_HALF_S, kf_t, minimum=2)
        runs = [(a, b) for a, b in _events(quiet & ~_quiet_steps(altitude, quiet, half)) if b - a >= 2]
    if not runs:
        return np.full(max(len(kf_t) - 1, 0), np.nan)
    edges = _cells(kf_t)
    centre, slope, weight, spread, rms = (np.zeros(len(runs)) for _ in range(5))
    for r, (a, b) in enumerate(runs):
        t = kf_t[a : b + 1] - kf_t[a : b + 1].mean()
        h = altitude[a : b + 1] - altitude[a : b + 1].mean()
        spread[r] = max(float(t @ t), 1e-12)
        slope[r] = float(t @ h) / spread[r]
        rms[r] = float(np.sqrt(np.mean((h - slope[r] * t) ** 2)))
        centre[r] = 0.5 * (kf_t[a] + kf_t[b])
        weight[r] = (kf_t[b] - kf_t[a]) ** 2
    order = np.argsort(centre)
    centre, slope, weight, spread = centre[order], slope[order], weight[order], spread[order]
    tolerance = 0.5 * min_rate_mps + 2.0 * float(np.median(rms)) / np.sqrt(spread)
    mid = edges[:-1] + 0.5
    lo = np.searchsorted(centre, mid - 0.5 * window_s)
    hi = np.searchsorted(centre, mid + 0.5 * window_s, side="right")
    need = (4.0 * BARO_RUN_ERROR_M / min_rate_mps) ** 2
    rate = np.full(len(mid), np.nan)
    for g, (i, j) in enumerate(zip(lo, hi)):
        if j <= i:
            continue
        k = np.argsort(slope[i:j])
        cw = np.cumsum(weight[i:j][k])
        median = slope[i:j][k][np.searchsorted(cw, 0.5 * cw[-1])]
        pause = weight[i:j] >= MIN_AGREEING_RUN_S**2
        agree = pause.sum() >= MIN_AGREEING_RUNS and np.all(np.abs(slope[i:j] - median)[pause] <= tolerance[i:j][pause])
        if cw[-1] >= need or agree:
            rate[g] = median
    return _on_intervals(kf_t, edges, rate)


def level_walking_rate(kf_t: np.ndarray, altitude: np.ndarray, quiet: np.ndarray, window_s: float) -> np.ndarray:
    """Per keyframe interval: the median rate (m/s) of the barometric ``altitude`` over the 1-s
    cells that are not ``quiet`` within the ``window_s`` centred on it (nan where they fill less
    than half of it). Most walking is on the level, so where a drift is known to be there this is
    its rate; on stairs it is the climb (so it is never used to detect a drift)."""
    edges = _cells(kf_t)
    if len(kf_t) < 2 or len(edges) < 2:
        return np.full(max(len(kf_t) - 1, 0), np.nan)
    slope = np.diff(np.interp(edges, kf_t, altitude))
    moving = np.interp(edges[:-1] + 0.5, 0.5 * (kf_t[1:] + kf_t[:-1]), quiet.astype(float)) < 0.5
    half = max(int(round(0.5 * window_s)), 1)
    rate = np.full(len(slope), np.nan)
    for g in range(len(slope)):
        sel = slope[max(g - half, 0) : g + half][moving[max(g - half, 0) : g + half]]
        if len(sel) >= half:
            rate[g] = float(np.median(sel))
    return _on_intervals(kf_t, edges, rate)


def baro_drift_correction(kf_t: np.ndarray, altitude: np.ndarray, quiet: np.ndarray, window_s: float, min_rate_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pressure drift seen by the barometer, from the intervals where the head does not climb.

    Returns (drift (K,) m of apparent altitude at the keyframes, flags (K-1,)). The drift rate is
    :func:`baro_drift_rate` over ``window_s`` where that is known, else the
    :func:`level_walking_rate`, else :func:`baro_drift_rate` over twice the window, else the known
    rates interpolated linearly (a front changes slowly). Flagged are the spans where that rate
    exceeds ``min_rate_mps`` (a weather front, air handling) that contain an interval where the
    quiet runs alone show it: level walks can be stairs, so they only follow a drift, never find
    one. Over the flagged spans the drift grows at that rate; 0 elsewhere.
    ``altitude - drift`` is the barometric altitude with the drift removed.
    """
    local = baro_drift_rate(kf_t, altitude, quiet, window_s, min_rate_mps)
    wide = baro_drift_rate(kf_t, altitude, quiet, 2.0 * window_s, min_rate_mps)
    quiet_rate = np.where(np.isnan(local), wide, local)
    known = ~np.isnan(quiet_rate)
    seen = known & (np.abs(np.nan_to_num(quiet_rate)) > min_rate_mps)
    flags = np.zeros(len(quiet_rate), dtype=bool)
    if not seen.any():
        return np.zeros(len(kf_t)), flags
    mid = 0.5 * (kf_t[1:] + kf_t[:-1])
    walking = level_walking_rate(kf_t, altitude, quiet, window_s)
    interpolated = np.interp(mid, mid[known], quiet_rate[known])
    rate = np.where(~np.isnan(local), local, np.where(~np.isnan(walking), walking, np.where(known, wide, interpolated)))
    for a, b in _events(np.abs(rate) > min_rate_mps):
        flags[a:b] = seen[a:b].any()
    return np.concatenate([[0.0], np.cumsum(np.where(flags, rate, 0.0) * np.diff(kf_t))]), flags


def _dilate(flags: np.ndarray) -> np.ndarray:
    out = flags.copy()
    out[1:] |= flags[:-1]
    out[:-1] |= flags[1:]
    return out


def _median_jump(x: np.ndarray, at: np.ndarray, n: int) -> np.ndarray:
    """|median of x over the n grid samples from index ``at`` - median over the n before| (0 without full windows)."""
    windows = np.lib.stride_tricks.sliding_window_view(x, n, axis=0)
    valid = (at >= n) & (at + n <= len(x))
    i = np.clip(at, n, len(x) - n)
    after, before = np.median(windows[i], axis=-1), np.median(windows[i - n], axis=-1)  # only the windows asked for
    return np.where(valid, np.linalg.norm(after - before, axis=1), 0.0)


def _bin_means(imu: ImuStream, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean angular rate and specific force of ``imu`` in each bin [edges[k], edges[k+1]).

    Bin means, not point samples: the lever-arm term alpha x r of a body-origin IMU is a
    differentiated gyro, white to the sample rate (~0.3 m/s^2 per sample at 1 kHz); its mean
    over a bin telescopes to (w_end - w_start) x r / bin.
    """
    idx = np.clip(np.searchsorted(imu.t, edges), 0, len(imu.t) - 1)
    count = np.maximum(np.diff(idx), 1)[:, None]
    out = []
    for x in (imu.gyro, imu.accel):
        c = np.vstack([np.zeros((1, 3)), np.cumsum(x, axis=0)])
        out.append((c[idx[1:]] - c[idx[:-1]]) / count)
    return out[0], out[1]


def _relative_residual(x1: np.ndarray, x2: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """x1 - x2 minus its least-squares fit A x1 + c + (a step at each bin index of ``steps``),
    the steps kept in the result: the two sensors' relative scale and misalignment (0.4 % /
    0.2 % each: 0.01 rad/s at 2 rad/s in a turn) and their constant bias difference removed;
    what is left is noise plus the changes of the bias difference. Fitting the known steps
    keeps a jump from leaking into A (a 0.3 m/s^2 jump otherwise showed up again where the
    head's tilt changed)."""
    d = x1 - x2
    H = (np.arange(len(x1))[:, None] >= np.asarray(steps)[None, :]).astype(float)
    X = np.column_stack([x1, np.ones(len(x1)), H])
    coef, *_ = np.linalg.lstsq(X, d, rcond=None)
    return d - X[:, :4] @ coef[:4]


@dataclass
class BiasJumps:
    """Outcome of :func:`bias_jump_intervals`: per keyframe interval, a jump of the gyro (rad/s) or
    the accelerometer (m/s^2) bias difference, and the largest jump statistic of each."""

    gyro: np.ndarray
    accel: np.ndarray
    peak_gyro_rads: float = 0.0
    peak_accel_mps2: float = 0.0

    @property
    def any(self) -> np.ndarray:
        """Intervals with either jump."""
        return self.gyro | self.accel


def bias_jump_intervals(
    imu1: ImuStream,
    imu2: ImuStream,
    kf_t: np.ndarray,
    k_sigma: float,
    min_gyro_rads: float,
    min_accel_mps2: float,
    window_s: float = 2.0,
    bin_s: float = 0.02,
) -> BiasJumps:
    """Per keyframe interval: a jump of the two IMUs' gyro / accelerometer bias difference at its start keyframe (or its neighbours).

    Both IMUs at the body origin, averaged in ``bin_s`` bins; their difference minus the fitted
    relative scale and misalignment (:func:`_relative_residual`); the jump of its median between
    the ``window_s`` before and after each keyframe, kept where it is the largest within
    ``window_s`` and over robust ``k_sigma`` and the floor, and not within ``window_s`` of a hole
    in either IMU's stamps (:func:`in_hole`; a dropout's bins, interpolated, would read as a jump). Refitted
    with the detected jumps as steps until the detections repeat (at most 3 fits).
    """
    n_int = max(len(kf_t) - 1, 0)
    none = BiasJumps(np.zeros(n_int, dtype=bool), np.zeros(n_int, dtype=bool))
    a, b = imu_at_body_origin(imu1), imu_at_body_origin(imu2)
    edges = np.arange(max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1]), bin_s)
    n = int(round(window_s / bin_s))
    if len(edges) < 2 * n + 2 or len(kf_t) < 2:
        return none
    centres = 0.5 * (edges[1:] + edges[:-1])
    hole = in_hole(a.t, centres) | in_hole(b.t, centres)
    hole = maximum_filter1d(hole.astype(np.uint8), 11, mode="nearest") > 0  # the lever-arm term's differentiated gyro spikes at a hole's edges
    empty = hole | (np.diff(np.searchsorted(a.t, edges)) == 0) | (np.diff(np.searchsorted(b.t, edges)) == 0)
    w1, f1, w2, f2 = (fill_bins(x, empty) for x in (*_bin_means(a, edges), *_bin_means(b, edges)))
    at = np.searchsorted(centres, kf_t)
    near_hole = maximum_filter1d(hole.astype(np.uint8), 2 * n + 1, mode="nearest")[np.clip(at, 0, len(hole) - 1)] > 0
    per_window = keyframes_spanning(window_s, kf_t)
    out = []
    for x1, x2, floor in ((w1, w2, min_gyro_rads), (f1, f2, min_accel_mps2)):
        flags = np.zeros(len(kf_t), dtype=bool)
        for _ in range(3):
            jump = _median_jump(_relative_residual(x1, x2, at[flags]), at, n)
            peak = jump >= maximum_filter1d(jump, 2 * per_window + 1, mode="nearest")
            new = peak & (jump > max(k_sigma * robust_sigma(jump), floor)) & ~near_hole
            if np.array_equal(new, flags):
                break
            flags = new
        out.append((_dilate(flags[:-1]), float(jump.max())))
    return BiasJumps(gyro=out[0][0], accel=out[1][0], peak_gyro_rads=out[0][1], peak_accel_mps2=out[1][1])


def _events(flags: np.ndarray) -> list[tuple[int, int]]:
    """Runs [a, b) of consecutive True intervals."""
    edges = np.flatnonzero(np.diff(np.r_[0, flags.astype(np.int8), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _turned(imu: ImuStream, t_a: float, t_b: float) -> tuple[np.ndarray, np.ndarray]:
    """The gyro of ``imu`` (B) integrated over [t_a, t_b]: R_a_b (3,3), the body frame at ``t_b``
    in that at ``t_a``, and M = integral of R_a_t dt (3,3, s), how a constant gyro bias b (rad/s)
    turns the integrated frame: R_a_b(measured) = Exp(M b) R_a_b(true) to first order."""
    sel = (imu.t >= t_a) & (imu.t <= t_b)
    t, w = imu.t[sel], imu.gyro[sel]
    dt = np.diff(t)
    q = cumulative_quat_product(wxyz_from_rotation(Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) * dt[:, None])))
    R = rotation_from_wxyz(q).as_matrix()
    M = dt[0] * np.eye(3) + np.einsum("k,kij->ij", dt[1:], R[:-1])
    return R[-1], M


def _references(up: np.ndarray, mag: MagStream | None, hard: np.ndarray | None, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Unit reference vectors (K,3) in B at each of the two times ``ends``: the up direction ``up``
    (2,3) there and, with ``mag``, the horizontal field (hard iron ``hard`` removed, the samples
    within 0.15 s averaged); None where the field is missing at one end."""
    if mag is None or hard is None:
        return up[:1], up[1:]
    R_B_S = mag.T_B_S[:3, :3]
    refs = []
    for e, t in enumerate(ends):
        near = np.abs(mag.t - t) <= 0.15
        if not near.any():
            return None
        m_B = ((mag.field[near] - hard) @ R_B_S.T).mean(axis=0)
        h = m_B - up[e] * (m_B @ up[e])
        refs.append(np.stack([up[e], h / max(float(np.linalg.norm(h)), 1e-9)]))
    return refs[0], refs[1]


def _reference_bias(
    imus: tuple[ImuStream, ImuStream], up: np.ndarray, mag: MagStream | None, hard: np.ndarray | None, starts: np.ndarray, window_s: float
) -> np.ndarray | None:
    """Each IMU's gyro bias (2,3) rad/s against the reference vectors, least squares over windows
    [s, s + window_s] for s in ``starts`` (``up`` (S,2,3): the up direction in B at each window's
    start and end): the miss rotation delta (rad, frame at s) that takes the gyro-turned end
    references onto the start ones is -M b (:func:`_turned`); without the magnetometer only its
    part across up counts. None without a usable window."""
    rows: list[list] = [[], []]
    for t_a, up_ends in zip(starts, up):
        refs = _references(up_ends, mag, hard, np.array([t_a, t_a + window_s]))
        if refs is None:
            continue
        for i, imu in enumerate(imus):
            R, M = _turned(imu, t_a, t_a + window_s)
            rot, _ = Rotation.align_vectors(refs[0], refs[1] @ R.T)
            P = np.eye(3) if len(refs[0]) > 1 else np.eye(3) - np.outer(refs[0][0], refs[0][0])
            rows[i].append((P @ M, -P @ rot.as_rotvec()))
    if not rows[0]:
        return None
    return np.stack([np.linalg.lstsq(np.vstack([m for m, _ in r]), np.concatenate([d for _, d in r]), rcond=None)[0] for r in rows])


def attribute_bias_jumps(
    imu1: ImuStream,
    imu2: ImuStream,
    mag: MagStream | None,
    kf_t: np.ndarray,
    jumps: BiasJumps,
    window_s: float = 10.0,
    min_share: float = 0.25,
) -> tuple[BiasJumps, BiasJumps]:
    """The detected jumps of ``jumps`` split into those of IMU 1 and those of IMU 2.

    For each run of gyro-jump intervals, each IMU's gyro bias is estimated against the up
    direction and the magnetic field (:func:`_reference_bias`) over :data:`ATTRIBUTION_WINDOWS`
    windows of ``window_s`` ending 1 s before the jump and as many starting 1 s after it, giving
    the bias changes c1, c2 (rad/s). Both IMUs see the same motion and references, so the
    references' errors (a lagging up direction in turns, a disturbed field) enter c1 and c2
    alike, and c1 - c2 is the jump of the difference J: the share
    (|c1|^2 - |c2|^2) / (2 |c1 - c2|^2) = (c1 + c2) . J / (2 |J|^2) is +1/2 when IMU 1 jumped and
    -1/2 when IMU 2 did, the common error cancelling to first order. The jump goes to IMU 1 above
    ``min_share``, to IMU 2 below -``min_share``, with an accelerometer jump flagged within
    :data:`NEAR_JUMP_S`; a jump not told apart this way (no window on a side, a share near 0)
    and an accelerometer jump alone stay on both.
    """
    events = _events(jumps.gyro)
    if not events:
        return jumps, jumps
    a, b = imu_at_body_origin(imu1), imu_at_body_origin(imu2)
    one = BiasJumps(np.zeros_like(jumps.gyro), np.zeros_like(jumps.accel), jumps.peak_gyro_rads, jumps.peak_accel_mps2)
    two = BiasJumps(np.zeros_like(jumps.gyro), np.zeros_like(jumps.accel), jumps.peak_gyro_rads, jumps.peak_accel_mps2)
    taken = np.zeros_like(jumps.accel)
    hard = None
    if mag is not None and len(mag.t) > 10:
        hard = hard_iron_fit(mag.field, up_in_body(imu1, mag.t) @ mag.T_B_S[:3, :3])
    t0, t1 = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    offsets = np.arange(ATTRIBUTION_WINDOWS) * 0.5 * window_s
    for lo, hi in events:
        before = float(kf_t[lo]) - 1.0 - window_s - offsets
        after = float(kf_t[hi]) + 1.0 + offsets
        before, after = before[before >= t0], after[after + window_s <= t1]
        starts = np.concatenate([before, after])
        times = np.concatenate([starts, starts + window_s])
        up = up_in_body(a, times) + up_in_body(b, times)  # one filter pass per IMU for every window's start and end
        up = (up / np.linalg.norm(up, axis=1, keepdims=True)).reshape(2, -1, 3).swapaxes(0, 1)
        bias_before = _reference_bias((a, b), up[: len(before)], mag, hard, before, window_s)
        bias_after = _reference_bias((a, b), up[len(before) :], mag, hard, after, window_s)
        target = None
        if bias_before is not None and bias_after is not None:
            c1, c2 = bias_after - bias_before
            share = (c1 @ c1 - c2 @ c2) / max(2.0 * float((c1 - c2) @ (c1 - c2)), 1e-12)
            target = one if share > min_share else two if share < -min_share else None
        near = jumps.accel & (np.abs(kf_t[:-1] - 0.5 * (kf_t[lo] + kf_t[hi])) <= NEAR_JUMP_S)
        for dest in (one, two) if target is None else (target,):
            dest.gyro[lo:hi] = True
            if target is not None:
                dest.accel |= near
                taken |= near
    rest = jumps.accel & ~taken
    one.accel |= rest
    two.accel |= rest
    return one, two


def fill_bins(x: np.ndarray, empty: np.ndarray) -> np.ndarray:
    """Bin means (N,3) with the ``empty`` bins linearly interpolated from the others (the relative fit must not see a hole's zeros)."""
    if not empty.any() or empty.all():
        return x
    i = np.arange(len(x))
    return np.column_stack([np.interp(i, i[~empty], x[~empty, c]) for c in range(x.shape[1])])


def in_hole(t: np.ndarray, query: np.ndarray, gap_factor: float = 3.0) -> np.ndarray:
    """Boolean per ``query`` time (s): inside a hole of the stamps ``t`` longer than ``gap_factor`` median periods."""
    if len(t) < 2:
        return np.ones(len(query), dtype=bool)
    holes, _ = _holes(t, gap_factor)
    i = np.searchsorted(t, query, side="right") - 1
    return np.isin(i, holes) | (query < t[0]) | (query > t[-1])


def gap_intervals(t: np.ndarray, kf_t: np.ndarray, gap_factor: float = 3.0) -> np.ndarray:
    """Boolean per keyframe interval: it overlaps a hole in the stamps ``t`` longer than ``gap_factor`` median periods."""
    out = np.zeros(max(len(kf_t) - 1, 0), dtype=bool)
    if len(t) < 2:
        return out
    holes, period = _holes(t, gap_factor)
    for i in holes:
        out |= (kf_t[:-1] < t[i + 1]) & (kf_t[1:] > t[i])
    out |= kf_t[1:] > t[-1] + gap_factor * period
    out |= kf_t[:-1] < t[0] - gap_factor * period
    return out


def _holes(t: np.ndarray, gap_factor: float) -> tuple[np.ndarray, float]:
    """Indices i of the stamps ``t`` (at least 2) followed by a hole (t[i+1] - t[i] over ``gap_factor`` median periods), and that median period (s)."""
    d = np.diff(t)
    period = float(np.median(d))
    return np.flatnonzero(d > gap_factor * period), period


def fill_gaps(kf_t: np.ndarray, hz: float) -> np.ndarray:
    """Keyframe times with uniform ones (every 1/hz s) inserted where consecutive ones are over 1.5/hz apart."""
    if len(kf_t) < 2:
        return kf_t
    parts = [kf_t[:1]]
    for a, b in zip(kf_t[:-1], kf_t[1:]):
        if b - a > 1.5 / hz:
            n = int(round((b - a) * hz))
            parts.append(a + (b - a) * np.arange(1, n) / n)
        parts.append(np.array([b]))
    return np.concatenate(parts)
