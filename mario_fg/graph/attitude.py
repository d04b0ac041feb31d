"""AHRS attitude priors for the classical graph: the IMU + magnetometer orientation smoother
(``mario_fg.orient``, the BROAD-validated estimator) as loose rotation priors on keyframe poses.

Without velocity aiding the IMU-only graph leaves tilt and gyro bias free to trade against
unpenalised velocity, and the magnetometer factors alone did not bound the heading on 20-min
simulated walks (``results/classical_benchmark.md``). The orientation smoother uses the
accelerometer as a gravity reference and the magnetometer for heading, so its attitude bounds
both. Loosely coupled: the smoother has seen the same gyro, so the priors are spaced
``attitude_prior_every_s`` apart with ``attitude_prior_sigma_deg`` each; their errors are
correlated over seconds, which the spacing and the sigma absorb rather than model.

Factor: ``gtsam.PriorFactorPose3`` with sigmas (sigma_rot x 3 rad, 1e6 x 3 m): a built-in
rotation-only prior (on the right-perturbation tangent of the pose).
"""

from __future__ import annotations

from dataclasses import replace

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from mario_fg.data.recording import Recording
from mario_fg.data.resample import common_span, resample
from mario_fg.estimate.strapdown import NavState
from mario_fg.graph.gating import keyframes_spanning

FREE_TRANSLATION_SIGMA_M = 1e6


def attitude_at(rec: Recording, start: NavState, t: np.ndarray, source: str = "orient", R_200hz: np.ndarray | None = None) -> np.ndarray:
    """(n, 3, 3) R_W_B of the attitude estimate ``source`` at times ``t`` (s), anchored to ``start.q``:
    ``orient`` (the orientation smoother, IMU + magnetometer) or ``imu`` (the primary IMU's
    complementary filter, gyro + accelerometer; ``nets.features.estimated_attitude``), computed on
    the 200 Hz grid of the streams the source reads (never the recording's ground truth).

    ``R_200hz``: that attitude on the network grid (``nets.features.recording_streams(...).R``,
    over the span common to all of ``rec``'s streams) if the caller already has it, else computed.
    """
    from mario_fg.nets.features import RATE_HZ, estimated_attitude

    if R_200hz is None:
        rec = replace(rec, imu2=None, baro=None, mag=rec.mag if source == "orient" else None, ground_truth=None)  # what the source reads
        rs = resample(rec, RATE_HZ)
        R_200hz = estimated_attitude(source, rs.t, rs.imu.gyro, rs.imu.accel, rs.mag, None, start.q)
    R = R_200hz
    idx = np.clip(np.rint((t - common_span(rec)[0]) * RATE_HZ).astype(int), 0, len(R) - 1)
    return R[idx]


def attitude_prior_keyframes(kf_t: np.ndarray, every_s: float) -> np.ndarray:
    """Indices of the keyframes that get a prior: about one per ``every_s`` seconds, never keyframe 0."""
    step = keyframes_spanning(every_s, kf_t)
    return np.arange(step, len(kf_t), step)


def attitude_prior_factors(
    rec: Recording, start: NavState, kf_t: np.ndarray, sigma_deg: float, every_s: float, R_200hz: np.ndarray | None = None
) -> list[tuple[int, gtsam.NonlinearFactor]]:
    """(keyframe index, rotation prior) pairs from the orientation smoother (``R_200hz``: see :func:`attitude_at`)."""
    ks = attitude_prior_keyframes(kf_t, every_s)
    if len(ks) == 0:
        return []
    R = attitude_at(rec, start, kf_t[ks], "orient", R_200hz)
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.r_[[np.radians(sigma_deg)] * 3, [FREE_TRANSLATION_SIGMA_M] * 3])
    return [(int(k), gtsam.PriorFactorPose3(X(int(k)), gtsam.Pose3(gtsam.Rot3(Rk), np.zeros(3)), noise)) for k, Rk in zip(ks, R)]
