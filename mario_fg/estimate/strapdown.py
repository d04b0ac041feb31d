"""Strapdown inertial navigation of the primary IMU (no aiding): the drift baseline.

The IMU frame S is integrated in W (g_W = (0, 0, -9.81)) with each sample interval's
midpoint measurements w_k = (w_i + w_{i+1}) / 2, f_k likewise (second order; holding the
first sample biases the attitude by O(dt)): R_{k+1} = R_k Exp(w_k dt),
v_{k+1} = v_k + a_k dt, p_{k+1} = p_k + v_k dt + a_k dt^2 / 2 with a_k = R_k f_k + g_W. Body poses follow from T_B_S:
R_W_B = R_W_S R_B_S^T, p_B = p_S - R_W_B t_B_S, and the sensor's initial velocity
v_S = v_B + R_W_B (w_B x t_B_S). The orientation chain is a parallel prefix product of
per-sample quaternion increments, so integration is vectorised (O(N log N)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import ImuStream, Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.geometry import GRAVITY_W, quat_multiply, rotation_from_wxyz, wxyz_from_rotation

STATIC_ALIGNMENT_S = 0.5
REST_ACCEL_STD = 0.3
"""Largest per-axis accelerometer std (m/s^2) over the alignment span that counts as at rest."""
REST_GYRO_STD = 0.05
"""Largest per-axis gyro std (rad/s) over the alignment span that counts as at rest."""
TILT_SIGMA_RAD = 0.03
"""Attitude uncertainty of static alignment: mean specific force over 0.5 s of a worn head (sway, accel bias)."""
VELOCITY_SIGMA_AT_REST = 0.1
VELOCITY_SIGMA_MOVING = 1.5
"""Initial-velocity uncertainty (m/s) of static alignment: at rest (head sway) and when the start is moving."""


@dataclass
class NavState:
    """Body state at time ``t`` (s): orientation q_W_B (wxyz), position (m) and velocity (m/s) in W.

    ``rot_sigma`` (rad) and ``vel_sigma`` (m/s) say how well the state is known (the graph's
    priors on the first keyframe); ``None`` for a state taken from ground truth.
    """

    t: float
    q: np.ndarray
    p: np.ndarray
    v: np.ndarray
    rot_sigma: float | None = None
    vel_sigma: float | None = None


def cumulative_quat_product(dq: np.ndarray) -> np.ndarray:
    """Prefix products q_k = dq_0 dq_1 ... dq_k of (N,4) wxyz quaternions (Hillis-Steele scan)."""
    q = dq.copy()
    shift = 1
    while shift < len(q):
        q[shift:] = quat_multiply(q[:-shift], q[shift:])
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        shift *= 2
    return q


def initial_state(rec: Recording) -> NavState:
    """The start state: from ground truth when the recording carries it, else :func:`static_alignment`.

    The estimators read no ground truth unless asked (``mario_fg.pipeline``: the recording
    keeps its truth only with ``init_from_truth``, the benchmark protocol).
    """
    t0 = float(rec.imu.t[0])
    gt = rec.ground_truth
    if gt is None:
        return static_alignment(rec.imu)
    if not gt.t[0] <= t0 + 1e-3 or gt.t[-1] < t0:
        raise InputError(f"ground truth starts at {gt.t[0]:.3f} s, after the IMU ({t0:.3f} s)")
    k = int(np.clip(np.searchsorted(gt.t, t0), 0, len(gt.t) - 1))
    v = gt.v[k] if gt.v is not None else np.zeros(3)
    return NavState(t=t0, q=gt.q[k], p=gt.p[k], v=v)


def static_alignment(imu: ImuStream) -> NavState:
    """The start state from the primary IMU alone (no ground truth, no other sensor).

    Roll and pitch level the mean specific force over the first 0.5 s; the world's yaw is that
    of the levelling rotation (the minimal one, so W's x-y axes follow the device's at t0);
    position at the origin; velocity zero, with ``vel_sigma`` small when the IMU was at rest
    over that span (per-axis std under ``REST_ACCEL_STD`` / ``REST_GYRO_STD``), large when not.
    """
    t0 = float(imu.t[0])
    still = imu.t < t0 + STATIC_ALIGNMENT_S
    still[:2] = True
    up_S = imu.accel[still].mean(axis=0)
    norm = float(np.linalg.norm(up_S))
    if not np.isfinite(norm) or norm < 1.0:
        raise InputError(f"IMU '{imu.name}': mean specific force over the first {STATIC_ALIGNMENT_S:g} s is {norm:.3g} m/s^2; cannot level the start")
    up_B = imu.T_B_S[:3, :3] @ up_S
    r, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [up_B / np.linalg.norm(up_B)])
    at_rest = bool(imu.accel[still].std(axis=0).max() < REST_ACCEL_STD and imu.gyro[still].std(axis=0).max() < REST_GYRO_STD)
    vel_sigma = VELOCITY_SIGMA_AT_REST if at_rest else VELOCITY_SIGMA_MOVING
    return NavState(t=t0, q=wxyz_from_rotation(r), p=np.zeros(3), v=np.zeros(3), rot_sigma=TILT_SIGMA_RAD, vel_sigma=vel_sigma)


def integrate_imu(imu: ImuStream, start: NavState) -> Trajectory:
    """Body trajectory at every IMU sample from integrating ``imu`` from ``start``."""
    n = len(imu.t)
    if n < 2:
        raise InputError(f"stream '{imu.name}': {n} sample(s), too short to integrate")
    R_BS = Rotation.from_matrix(imu.T_B_S[:3, :3])
    t_BS = imu.T_B_S[:3, 3]
    r_WB0 = rotation_from_wxyz(start.q)
    r_WS0 = r_WB0 * R_BS
    dt = np.diff(imu.t)
    gyro_mid = 0.5 * (imu.gyro[:-1] + imu.gyro[1:])
    accel_mid = 0.5 * (imu.accel[:-1] + imu.accel[1:])
    dq = wxyz_from_rotation(Rotation.from_rotvec(gyro_mid * dt[:, None]))
    q_S = np.empty((n, 4))
    q_S[0] = wxyz_from_rotation(r_WS0)
    q_S[1:] = quat_multiply(q_S[0], cumulative_quat_product(dq))
    r_WS = rotation_from_wxyz(q_S)
    a = r_WS[:-1].apply(accel_mid) + GRAVITY_W
    w_B0 = R_BS.apply(imu.gyro[0])
    v0 = start.v + r_WB0.apply(np.cross(w_B0, t_BS))
    v = np.empty((n, 3))
    v[0] = v0
    v[1:] = v0 + np.cumsum(a * dt[:, None], axis=0)
    p = np.empty((n, 3))
    p[0] = start.p + r_WB0.apply(t_BS)
    p[1:] = p[0] + np.cumsum(v[:-1] * dt[:, None] + 0.5 * a * dt[:, None] ** 2, axis=0)
    r_WB = r_WS * R_BS.inv()
    w_B = R_BS.apply(imu.gyro)
    v_B = v - r_WB.apply(np.cross(w_B, t_BS))
    return Trajectory(t=imu.t.copy(), p=p - r_WB.apply(t_BS), q=wxyz_from_rotation(r_WB), v=v_B)


def strapdown(rec: Recording) -> Trajectory:
    """Strapdown trajectory of the primary IMU from :func:`initial_state`."""
    return integrate_imu(rec.imu, initial_state(rec))
