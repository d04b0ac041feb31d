"""Time alignment and resampling of all streams to one uniform grid (200 Hz for the networks).

The grid spans the interval every present stream covers, t_k = t_start + k / rate.
IMU angular rate and specific force are interpolated linearly; when the IMU is faster
than the grid, a centred box filter about one grid step wide (odd, so it adds no delay)
is applied first
(anti-aliasing: without it, 1 kHz white noise folds into the 200 Hz band unaveraged).
Magnetometer field and pressure are interpolated linearly. Ground truth is sampled on
the same grid (positions/velocities linearly, orientations by slerp, joints per joint,
activity labels by the nearest sample).

Vectors are rotated into the body frame B (rotation part of T_B_S only: the
accelerometer keeps the lever-arm terms it physically measures) unless ``frame="sensor"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Slerp

from mario_fg.data.recording import ImuStream, LowerBodyPose, Recording
from mario_fg.errors import InputError
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation

NETWORK_RATE_HZ = 200.0


@dataclass
class ResampledImu:
    """One IMU on the grid: gyro (N,3) rad/s, accel (N,3) m/s^2, in ``frame``."""

    gyro: np.ndarray
    accel: np.ndarray


@dataclass
class Resampled:
    """All streams of a recording on the grid ``t`` (s). Absent streams are ``None``."""

    t: np.ndarray
    rate_hz: float
    frame: str
    imu: ResampledImu
    imu2: ResampledImu | None = None
    mag: np.ndarray | None = None
    pressure: np.ndarray | None = None
    gt_p: np.ndarray | None = None
    gt_q: np.ndarray | None = None
    gt_v: np.ndarray | None = None
    lower_body: LowerBodyPose | None = None
    activity: np.ndarray | None = None


def interp_columns(t_new: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``x`` (N,) or (N,D) sampled at ``t``."""
    if x.ndim == 1:
        return np.interp(t_new, t, x)
    return np.column_stack([np.interp(t_new, t, x[:, k]) for k in range(x.shape[1])])


def slerp(t_new: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Slerp of (N,4) wxyz quaternions sampled at ``t`` onto ``t_new`` (inside the span)."""
    return wxyz_from_rotation(Slerp(t, rotation_from_wxyz(q))(t_new))


def _imu_on_grid(s: ImuStream, grid: np.ndarray, rate_hz: float, frame: str) -> ResampledImu:
    width = 2 * int(round(s.rate_hz / rate_hz) // 2) + 1
    gyro, accel = s.gyro, s.accel
    if width > 1:
        gyro = uniform_filter1d(gyro, size=width, axis=0, mode="nearest")
        accel = uniform_filter1d(accel, size=width, axis=0, mode="nearest")
    gyro = interp_columns(grid, s.t, gyro)
    accel = interp_columns(grid, s.t, accel)
    if frame == "body":
        R = s.T_B_S[:3, :3]
        gyro, accel = gyro @ R.T, accel @ R.T
    return ResampledImu(gyro=gyro, accel=accel)


def _lower_body_on_grid(lb: LowerBodyPose, grid: np.ndarray) -> LowerBodyPose:
    pos = np.stack([interp_columns(grid, lb.t, lb.joint_pos[:, j]) for j in range(lb.joint_pos.shape[1])], axis=1)
    rot = np.stack([slerp(grid, lb.t, lb.joint_rot[:, j]) for j in range(lb.joint_rot.shape[1])], axis=1)
    return LowerBodyPose(t=grid, joint_pos=pos, joint_rot=rot)


def common_span(rec: Recording) -> tuple[float, float]:
    """(start, end) in s covered by every stream present (and the ground truth, if any)."""
    spans = [(s.t[0], s.t[-1]) for s in rec.streams().values()]
    gt = rec.ground_truth
    if gt is not None:
        spans.append((gt.t[0], gt.t[-1]))
        if gt.lower_body is not None:
            spans.append((gt.lower_body.t[0], gt.lower_body.t[-1]))
    return max(a for a, _ in spans), min(b for _, b in spans)


def resample(rec: Recording, rate_hz: float = NETWORK_RATE_HZ, frame: str = "body") -> Resampled:
    """Every stream of ``rec`` on a uniform ``rate_hz`` grid over their common span."""
    if frame not in ("body", "sensor"):
        raise ValueError(f"frame must be 'body' or 'sensor', got {frame!r}")
    start, end = common_span(rec)
    if end - start < 1.0 / rate_hz:
        raise InputError(f"streams overlap for only {max(end - start, 0.0):.3f} s; nothing to resample")
    grid = start + np.arange(int(np.floor((end - start) * rate_hz + 1e-9)) + 1) / rate_hz
    out = Resampled(t=grid, rate_hz=rate_hz, frame=frame, imu=_imu_on_grid(rec.imu, grid, rate_hz, frame))
    if rec.imu2 is not None:
        out.imu2 = _imu_on_grid(rec.imu2, grid, rate_hz, frame)
    if rec.mag is not None:
        field = interp_columns(grid, rec.mag.t, rec.mag.field)
        out.mag = field @ rec.mag.T_B_S[:3, :3].T if frame == "body" else field
    if rec.baro is not None:
        out.pressure = np.interp(grid, rec.baro.t, rec.baro.pressure)
    gt = rec.ground_truth
    if gt is not None:
        out.gt_p = interp_columns(grid, gt.t, gt.p)
        out.gt_q = slerp(grid, gt.t, gt.q)
        if gt.v is not None:
            out.gt_v = interp_columns(grid, gt.t, gt.v)
        if gt.lower_body is not None:
            out.lower_body = _lower_body_on_grid(gt.lower_body, grid)
        if gt.activity is not None:
            nearest = np.clip(np.searchsorted(gt.t, grid), 0, len(gt.t) - 1)
            prev = np.clip(nearest - 1, 0, len(gt.t) - 1)
            nearest = np.where(np.abs(gt.t[prev] - grid) < np.abs(gt.t[nearest] - grid), prev, nearest)
            out.activity = gt.activity[nearest]
    return out
