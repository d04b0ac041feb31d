"""Offline orientation from gyro + accelerometer + magnetometer with a batch factor graph.

Pipeline: at-rest gyro bias → keyframe vectors → gyro dead reckoning from a TRIAD start →
passes of (gate magnetometer keyframes against the robust Earth field at the current estimate,
build the graph, solve) with tightening heading gates → per-sample orientation by blending the
gyro propagated forward and backward from the neighbouring keyframes.
Output frames: R_W_B with W = ENU (Y = magnetic north), B = IMU frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from mario_fg.geometry import wxyz_from_rotation
from mario_fg.orient.config import OrientConfig
from mario_fg.orient.graph import build_graph, preintegrate, solve
from mario_fg.orient.integration import (
    dead_reckon,
    interpolate_samples,
    interval_deltas,
    keyframe_indices,
)
from mario_fg.orient.measurements import (
    field_in_world,
    gravity_vectors,
    keyframe_means,
    mag_accept,
    rest_mask,
)


@dataclass(frozen=True)
class OrientationResult:
    """Smoother output (W = ENU, B = IMU frame).

    ``quat_wxyz`` (N,4) R_W_B per IMU sample; ``keyframe_index`` (K,) sample indices of the
    keyframes; ``keyframe_R`` (K,3,3) their R_W_B; ``gyro_bias`` (3,) rad/s; ``mag_used``
    (K−1,) which keyframe intervals kept a magnetometer factor in the last pass; ``acc_used``
    (K,) which keyframes kept a gravity factor.
    """

    quat_wxyz: np.ndarray
    keyframe_index: np.ndarray
    keyframe_R: np.ndarray
    gyro_bias: np.ndarray
    mag_used: np.ndarray
    acc_used: np.ndarray


def triad(up_B: np.ndarray, mag_B: np.ndarray) -> np.ndarray:
    """R_W_B (ENU) from the body-frame up direction (accelerometer at rest) and the field."""
    u = up_B / np.linalg.norm(up_B)
    e = np.cross(mag_B, u)
    e /= np.linalg.norm(e)
    n = np.cross(u, e)
    return np.stack([e, n, u])


def _check_inputs(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray) -> None:
    n = len(t)
    if n < 2:
        raise ValueError("need at least 2 samples")
    for name, a in (("gyr", gyr), ("acc", acc), ("mag", mag)):
        if a.shape != (n, 3):
            raise ValueError(f"{name} must have shape ({n}, 3), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains non-finite values")
    if not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")


def smooth_orientation(
    t: np.ndarray,
    gyr: np.ndarray,
    acc: np.ndarray,
    mag: np.ndarray,
    config: OrientConfig | None = None,
    progress: bool = False,
) -> OrientationResult:
    """Run the smoother. ``t`` (N,) s, ``gyr`` rad/s, ``acc`` m/s², ``mag`` any unit (µT), all
    (N,3) in the IMU frame and sampled together."""
    cfg = config or OrientConfig()
    t = np.asarray(t, dtype=np.float64)
    gyr, acc, mag = (np.asarray(a, dtype=np.float64) for a in (gyr, acc, mag))
    _check_inputs(t, gyr, acc, mag)
    dt = np.append(np.diff(t), 0.0)
    rate = 1.0 / float(np.median(dt[:-1]))

    rest = rest_mask(gyr, acc, rate, cfg.rest_gyro_max, cfg.rest_acc_std_max)
    if rest.sum() >= max(round(cfg.rest_min_s * rate), 1):
        bias0 = gyr[rest].mean(axis=0)
        bias_sigma = cfg.gyro_bias_rest_sigma
        gravity = float(np.median(np.linalg.norm(acc[rest], axis=1)))
    else:
        bias0 = np.zeros(3)
        bias_sigma = cfg.gyro_bias_sigma
        gravity = float(np.median(np.linalg.norm(acc, axis=1)))

    step = max(1, round(cfg.keyframe_period_s * rate))
    idx = keyframe_indices(len(t), step)
    D0 = interval_deltas(gyr, dt, idx, bias0)
    mag_kf = keyframe_means(mag, D0, idx)
    R_kf = dead_reckon(triad(keyframe_means(acc, D0, idx)[0], mag_kf[0]), D0, idx)
    bias = bias0
    D = D0
    acc_window = round(cfg.acc_window_s * rate)
    pims = preintegrate(gyr, dt, idx, bias0, cfg.gyro_noise_density, cfg.gyro_scale_error)

    dilate_n = round(cfg.mag_dilate_s / (step / rate))
    mag_ok = np.zeros(len(mag_kf), dtype=bool)
    acc_ok = np.zeros(len(idx), dtype=bool)
    for gate in tqdm(cfg.mag_heading_gates, desc="orientation passes", disable=not progress):
        R_samples = interpolate_samples(R_kf, D, idx).as_matrix()
        acc_kf = gravity_vectors(R_samples, R_kf, acc, idx, acc_window)
        acc_ok = np.abs(np.linalg.norm(acc_kf, axis=1) - gravity) < cfg.acc_gate
        mag_ok = mag_accept(R_kf[:-1], mag_kf, cfg.mag_norm_gate, cfg.mag_dip_gate, gate, dilate_n)
        _, dip, _ = field_in_world(R_kf[:-1][mag_ok], mag_kf[mag_ok])
        mag_ref = float(np.median(dip)) if mag_ok.any() else 0.0
        graph, batches = build_graph(pims, R_kf[0], bias0, bias_sigma, acc_kf, acc_ok, gravity, mag_kf, mag_ref, mag_ok, cfg)
        R_kf, bias = solve(graph, R_kf, bias, cfg.max_iterations, batched=batches)
        D = interval_deltas(gyr, dt, idx, bias)

    rot = interpolate_samples(R_kf, D, idx)
    return OrientationResult(
        quat_wxyz=wxyz_from_rotation(rot),
        keyframe_index=idx,
        keyframe_R=R_kf,
        gyro_bias=bias,
        mag_used=mag_ok,
        acc_used=acc_ok,
    )


def estimate_orientation(
    t: np.ndarray, gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray, config: OrientConfig | None = None
) -> np.ndarray:
    """(N,4) quaternions w,x,y,z of the IMU w.r.t. ENU (magnetic north) at every sample."""
    return smooth_orientation(t, gyr, acc, mag, config).quat_wxyz
