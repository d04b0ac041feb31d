"""Blackbird quadrotor sequences (real IMU, Vicon ground truth) as :class:`Recording`.

One folder per sequence (the shared ``blackbird/train`` and ``blackbird/val``):

* ``data.hdf5``: ``ts`` (N,) s (Unix time), ``accel_calib`` / ``gyro_calib`` (N,3) m/s² and
  rad/s in the IMU frame (``*_raw`` before calibration, ``accel_bias`` / ``gyro_bias`` removed;
  zero in the shared files), 100 Hz;
* ``stamped_groundtruth_imu.txt``: ``ts x y z qx qy qz qw vx vy vz``: pose of the IMU in the
  Vicon world (Z up, gravity −Z: checked in ``scripts/blackbird_check.py``) and its velocity
  in that world, on the same 100 Hz stamps.

The IMU frame S is forward-right-down with the flight direction along S −y (the quadrotor flies
yaw-forward: in ``train/`` the unit velocity averages (0.11, −0.78, −0.10) in S at speeds above
1 m/s, and the mean specific force is along S −z). A quadrotor has no CPF, so the body frame B
is a CPF-like flight frame, +X left (S −x), +Y up (S −z), +Z forward (S −y): the features'
heading frame (azimuth of B +Z) is then the flight direction and well defined in hover, where
S's own +Z is vertical. ``T_B_S`` holds that rotation (no lever arm); ground truth is the pose
of B, ``q_W_B = q_W_S R_S_B``.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.files import require_input
from mario_fg.data.recording import GroundTruth, ImuStream, Recording
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.geometry import wxyz_from_rotation

IMU_FILE = "data.hdf5"
GROUND_TRUTH_FILE = "stamped_groundtruth_imu.txt"
IMU_NAME = "blackbird-imu"
R_B_S = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
"""Rotation of IMU-frame vectors into the flight frame B (see the module docstring)."""


def _stamp_ns(text: str) -> int:
    """Integer nanoseconds of a decimal seconds string, without float rounding."""
    whole, _, frac = text.strip().partition(".")
    return int(whole) * 1_000_000_000 + int((frac + "000000000")[:9])


def _read_ground_truth(path: Path) -> tuple[np.ndarray, np.ndarray]:
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    stamps, rows = [], []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = s.split()
        if len(fields) != 11:
            raise InputError(f"{path}: line {lineno}: {len(fields)} columns, expected 11 (ts x y z qx qy qz qw vx vy vz)")
        try:
            stamps.append(_stamp_ns(fields[0]))
            rows.append([float(x) for x in fields[1:]])
        except ValueError:
            raise InputError(f"{path}: line {lineno}: not a number in {s[:60]!r}") from None
    if len(rows) < 2:
        raise InputError(f"{path}: only {len(rows)} poses")
    return np.array(stamps, dtype=np.int64), np.array(rows, dtype=np.float64)


def _read_imu(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        with h5py.File(path, "r") as f:
            missing = [k for k in ("ts", "accel_calib", "gyro_calib") if k not in f]
            if missing:
                raise InputError(f"{path}: missing datasets {', '.join(missing)}")
            return f["ts"][()], f["gyro_calib"][()], f["accel_calib"][()]
    except OSError as exc:
        raise InputError(f"{path}: not a readable HDF5 file ({exc})") from None


def _first_stamp_ns(path: Path) -> int:
    """The first ground-truth timestamp (the recording's time origin), reading nothing else."""
    require_input(path)
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            s = line.strip()
            if s and not s.startswith("#"):
                try:
                    return _stamp_ns(s.split()[0])
                except ValueError:
                    raise InputError(f"{path}: line {lineno}: not a number in {s[:60]!r}") from None
    raise InputError(f"{path}: no poses")


def load_blackbird(folder: str | os.PathLike, validate: bool = True, ground_truth: bool = True) -> Recording:
    """Read one Blackbird sequence folder; one-line :class:`InputError` on missing or malformed files.

    ``ground_truth=False``: no poses are read, only the first ground-truth timestamp (the time
    origin, so that times match a run with the ground truth).
    """
    d = Path(folder)
    ts, gyro, accel = _read_imu(d / IMU_FILE)
    if ground_truth:
        gt_ns, gt = _read_ground_truth(d / GROUND_TRUTH_FILE)
        start_ns = int(gt_ns[0])
    else:
        start_ns = _first_stamp_ns(d / GROUND_TRUTH_FILE)
    whole = np.floor(ts[0])
    imu_ns = np.rint((ts - whole) * 1e9).astype(np.int64) + int(whole) * 1_000_000_000
    T_B_S = np.eye(4)
    T_B_S[:3, :3] = R_B_S
    rec = Recording(
        imu=ImuStream(name=IMU_NAME, t=(imu_ns - start_ns) * 1e-9, gyro=gyro, accel=accel, T_B_S=T_B_S),
        start_ns=start_ns,
        metadata={"source": f"blackbird ({d})", "body_frame": "flight frame: +X left, +Y up, +Z forward (S -x, -z, -y)"},
    )
    if ground_truth:
        r_W_S = Rotation.from_quat(gt[:, 3:7] / np.linalg.norm(gt[:, 3:7], axis=1, keepdims=True))
        rec.ground_truth = GroundTruth(
            t=(gt_ns - start_ns) * 1e-9, p=gt[:, :3], q=wxyz_from_rotation(r_W_S * Rotation.from_matrix(R_B_S.T)), v=gt[:, 7:10]
        )
    if validate:
        validate_recording(rec, str(d))
    return rec
