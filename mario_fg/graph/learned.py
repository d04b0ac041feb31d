"""Learned measurements in the graph: each backbone's outputs as its factor at the keyframes.

Inputs come from the 200 Hz network streams with the estimated attitude (orientation
smoother, or the gyro without a magnetometer), never ground truth. Keyframe k sits on grid
sample e_k. Per backbone (``MEASUREMENT_KIND``), one measurement per keyframe j:

* tlio / eqnio, ``displacement``: the 200-sample window ending at e_j; d_hat = p_j - p_i in the
  heading frame H_i of keyframe i, 1 s earlier (m): ``factors.displacement_factor(X_i, X_j)``.
  EqNIO's covariance is rotated by its canonical yaw: R_z(phi) diag(sigma^2) R_z(phi)^T.
* ronin, ``heading_velocity``: the 200-sample window ending at e_j; v_hat = R_z(theta_j)^T v_j
  (m/s, at the window's last sample): ``factors.heading_velocity_factor(X_j, V_j)``.
* airio, ``body_velocity``: a 1000-sample window with an output step (every 9 samples) on e_j,
  as central as the recording allows; v_hat = R_j^T v_j (m/s): ``factors.body_velocity_factor``.

Covariance = network variance exp(2 log sigma) x a per-model variance scale from
``weights/calibration.json`` (``scripts/calibrate_learned.py``): the NEES scale of single
measurements times the overlap factor max(1, tau x keyframe_hz), tau the integrated
autocorrelation time (s) of the normalised errors of consecutive, overlapping windows.
Without an entry the scale falls back to the uncalibrated overlap factor, with a warning.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from math import erf
from pathlib import Path

import numpy as np
from gtsam.symbol_shorthand import V, X
from scipy.stats import chi2

import factors

from mario_fg.data.recording import Recording
from mario_fg.data.resample import common_span
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import NavState
from mario_fg.geometry import heading, rot_z
from mario_fg.graph.builder import ClassicalGraph
from mario_fg.nets.features import AIRIO_STEP, RATE_HZ, Streams, recording_streams
from mario_fg.nets.inference import AIRIO_OUTPUTS, WINDOW, run_windows
from mario_fg.nets.registry import WEIGHTS_DIR, load_checkpoint, load_model

MEASUREMENT_KIND = {"tlio": "displacement", "eqnio": "displacement", "ronin": "heading_velocity", "airio": "body_velocity"}
"""Backbone -> the factor its output enters as (see module docstring)."""
DISPLACEMENT_BACKBONES = tuple(a for a, k in MEASUREMENT_KIND.items() if k == "displacement")
CALIBRATION_FILE = WEIGHTS_DIR / "calibration.json"
FALLBACK_CORRELATION_S = 1.0
"""Uncalibrated overlap: errors assumed correlated over one second of keyframes."""


@dataclass
class LearnedMeasurements:
    """One model's measurements: keyframe pairs (i, j) (i = j for velocities), mean (K,3),
    network covariance (K,3,3) before calibration, truth (K,3) from the streams' ground truth."""

    kind: str
    pairs: list[tuple[int, int]]
    mean: np.ndarray
    cov: np.ndarray
    truth: np.ndarray


@dataclass(frozen=True)
class Calibration:
    """Variance calibration of one model: NEES scale and error correlation time (s)."""

    nees_scale: float = 1.0
    correlation_s: float = FALLBACK_CORRELATION_S

    def variance_scale(self, keyframe_hz: float) -> float:
        """Factor on the network variance at ``keyframe_hz``: NEES scale x overlap factor."""
        return self.nees_scale * max(1.0, self.correlation_s * keyframe_hz)


def calibration_entry(name: str, path: Path = CALIBRATION_FILE) -> dict | None:
    """The entry ``name`` of ``calibration.json``, or None with a warning (fallbacks apply)."""
    entries = json.loads(path.read_text()).get("models", {}) if path.exists() else {}
    if name not in entries:
        warnings.warn(f"{path.name} has no entry for '{name}': using uncalibrated defaults", stacklevel=3)
        return None
    return entries[name]


def load_calibration(model_name: str, path: Path = CALIBRATION_FILE) -> Calibration:
    """The model's variance calibration; the uncalibrated overlap factor (warning) without an entry."""
    e = calibration_entry(model_name, path)
    return Calibration() if e is None else Calibration(nees_scale=float(e["nees_scale"]), correlation_s=float(e["correlation_s"]))


SIGMA_PROBS = {k: float(erf(k / np.sqrt(2.0))) for k in (1, 2, 3)}
"""Probability mass within k sigma of a 1-D Gaussian: the k-sigma coverage levels."""


def nees(err: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared e^T Sigma^-1 e per measurement; err (K,d), cov (K,d,d)."""
    return np.einsum("ki,ki->k", err, np.linalg.solve(cov, err[..., None])[..., 0])


def coverage(nees_values: np.ndarray, dim: int) -> dict[str, float]:
    """Fraction of measurements inside the 1/2/3-sigma ellipsoids (chi-square quantiles of ``dim``)."""
    return {f"{k}sigma": float(np.mean(nees_values <= chi2.ppf(p, dim))) for k, p in SIGMA_PROBS.items()}


def correlation_time(whitened: list[np.ndarray], max_lag: int) -> float:
    """Integrated autocorrelation time (in samples, >= 1) of per-sequence whitened errors (T_s, d):
    1 + 2 sum of the pooled lag-k autocorrelations, summed until the first that is <= 0."""
    tau = 1.0
    for k in range(1, max_lag + 1):
        num = sum(float(np.sum(w[k:] * w[:-k])) for w in whitened if len(w) > k)
        den = sum(float(np.sum(w[k:] ** 2 + w[:-k] ** 2)) / 2.0 for w in whitened if len(w) > k)
        rho = num / den if den > 0 else 0.0
        if rho <= 0:
            break
        tau += 2.0 * rho
    return tau


def fit_calibration(errors: list[np.ndarray], covs: list[np.ndarray], keyframe_hz: float, max_lag: int) -> Calibration:
    """Calibration from per-recording errors (T,d) and network covariances (T,d,d) of consecutive
    keyframes: NEES scale = mean NEES / d, correlation time of the whitened errors (s)."""
    dim = errors[0].shape[1]
    scale = float(np.mean(np.concatenate([nees(e, c) for e, c in zip(errors, covs)]))) / dim
    whitened = [np.linalg.solve(np.linalg.cholesky(c * scale), e[..., None])[..., 0] for e, c in zip(errors, covs)]
    return Calibration(nees_scale=scale, correlation_s=correlation_time(whitened, max_lag) / keyframe_hz)


def model_arch(model_name: str) -> tuple[str, str, bool]:
    """(arch, sensors, remove_gravity) of a shipped model or checkpoint."""
    cfg = load_checkpoint(model_name)["config"]
    return cfg["model"]["arch"], cfg["model"]["sensors"], bool(cfg["data"]["remove_gravity"])


def keyframe_samples(kf_t: np.ndarray, rec: Recording) -> np.ndarray:
    """Index of each keyframe time on the 200 Hz network grid."""
    return np.rint((kf_t - common_span(rec)[0]) * RATE_HZ).astype(int)


def _windows(arch: str, ends: np.ndarray, n: int, lag: int) -> tuple[list[tuple[int, int]], list[int], list[int]]:
    """Keyframe pairs, window starts and output step (AirIO) of every usable keyframe."""
    length = WINDOW[arch]
    pairs, starts, steps = [], [], []
    for j, e in enumerate(ends):
        if arch == "airio":
            lo, hi = max(0, int(np.ceil((e + length - n) / AIRIO_STEP))), min(AIRIO_OUTPUTS - 1, e // AIRIO_STEP)
            if lo > hi:
                continue
            m = int(np.clip(AIRIO_OUTPUTS // 2, lo, hi))
            pairs.append((j, j))
            starts.append(int(e) - AIRIO_STEP * m)
            steps.append(m)
            continue
        first = j - lag if MEASUREMENT_KIND[arch] == "displacement" else j
        if first < 0 or e - length + 1 < 1 or e >= n:
            continue
        pairs.append((first, j))
        starts.append(int(e) - length + 1)
    return pairs, starts, steps


def learned_measurements(st: Streams, ends: np.ndarray, model_name: str, keyframe_hz: float) -> LearnedMeasurements:
    """Measurements of ``model_name`` at keyframes on grid samples ``ends`` (see module docstring)."""
    arch, sensors, remove_gravity = model_arch(model_name)
    if arch not in MEASUREMENT_KIND:
        raise InputError(f"model '{model_name}' is a {arch}; learned factors need one of {', '.join(MEASUREMENT_KIND)}")
    kind = MEASUREMENT_KIND[arch]
    lag = int(round(WINDOW[arch] / RATE_HZ * keyframe_hz))
    pairs, starts, steps = _windows(arch, ends, len(st), lag)
    if not pairs:
        return LearnedMeasurements(kind, [], np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)))
    out = {k: v.astype(np.float64) for k, v in run_windows(load_model(model_name), st, arch, sensors, starts, WINDOW[arch], remove_gravity).items()}
    mean, var = out["mean"], np.exp(2.0 * out["logstd"])
    if arch == "airio":
        rows = np.arange(len(steps))
        mean, var = mean[rows, steps], var[rows, steps]
    cov = var[:, :, None] * np.eye(3)
    if "yaw" in out:
        Rz = rot_z(out["yaw"].reshape(-1))
        cov = Rz @ cov @ np.swapaxes(Rz, 1, 2)
    e_i = np.array([ends[i] for i, _ in pairs])
    e_j = np.array([ends[j] for _, j in pairs])
    if kind == "displacement":
        truth = np.einsum("kji,kj->ki", rot_z(heading(st.R_gt[e_i])), st.p[e_j] - st.p[e_i])
    elif kind == "heading_velocity":
        truth = np.einsum("kji,kj->ki", rot_z(heading(st.R_gt[e_j])), st.v[e_j])
    else:
        truth = np.einsum("kji,kj->ki", st.R_gt[e_j], st.v[e_j])
    return LearnedMeasurements(kind, pairs, mean, cov, truth)


def network_streams(rec: Recording, start: NavState) -> Streams:
    """The 200 Hz network streams of ``rec`` with the test-time attitude (never ground truth)."""
    return recording_streams(rec, "orient" if rec.mag is not None else "gyro", q0=start.q)


UNINFORMATIVE_SIGMA = 100.0
"""Sigma (m or m/s) given to a measurement component that is left to other sensors."""


def without_vertical(cov: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Covariances (K,3,3) with the component along ``up`` (K,3), the world vertical in each
    measurement's frame, made uninformative: Sigma + s^2 u u^T, whose information is that of the
    measurement with its vertical part marginalised out (the horizontal information is kept, the
    correlations with the vertical included)."""
    u = up / np.linalg.norm(up, axis=1, keepdims=True)
    return cov + UNINFORMATIVE_SIGMA**2 * np.einsum("ki,kj->kij", u, u)


def measurement_up(meas: LearnedMeasurements, st: Streams, ends: np.ndarray) -> np.ndarray:
    """The world vertical (K,3) in each measurement's frame: e_z in the heading frames, R_j^T e_z
    (estimated attitude at the keyframe's grid sample) for body-frame velocities."""
    if meas.kind != "body_velocity":
        return np.tile([0.0, 0.0, 1.0], (len(meas.pairs), 1))
    return st.R[np.array([ends[j] for _, j in meas.pairs]), 2, :]


def add_measurements(cg: ClassicalGraph, meas: LearnedMeasurements, variance_scale: float = 1.0) -> int:
    """Add one factor per measurement (its kind's factor, covariance x ``variance_scale``); returns how many."""
    for (i, j), z, cov in zip(meas.pairs, meas.mean, meas.cov * variance_scale):
        if meas.kind == "displacement":
            cg.interval_factors[j - 1].append(cg.batches.displacement(cg.graph, X(i), X(j), z, cov))
            continue
        make = cg.batches.heading_velocity if meas.kind == "heading_velocity" else cg.batches.body_velocity
        cg.keyframe_factors[j].append(make(cg.graph, X(j), V(j), z, cov))
    return len(meas.pairs)


def add_learned_factors(
    cg: ClassicalGraph,
    rec: Recording,
    start: NavState,
    model_name: str,
    keyframe_hz: float,
    st: Streams | None = None,
    calibration_file: Path = CALIBRATION_FILE,
) -> int:
    """Add the learned factor of ``model_name``, calibrated by its entry in ``calibration_file``
    (default: the shipped ``calibration.json``), at every usable keyframe; returns how many.

    With the barometer in the graph (``cg.learned_vertical`` False) the measurements' vertical
    component is left to it (:func:`without_vertical`): the networks' vertical is biased (about
    -2.5 cm per 1 s window on simulated walks) and, many factors against one baro stream, it
    moved the baro bias instead of the altitude. A pressure drift (weather front) is taken out of
    the barometer before its factors read it (``graph.builder.baro_without_drift``).
    """
    st = network_streams(rec, start) if st is None else st
    ends = keyframe_samples(cg.kf_t, rec)
    meas = learned_measurements(st, ends, model_name, keyframe_hz)
    if not cg.learned_vertical and meas.pairs:
        meas.cov = without_vertical(meas.cov, measurement_up(meas, st, ends))
    return add_measurements(cg, meas, load_calibration(model_name, calibration_file).variance_scale(keyframe_hz))

