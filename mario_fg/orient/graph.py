"""The orientation factor graph: Rot3 keyframes R_W_B (ENU), one constant gyro bias.

Factors: gtsam ``AHRSFactor`` (gyro preintegration) between consecutive keyframes; a prior on
the bias; ``AttitudeFactorRot3`` (body-frame specific-force direction ↦ world +Z, Huber)
and the magnetometer heading factor of :mod:`factors.orientation` (Cauchy) at keyframes,
linearised in one batch (``factors.batched``). Solved with Levenberg–Marquardt
(``mario_fg.solver``; Cholesky, QR when Cholesky fails).
"""

from __future__ import annotations

import itertools

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, R

from factors.batched import FactorBatches
from mario_fg.orient.config import OrientConfig
from mario_fg.solver import levenberg_marquardt

GAUGE_SIGMA = 10.0
"""Std (rad) of the prior on the first keyframe: fixes the heading gauge, nothing else."""


def preintegrate(
    gyr: np.ndarray, dt: np.ndarray, idx: np.ndarray, bias: np.ndarray, density: float, scale_error: float
) -> list[gtsam.PreintegratedAhrsMeasurements]:
    """gtsam ``PreintegratedAhrsMeasurements`` for every keyframe interval (gyro in rad/s; the
    step from sample i to i+1 uses gyr[i+1], as in :mod:`mario_fg.orient.integration`).

    Covariance: white noise ``density`` rad/(s·√Hz), plus (``scale_error`` · rotated angle)² on
    every axis for errors proportional to the rotation, spread evenly over the interval."""
    step_angle = np.linalg.norm(gyr[1:] - bias, axis=1) * dt[:-1]
    cum = np.concatenate([[0.0], np.cumsum(step_angle)])
    duration = np.concatenate([[0.0], np.cumsum(dt[:-1])])
    out = []
    for a, b in itertools.pairwise(idx):
        angle = cum[b] - cum[a]
        params = gtsam.PreintegratedRotationParams()
        params.setGyroscopeCovariance(np.eye(3) * (density**2 + (scale_error * angle) ** 2 / (duration[b] - duration[a])))
        pim = gtsam.PreintegratedAhrsMeasurements(params, bias)
        for i in range(a, b):
            pim.integrateMeasurement(gyr[i + 1], float(dt[i]))
        out.append(pim)
    return out


def build_graph(
    pims: list,
    R0: np.ndarray,
    bias0: np.ndarray,
    bias_sigma: float,
    acc_kf: np.ndarray,
    acc_ok: np.ndarray,
    gravity: float,
    mag_kf: np.ndarray,
    mag_dip: float,
    mag_ok: np.ndarray,
    cfg: OrientConfig,
) -> tuple[gtsam.NonlinearFactorGraph, FactorBatches]:
    """Graph over keyframes 0..len(pims), and its magnetometer heading factors as a batch
    (``factors.batched``: the solver evaluates them in one vectorised call, not one by one).

    ``acc_kf`` (n_keyframes,3) body-frame specific force, m/s²; ``mag_kf`` (n_intervals,3)
    body-frame field, attached to each interval's first keyframe; ``acc_ok``/``mag_ok`` select
    the factors. ``R0`` (3,3) anchors keyframe 0 with a negligible prior (``GAUGE_SIGMA``) so
    the system stays solvable when no magnetometer factor survives the gating. ``mag_dip``
    (rad, negative = down) is the Earth field's dip, used by the "direction" model only.
    """
    g = gtsam.NonlinearFactorGraph()
    batches = FactorBatches()
    g.add(gtsam.PriorFactorRot3(R(0), gtsam.Rot3(R0), gtsam.noiseModel.Isotropic.Sigma(3, GAUGE_SIGMA)))
    g.add(gtsam.PriorFactorVector(B(0), bias0, gtsam.noiseModel.Isotropic.Sigma(3, bias_sigma)))
    for k, pim in enumerate(pims):
        g.add(gtsam.AHRSFactor(R(k), R(k + 1), B(0), pim))
    up = gtsam.Unit3(np.array([0.0, 0.0, 1.0]))
    huber = gtsam.noiseModel.mEstimator.Huber.Create(cfg.acc_huber_k)
    dev = np.abs(np.linalg.norm(acc_kf, axis=1) - gravity)
    sig = np.sqrt(cfg.acc_sigma**2 + (cfg.acc_sigma_per_deviation * dev) ** 2)
    for k in np.flatnonzero(acc_ok):
        noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Isotropic.Sigma(2, float(sig[k])))
        g.add(gtsam.AttitudeFactorRot3(R(int(k)), up, noise, gtsam.Unit3(acc_kf[k])))
    cauchy = gtsam.noiseModel.mEstimator.Cauchy.Create(cfg.mag_cauchy_k)
    if cfg.mag_model == "heading":
        for k in np.flatnonzero(mag_ok):
            batches.mag_heading(g, R(int(k)), mag_kf[k], cfg.mag_sigma, "cauchy", cfg.mag_cauchy_k)
    elif cfg.mag_model == "direction":
        mag_noise = gtsam.noiseModel.Robust.Create(cauchy, gtsam.noiseModel.Isotropic.Sigma(2, cfg.mag_sigma))
        ref = gtsam.Unit3(np.array([0.0, np.cos(mag_dip), np.sin(mag_dip)]))
        for k in np.flatnonzero(mag_ok):
            g.add(gtsam.AttitudeFactorRot3(R(int(k)), ref, mag_noise, gtsam.Unit3(mag_kf[k])))
    else:
        raise ValueError(f"unknown mag_model {cfg.mag_model!r}")
    return g, batches


def solve(
    graph: gtsam.NonlinearFactorGraph,
    R_init: np.ndarray,
    bias_init: np.ndarray,
    max_iterations: int,
    rel_tol: float = 1e-6,
    batched: FactorBatches | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Batch Levenberg-Marquardt from the initial keyframe rotations (n,3,3) and bias (3,);
    returns both refined.

    Uses :func:`mario_fg.solver.levenberg_marquardt` (a hand loop in the calling thread:
    gtsam's optimisers call the Python factors from worker threads, ~25x slower here).
    """
    values = gtsam.Values()
    for k, Rk in enumerate(R_init):
        values.insert(R(k), gtsam.Rot3(Rk))
    values.insert(B(0), np.asarray(bias_init, dtype=np.float64))
    values = levenberg_marquardt(graph, values, max_iterations, rel_tol, batched=batched)
    Rs = np.stack([values.atRot3(R(k)).matrix() for k in range(len(R_init))])
    return Rs, np.asarray(values.atVector(B(0)), dtype=np.float64)
