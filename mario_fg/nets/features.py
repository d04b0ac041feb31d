"""Per-recording network streams and per-window inputs/targets (numpy, 200 Hz).

Frames (docs/conventions.md): W world (Z up), B body = CPF (+X left, +Y up, +Z forward),
heading frame H(t) = R_z(theta(t)), theta the azimuth of the CPF forward axis (x forward
horizontal, y left, z up: ``factors.heading.heading_frame``).

Orientation source (``orientation``): ``"gt"`` (ground truth, training as in the paper),
``"orient"`` (the IMU + magnetometer smoother of :mod:`mario_fg.orient`), ``"gyro"`` (gyro
integration from the true initial attitude) or ``"imu"`` (primary IMU only: gyro integration with
the tilt corrected by the accelerometer and the gyro bias estimated from it, a complementary
filter; heading from the gyro alone, :func:`imu_attitude`). Estimated attitudes are re-expressed in W by the
first sample (R <- R_gt(0) R_est(0)^T R_est), i.e. the estimate starts from the true initial
state, as the trajectory metrics assume. Every input that needs an attitude (gravity removal,
heading frame, magnetometer tilt compensation, AirIO attitude, PoseNet up vector) takes it
from this source; targets always come from ground truth.

Windows of length L start at sample s:
* tlio / eqnio: inputs s..s+L-1 in H(s-1), target d = R_z(theta_{s-1})^T (p_{s+L-1} - p_{s-1})
  (m), the displacement over exactly L / 200 s between the states before and at the end of the
  window, in the heading frame of the first state: ``factors.learned.displacement_factor``.
* ronin: inputs in H(s+L-1), target R_z(theta)^T v at the last sample (m/s): the
  ``heading_velocity_factor``.
* airio: body-frame inputs + attitude so(3) log, target R^T v (m/s, ``body_velocity_factor``)
  at samples s, s+9, s+18, ... (the centres of the CNN's output steps).
* posenet: per-sample targets; joint positions R_z(theta_t)^T (J_t - p_t) (m, relative to the
  device, heading frame of the device), rotations in 6D (columns): pelvis R_z(theta_t)^T
  R_W_pelvis, other joints relative to their parent.

Input channels: imu = gyro (rad/s) then accel (m/s^2, gravity removed unless
``remove_gravity=False``), 3 each; airio's imu adds the attitude log (rad), eqnio's the device
forward axis (CPF +Z) in the window frame, an equivariant vector for its frame; imu2 likewise for the
secondary IMU; baro = vertical velocity (m/s, ISA altitude smoothed and differentiated);
mag = (sin, cos) of the magnetometer heading change since the reference sample (CCW, rad);
pose = PoseNet input: body gyro, body specific force (gravity kept), world up in B.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import cos, sin, sqrt

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import Recording
from mario_fg.data.resample import resample
from mario_fg.estimate.strapdown import cumulative_quat_product, quat_multiply
from mario_fg.geometry import (
    GRAVITY_W,
    heading,
    rot_z,
    rotation_from_wxyz,
    wxyz_from_rotation,
)
from mario_fg.preprocess.baro import baro_altitude_velocity
from mario_fg.preprocess.mag import mag_heading

ORIENTATIONS: tuple[str, ...] = ("gt", "orient", "gyro", "imu")
TILT_GAIN = 0.3
"""Complementary filter of :func:`imu_attitude`: proportional gain (rad/s per rad of tilt error)."""
BIAS_GAIN = 0.01
"""... integral gain (gyro bias, rad/s^2 per rad of tilt error) ..."""
TILT_TAU_S = 1.0
"""... time constant (s) of the low-pass on the world-frame specific force ..."""
IMU_ATT_STEP = 20
"""... and its keyframe step (samples at 200 Hz: 0.1 s)."""
RATE_HZ = 200.0
AIRIO_STEP = 9
"""AirIO's two stride-3 convolutions: one output per 9 input samples."""


@dataclass
class Augment:
    """Training augmentation (TLIO's): yaw uniform in [-yaw_range, yaw_range] (rad, TLIO: pi), per-axis
    bias shift uniform in [-accel_bias, accel_bias] (m/s^2) and [-gyro_bias, gyro_bias] (rad/s),
    gravity tilt up to tilt_deg (deg) about a random horizontal axis."""

    yaw_range: float = float(np.pi)
    accel_bias: float = 0.2
    gyro_bias: float = 0.05
    tilt_deg: float = 5.0


@dataclass
class Streams:
    """One recording on the 200 Hz grid: sensor data in B, attitudes (N,3,3), truth in W."""

    gyro: np.ndarray
    accel: np.ndarray
    gyro2: np.ndarray
    accel2: np.ndarray
    baro_vz: np.ndarray
    mag_heading: np.ndarray
    R: np.ndarray
    R_gt: np.ndarray
    p: np.ndarray
    v: np.ndarray
    joint_pos: np.ndarray
    joint_rot: np.ndarray

    def __len__(self) -> int:
        return len(self.gyro)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return dict(self.__dict__)


def gyro_attitude(t: np.ndarray, gyro_B: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """(N,4) wxyz q_W_B from integrating body rates (midpoint rule) from ``q0``."""
    w = 0.5 * (gyro_B[:-1] + gyro_B[1:]) * np.diff(t)[:, None]
    dq = wxyz_from_rotation(Rotation.from_rotvec(w))
    q = np.empty((len(t), 4))
    q[0] = q0
    q[1:] = quat_multiply(q0, cumulative_quat_product(dq))
    return q


def _exp_so3(w: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(w).as_matrix()


def _rodrigues(w: np.ndarray) -> np.ndarray:
    """Exp of one rotation vector (3,) as a 3x3 matrix, on Python floats: the filter below turns three
    vectors per step, where scipy's per-call cost (23 us against 4 us) dominated."""
    x, y, z = (float(v) for v in w)
    th2 = x * x + y * y + z * z
    if th2 < 1e-12:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = sqrt(th2)
        a, b = sin(th) / th, (1.0 - cos(th)) / th2
    return np.array(
        [
            [1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
            [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
            [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)],
        ]
    )


def imu_attitude(
    t: np.ndarray, gyro_B: np.ndarray, accel_B: np.ndarray, q0: np.ndarray, step: int = IMU_ATT_STEP
) -> np.ndarray:
    """(N,3,3) R_W_B from the primary IMU alone, starting at ``q0`` (wxyz): a complementary filter.

    The gyro (rad/s, B) is integrated per sample; every ``step`` samples the specific force of the
    interval (m/s^2), rotated into W and low-passed (time constant :data:`TILT_TAU_S`, which averages
    the strides' accelerations out), pulls the estimated up direction towards its own with gain
    :data:`TILT_GAIN`, and the gyro bias is integrated from the same error (:data:`BIAS_GAIN`,
    Mahony's filter on keyframes). Yaw is not observed: it follows the gyro.
    """
    n = len(t)
    Q = rotation_from_wxyz(gyro_attitude(t, gyro_B, np.array([1.0, 0.0, 0.0, 0.0]))).as_matrix()
    f_rel = np.einsum("nij,nj->ni", Q, accel_B)
    keys = np.arange(0, n, step)
    ends = np.minimum(keys + step, n)
    f_mean = np.add.reduceat(f_rel, keys, axis=0) / (ends - keys)[:, None]
    R = rotation_from_wxyz(q0).as_matrix()
    R_key = np.empty((len(keys), 3, 3))
    bias_key = np.empty((len(keys), 3))
    bias = np.zeros(3)
    f_lp = None
    for s, (k0, k1) in enumerate(zip(keys, ends)):
        R_key[s], bias_key[s] = R, bias  # the step's samples: R Q[k0]^T Q[k] Exp(-bias (t_k - t_k0)), after the loop
        last = R @ (Q[k0].T @ Q[k1 - 1]) @ _rodrigues(-bias * (t[k1 - 1] - t[k0]))
        T = max(t[k1 - 1] - t[k0], 1e-3)
        f_W = R @ (Q[k0].T @ f_mean[s])
        f_lp = f_W if f_lp is None else f_lp + min(1.0, T / TILT_TAU_S) * (f_W - f_lp)
        u = f_lp / max(np.linalg.norm(f_lp), 1e-9)
        c = np.array([u[1], -u[0], 0.0])  # u x e_z
        bias = bias - BIAS_GAIN * T * (last.T @ c)
        R = _rodrigues(TILT_GAIN * T * c) @ last
        if k1 < n:
            R = R @ Q[k1 - 1].T @ Q[k1] @ _rodrigues(-bias * (t[k1] - t[k1 - 1]))
    owner = np.repeat(np.arange(len(keys)), ends - keys)
    rel = np.einsum("nji,njk->nik", Q[keys][owner], Q)
    drift = _exp_so3(-bias_key[owner] * (t - t[keys][owner])[:, None])
    return R_key[owner] @ rel @ drift


def estimated_attitude(
    source: str, t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, mag: np.ndarray | None, q_gt: np.ndarray | None, q0: np.ndarray
) -> np.ndarray:
    """(N,3,3) R_W_B from ``source`` (see module docstring), anchored to the first attitude ``q0`` (wxyz)."""
    if source == "gt":
        if q_gt is None:
            raise ValueError("orientation 'gt' needs ground truth")
        return rotation_from_wxyz(q_gt).as_matrix()
    if source == "gyro":
        return rotation_from_wxyz(gyro_attitude(t, gyro, q0)).as_matrix()
    if source == "imu":
        return imu_attitude(t, gyro, accel, q0)
    if source == "orient":
        from mario_fg.orient import estimate_orientation

        if mag is None:
            raise ValueError("orientation 'orient' needs the magnetometer")
        R = rotation_from_wxyz(estimate_orientation(t, gyro, accel, mag)).as_matrix()
        anchor = rotation_from_wxyz(q0).as_matrix() @ R[0].T
        return anchor @ R
    raise ValueError(f"unknown orientation source {source!r} (choose from {', '.join(ORIENTATIONS)})")


def recording_streams(rec: Recording, orientation: str, q0: np.ndarray | None = None) -> Streams:
    """Resample ``rec`` to 200 Hz and compute every stream the networks use.

    Estimated attitudes start from ``q0`` (wxyz; default: the true first attitude). Without
    ground truth (inference on a user's recording) ``q0`` is required and the truth fields
    (R_gt, p, v) are the estimated attitude and zeros: usable as inputs, not as targets.
    """
    rs = resample(rec, RATE_HZ)
    n = len(rs.t)
    has_truth = rs.gt_q is not None and rs.gt_v is not None
    if q0 is None:
        if not has_truth:
            raise ValueError("network streams without ground truth need the initial attitude q0")
        q0 = rs.gt_q[0]
    R = estimated_attitude(orientation, rs.t, rs.imu.gyro, rs.imu.accel, rs.mag, rs.gt_q, q0)
    R_gt = rotation_from_wxyz(rs.gt_q).as_matrix() if has_truth else R
    p = rs.gt_p if has_truth else np.zeros((n, 3))
    v = rs.gt_v if has_truth else np.zeros((n, 3))
    imu2 = rs.imu2 if rs.imu2 is not None else rs.imu
    vz = baro_altitude_velocity(rs.t, rs.pressure)[1] if rs.pressure is not None else np.zeros(n)
    up_B = R[:, 2, :]
    psi = mag_heading(rs.mag, up_B) if rs.mag is not None else np.zeros(n)
    lb = rs.lower_body
    jp = lb.joint_pos if lb is not None else np.zeros((n, 9, 3))
    jr = lb.joint_rot if lb is not None else np.tile([1.0, 0, 0, 0], (n, 9, 1))
    return Streams(
        gyro=rs.imu.gyro, accel=rs.imu.accel, gyro2=imu2.gyro, accel2=imu2.accel, baro_vz=vz, mag_heading=psi,
        R=R, R_gt=R_gt, p=p, v=v, joint_pos=jp, joint_rot=jr,
    )


def _tilt(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    axis = rng.uniform(0.0, 2 * np.pi)
    ang = np.radians(max_deg) * rng.uniform(0.0, 1.0)
    return Rotation.from_rotvec(ang * np.array([np.cos(axis), np.sin(axis), 0.0])).as_matrix()


def _sixd(R: np.ndarray) -> np.ndarray:
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def pose_targets(st: Streams, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PoseNet targets at samples ``idx``: joint positions (L,9,3) m and 6D rotations (L,9,6)."""
    Ht = rot_z(heading(st.R_gt[idx]))
    pos = np.einsum("lji,lkj->lki", Ht, st.joint_pos[idx] - st.p[idx, None, :])
    R = rotation_from_wxyz(st.joint_rot[idx].reshape(-1, 4)).as_matrix().reshape(len(idx), 9, 3, 3)
    R[:, 0] = np.swapaxes(Ht, 1, 2) @ R[:, 0]
    return pos, _sixd(R)


FEET = (4, 8)
"""Indices of the SMPL ``left_foot`` / ``right_foot`` joints (``LOWER_BODY_JOINTS``)."""
CONTACT_SPEED = 0.1
"""A foot whose world speed is below this (m/s) is in contact (the simulator's planted feet do not move)."""


def gait_targets(st: Streams, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PoseNet gait targets at samples ``idx``: each foot's velocity relative to the device in H(t),
    R_z(theta_t)^T (v_foot - v_device) (L,2,3) m/s, and foot contact (L,2) in {0, 1}.

    Foot velocities in W are central differences of the joint positions (one sample each side).
    """
    n = len(st)
    hi, lo = np.minimum(idx + 1, n - 1), np.maximum(idx - 1, 0)
    feet = np.asarray(st.joint_pos[:, FEET, :], dtype=np.float64)
    v_feet = (feet[hi] - feet[lo]) / ((hi - lo) / RATE_HZ)[:, None, None]
    Ht = rot_z(heading(st.R_gt[idx]))
    rel = np.einsum("lji,lkj->lki", Ht, v_feet - np.asarray(st.v[idx])[:, None, :])
    contact = (np.linalg.norm(v_feet, axis=-1) < CONTACT_SPEED).astype(np.float32)
    return rel, contact


def window(
    st: Streams,
    arch: str,
    start: int | np.ndarray,
    length: int,
    remove_gravity: bool = True,
    rng: np.random.Generator | None = None,
    aug: Augment | None = None,
    targets: bool = True,
) -> tuple[dict[str, np.ndarray], np.ndarray | dict[str, np.ndarray] | None]:
    """Inputs {stream: (C, L) float32} and target of the window of ``length`` samples at ``start``.

    With ``rng`` and ``aug`` the window is augmented (training). Targets: (3,) for tlio/eqnio/ronin,
    (L // 9 + 1, 3) for airio, {"pos": (L,9,3), "rot6d": (L,9,6), "foot_vel": (L,2,3), "contact": (L,2)}
    for posenet (:func:`pose_targets`, :func:`gait_targets`); with ``targets=False`` (inference)
    the target is None and the truth fields of ``st`` are not read. ``start`` may be an array of
    B starts (inference: ``targets=False``, no augmentation): inputs {stream: (B, C, L)} in one pass.
    """
    start = np.asarray(start)
    if start.ndim and (targets or aug is not None):
        raise ValueError("windows of several starts are for inference: targets=False, no augmentation")
    idx = start[..., None] + np.arange(length)
    R = st.R[idx]
    bg = np.zeros((2, 3))
    ba = np.zeros((2, 3))
    yaw = 0.0
    if rng is not None and aug is not None:
        if aug.tilt_deg > 0:
            R = _tilt(rng, aug.tilt_deg) @ R
        bg = rng.uniform(-aug.gyro_bias, aug.gyro_bias, (2, 3))
        ba = rng.uniform(-aug.accel_bias, aug.accel_bias, (2, 3))
        if aug.yaw_range > 0:
            yaw = rng.uniform(-aug.yaw_range, aug.yaw_range)
    g1, a1 = st.gyro[idx] + bg[0], st.accel[idx] + ba[0]
    g2, a2 = st.gyro2[idx] + bg[1], st.accel2[idx] + ba[1]
    out: dict[str, np.ndarray] = {}
    up_B = R[..., 2, :]
    out["pose"] = _channels(g1, a1, up_B)
    out["baro"] = st.baro_vz[idx][..., None, :]
    g_B = np.einsum("...ji,j->...i", R, GRAVITY_W)
    if arch == "posenet":
        if not targets:
            return {"pose": out["pose"].astype(np.float32)}, None
        pos, rot6d = pose_targets(st, idx)
        foot_vel, contact = gait_targets(st, idx)
        target = {"pos": pos, "rot6d": rot6d, "foot_vel": foot_vel, "contact": contact}
        return {"pose": out["pose"].astype(np.float32)}, {k: v.astype(np.float32) for k, v in target.items()}
    ref = {"tlio": start - 1, "eqnio": start - 1, "ronin": start + length - 1, "airio": start}[arch]
    if np.any(ref < 0):
        raise ValueError(f"{arch} windows need a sample before the window: start must be >= 1")
    dpsi = -(st.mag_heading[idx] - st.mag_heading[ref][..., None])
    out["mag"] = np.stack([np.sin(dpsi), np.cos(dpsi)], axis=-2)
    if remove_gravity:
        a1, a2 = a1 + g_B, a2 + g_B
    if arch == "airio":
        att = Rotation.from_matrix((rot_z(yaw) @ R).reshape(-1, 3, 3)).as_rotvec().reshape(R.shape[:-1])
        out["imu"] = _channels(g1, a1, att)
        out["imu2"] = _channels(g2, a2)
        sub = idx[::AIRIO_STEP]
        target = np.einsum("lji,lj->li", st.R_gt[sub], st.v[sub]) if targets else None
    else:
        M = rot_z(yaw) @ np.swapaxes(rot_z(heading(st.R[ref])), -1, -2)[..., None, :, :] @ R
        turn = lambda x: np.einsum("...ij,...j->...i", M, x)  # noqa: E731
        out["imu"] = _channels(turn(g1), turn(a1), *((M[..., :, 2],) if arch == "eqnio" else ()))
        out["imu2"] = _channels(turn(g2), turn(a2))
        target = None
        if targets:
            H = rot_z(yaw) @ rot_z(heading(st.R_gt[ref])).T
            target = H @ (st.p[start + length - 1] - st.p[ref]) if arch in ("tlio", "eqnio") else H @ st.v[ref]
    return {k: v.astype(np.float32) for k, v in out.items()}, None if target is None else target.astype(np.float32)


def _channels(*xs: np.ndarray) -> np.ndarray:
    """Per-sample vectors (..., L, c_i) side by side as channels (..., sum c_i, L)."""
    return np.swapaxes(np.concatenate(xs, axis=-1), -1, -2)
