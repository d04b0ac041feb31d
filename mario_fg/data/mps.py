"""Aria Machine Perception Services (MPS) outputs: trajectories and online calibration.

Read with numpy and json only (no projectaria-tools needed), so ground truth and biases
load on any machine. Formats (MPS docs, "MPS output - Trajectory"):

* ``closed_loop_trajectory.csv``: ``tracking_timestamp_us`` (device clock, µs),
  ``t{x,y,z}_world_device`` (m), ``q{x,y,z,w}_world_device`` (pose of the Aria *device*
  frame in the MPS world), ``device_linear_velocity_{x,y,z}_device`` (m/s, device origin,
  in the device frame), ``angular_velocity_{x,y,z}_device`` (rad/s, device frame),
  ``gravity_{x,y,z}_world`` (m/s²), ``quality_score``. The closed-loop world is gravity
  aligned with Z up: every row of the shared sample has ``gravity_world = (0, 0, -9.81)``.
* ``open_loop_trajectory.csv``: the same with ``odometry`` in place of ``world`` (VIO, drifts;
  velocity given in the odometry frame).
* ``online_calibration.jsonl``: one JSON object per line (``tracking_timestamp_us``,
  ``ImuCalibrations`` with per IMU ``Label``, ``T_Device_Imu``, accelerometer/gyroscope
  ``Bias.Offset`` and ``Model.RectificationMatrix``: raw = M · rectified + bias).

:func:`ground_truth_from_mps` turns a trajectory into the body (CPF) ground truth of a
:class:`~mario_fg.data.recording.Recording`: T_W_CPF = T_W_Device · T_Device_CPF,
v_CPF = v_Device + R_W_Device (ω_Device × t_Device_CPF), times on the recording's clock.
If gravity is not along −Z the world is rotated so that it is (the tilt is recorded).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import GroundTruth
from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation

CLOSED_LOOP_FILE = "closed_loop_trajectory.csv"
OPEN_LOOP_FILE = "open_loop_trajectory.csv"
ONLINE_CALIBRATION_FILE = "online_calibration.jsonl"
GRAVITY_TILT_TOLERANCE_DEG = 0.05
"""Gravity within this angle of −Z counts as Z up; beyond it the world is levelled."""


@dataclass
class MpsTrajectory:
    """Device poses from MPS on the device clock.

    ``t_ns`` (N,) int64 device time; ``p`` (N,3) m and ``q`` (N,4) wxyz: T_world_device;
    ``v`` (N,3) m/s device-origin velocity in the world; ``omega`` (N,3) rad/s in the device
    frame; ``gravity`` (N,3) m/s² in the world; ``quality`` (N,); ``kind`` closed/open loop.
    """

    t_ns: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    gravity: np.ndarray
    quality: np.ndarray
    kind: str

    def __len__(self) -> int:
        return len(self.t_ns)

    def trajectory(self, start_ns: int = 0) -> Trajectory:
        """The device trajectory with times in s from ``start_ns``."""
        return Trajectory(t=(self.t_ns - start_ns) * 1e-9, p=self.p, q=self.q, v=self.v)


@dataclass
class ImuOnlineCalibration:
    """Per-frame online calibration of one IMU (M records).

    ``t_ns`` (M,) device time; ``accel_bias`` (M,3) m/s², ``gyro_bias`` (M,3) rad/s (raw
    units: raw = M · rectified + bias); ``accel_matrix``/``gyro_matrix`` (M,3,3);
    ``T_device_imu`` (M,4,4); time offsets (M,) s of accelerometer and gyroscope.
    """

    label: str
    t_ns: np.ndarray
    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    accel_matrix: np.ndarray
    gyro_matrix: np.ndarray
    T_device_imu: np.ndarray
    accel_time_offset_s: np.ndarray
    gyro_time_offset_s: np.ndarray


def _header(path: Path) -> list[str]:
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        with path.open(encoding="utf-8") as f:
            return [h.strip() for h in f.readline().split(",")]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: unreadable ({exc.__class__.__name__})") from None


def _trajectory_columns(header: list[str]) -> tuple[str, str, dict[str, list[str]]]:
    """(kind, world frame name, column groups) from an MPS trajectory header."""
    frame = "world" if "tx_world_device" in header else "odometry"
    kind = "closed_loop" if frame == "world" else "open_loop"
    axes = ("x", "y", "z")
    vel = [f"device_linear_velocity_{a}_device" for a in axes]
    if not all(c in header for c in vel):
        vel = [f"device_linear_velocity_{a}_{frame}" for a in axes]
    cols = {
        "t": ["tracking_timestamp_us"],
        "p": [f"t{a}_{frame}_device" for a in axes],
        "q": [f"q{a}_{frame}_device" for a in ("w", "x", "y", "z")],
        "v": vel,
        "omega": [f"angular_velocity_{a}_device" for a in axes],
        "gravity": [f"gravity_{a}_{frame}" for a in axes],
    }
    return kind, frame, cols


def read_mps_trajectory(path: str | os.PathLike) -> MpsTrajectory:
    """Read an MPS closed- or open-loop trajectory CSV (kind from the header)."""
    p = Path(path)
    header = _header(p)
    kind, frame, cols = _trajectory_columns(header)
    needed = [c for group in cols.values() for c in group]
    missing = [c for c in needed if c not in header]
    if missing:
        raise InputError(f"{p}: not an MPS trajectory CSV (missing columns {', '.join(missing[:4])})")
    index = {c: header.index(c) for c in needed + (["quality_score"] if "quality_score" in header else [])}
    try:
        a = np.loadtxt(p, delimiter=",", skiprows=1, usecols=list(index.values()), ndmin=2, dtype=np.float64)
    except (ValueError, IndexError) as exc:
        raise InputError(f"{p}: malformed row ({str(exc).splitlines()[0]})") from None
    if len(a) < 2:
        raise InputError(f"{p}: only {len(a)} poses")
    col = {c: i for i, c in enumerate(index)}

    def take(group: str) -> np.ndarray:
        return a[:, [col[c] for c in cols[group]]]

    t_us = a[:, col["tracking_timestamp_us"]]
    t_ns = np.rint(t_us * 1000.0).astype(np.int64)
    bad = np.flatnonzero(np.diff(t_ns) <= 0)
    if len(bad):
        raise InputError(f"{p}: timestamps not strictly increasing at row {bad[0] + 2}")
    q = take("q")
    norm = np.linalg.norm(q, axis=1)
    if not np.all(np.isfinite(a)) or np.any(np.abs(norm - 1.0) > 1e-3):
        raise InputError(f"{p}: non-finite values or non-unit quaternions")
    q = q / norm[:, None]
    v = take("v")
    if cols["v"][0].endswith("_device"):
        v = rotation_from_wxyz(q).apply(v)
    quality = a[:, col["quality_score"]] if "quality_score" in col else np.full(len(a), np.nan)
    return MpsTrajectory(
        t_ns=t_ns, p=take("p"), q=wxyz_from_rotation(rotation_from_wxyz(q)), v=v, omega=take("omega"),
        gravity=take("gravity"), quality=quality, kind=kind,
    )


def read_online_calibration(path: str | os.PathLike) -> dict[str, ImuOnlineCalibration]:
    """Per-IMU online calibration time series from ``online_calibration.jsonl``, keyed by label."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    rows: dict[str, list] = {}
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: unreadable ({exc.__class__.__name__})") from None
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            t_ns = int(rec["tracking_timestamp_us"]) * 1000
            for imu in rec["ImuCalibrations"]:
                acc, gyr, T = imu["Accelerometer"], imu["Gyroscope"], imu["T_Device_Imu"]
                w, xyz = T["UnitQuaternion"]
                T_di = np.eye(4)
                T_di[:3, :3] = rotation_from_wxyz(np.array([w, *xyz]) / np.linalg.norm([w, *xyz])).as_matrix()
                T_di[:3, 3] = T["Translation"]
                rows.setdefault(imu["Label"], []).append(
                    (t_ns, acc["Bias"]["Offset"], gyr["Bias"]["Offset"], acc["Model"]["RectificationMatrix"],
                     gyr["Model"]["RectificationMatrix"], T_di, acc.get("TimeOffsetSec_Device_Accel", 0.0),
                     gyr.get("TimeOffsetSec_Device_Gyro", 0.0))
                )
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{p}: line {lineno}: not an online calibration record ({exc.__class__.__name__}: {exc})") from None
    if not rows:
        raise InputError(f"{p}: no online calibration records")
    out = {}
    for label, r in rows.items():
        cols = list(zip(*r, strict=True))
        out[label] = ImuOnlineCalibration(
            label=label,
            t_ns=np.array(cols[0], dtype=np.int64),
            accel_bias=np.array(cols[1], dtype=np.float64),
            gyro_bias=np.array(cols[2], dtype=np.float64),
            accel_matrix=np.array(cols[3], dtype=np.float64),
            gyro_matrix=np.array(cols[4], dtype=np.float64),
            T_device_imu=np.array(cols[5]),
            accel_time_offset_s=np.array(cols[6], dtype=np.float64),
            gyro_time_offset_s=np.array(cols[7], dtype=np.float64),
        )
    return out


def gravity_levelling(gravity: np.ndarray) -> tuple[Rotation, float]:
    """Rotation R_Z_W taking the median gravity direction to −Z, and the tilt in degrees."""
    g = np.median(gravity, axis=0)
    n = np.linalg.norm(g)
    if not np.isfinite(n) or n < 1.0:
        raise InputError(f"MPS gravity vector {g} is not a gravity vector")
    tilt = float(np.degrees(np.arccos(np.clip(-g[2] / n, -1.0, 1.0))))
    if tilt <= GRAVITY_TILT_TOLERANCE_DEG:
        return Rotation.identity(), tilt
    r, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [g / n])
    return r, tilt


def ground_truth_from_mps(traj: MpsTrajectory, T_device_cpf: np.ndarray, start_ns: int) -> tuple[GroundTruth, dict]:
    """CPF ground truth in a Z-up world, times in s from ``start_ns``; plus a metadata dict."""
    level, tilt = gravity_levelling(traj.gravity)
    r_wd = level * rotation_from_wxyz(traj.q)
    t_dc = T_device_cpf[:3, 3]
    p = level.apply(traj.p) + r_wd.apply(t_dc)
    q = wxyz_from_rotation(r_wd * Rotation.from_matrix(T_device_cpf[:3, :3]))
    v = level.apply(traj.v) + r_wd.apply(np.cross(traj.omega, t_dc))
    gt = GroundTruth(t=(traj.t_ns - start_ns) * 1e-9, p=p, q=q, v=v)
    meta = {"kind": traj.kind, "poses": int(len(traj)), "gravity_tilt_deg": round(tilt, 4), "levelled": tilt > GRAVITY_TILT_TOLERANCE_DEG}
    return gt, meta


def find_mps_files(folder: str | os.PathLike, vrs_stem: str | None = None) -> dict[str, Path]:
    """The MPS SLAM files below ``folder`` (keys ``closed_loop``, ``open_loop``, ``online_calibration``).

    Looked for, in order: ``mps/slam/`` (AEA, Nymeria ``recording_head/``), ``slam/``,
    ``mps_<vrs stem>_vrs/slam/`` (MPS CLI output), and the folder itself.
    """
    d = Path(folder)
    candidates = [d / "mps" / "slam", d / "slam"]
    if vrs_stem:
        candidates.append(d / f"mps_{vrs_stem}_vrs" / "slam")
    candidates.append(d)
    names = {"closed_loop": CLOSED_LOOP_FILE, "open_loop": OPEN_LOOP_FILE, "online_calibration": ONLINE_CALIBRATION_FILE}
    for c in candidates:
        found = {key: c / name for key, name in names.items() if (c / name).is_file()}
        if found:
            return found
    return {}
