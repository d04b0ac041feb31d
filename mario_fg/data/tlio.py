"""TLIO dataset layout: one folder per sequence with ``imu0_resampled.npy`` and JSON files.

``imu0_resampled.npy`` (N, 17) float64, the TLIO convention (``imu0_resampled_description.json``
names the columns): ``ts_us(1)``, ``gyr_compensated_rotated_in_World(3)`` rad/s,
``acc_compensated_rotated_in_World(3)`` m/s^2 (specific force, gravity included),
``qxyzw_World_Device(4)`` (scalar last), ``pos_World_Device(3)`` m, ``vel_World(3)`` m/s.
Here "Device" is the primary IMU's sensor frame S (so rotating its measurements into W
and integrating reproduces ``pos``); samples are resampled to a uniform rate (default
200 Hz). ``calibration.json`` holds the IMU extrinsic and the biases that were removed.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import interp1d
from scipy.spatial.transform import Rotation, Slerp

from mario_fg.atomic import atomic_path, write_text_atomic
from mario_fg.data.recording import Recording
from mario_fg.errors import InputError
from mario_fg.geometry import rotation_from_wxyz

TLIO_COLUMNS: tuple[tuple[str, int], ...] = (
    ("ts_us", 1),
    ("gyr_compensated_rotated_in_World", 3),
    ("acc_compensated_rotated_in_World", 3),
    ("qxyzw_World_Device", 4),
    ("pos_World_Device", 3),
    ("vel_World", 3),
)


@dataclass
class TlioSequence:
    """A TLIO sequence in memory: ``t`` (N,) s, gyro/accel (N,3) in W, ``q_xyzw`` (N,4) of
    S in W, ``p``/``v`` (N,3) in W, and the calibration dictionary."""

    t: np.ndarray
    gyro_w: np.ndarray
    accel_w: np.ndarray
    q_xyzw: np.ndarray
    p: np.ndarray
    v: np.ndarray
    calibration: dict


def export_tlio(rec: Recording, folder: str | os.PathLike, rate_hz: float = 200.0) -> Path:
    """Write ``rec`` (primary IMU + ground truth) as a TLIO sequence folder; returns it.

    Biases are compensated with the simulator's known turn-on biases when the metadata has
    them (``sensor_errors``), otherwise left in.
    """
    gt = rec.ground_truth
    if gt is None or gt.v is None:
        raise InputError("TLIO export needs ground truth with velocity")
    imu = rec.imu
    t0 = max(imu.t[0], gt.t[0])
    t1 = min(imu.t[-1], gt.t[-1])
    t = np.arange(t0, t1, 1.0 / rate_hz)
    errs = rec.metadata.get("sensor_errors", {}).get(imu.name, {})
    b_g = np.asarray(errs.get("gyro_bias", np.zeros(3)))
    b_a = np.asarray(errs.get("accel_bias", np.zeros(3)))
    gyro = interp1d(imu.t, imu.gyro - b_g, axis=0)(t)
    accel = interp1d(imu.t, imu.accel - b_a, axis=0)(t)
    R_B_S = imu.T_B_S[:3, :3]
    r = imu.T_B_S[:3, 3]
    rot_b = Slerp(gt.t, rotation_from_wxyz(gt.q))(t)
    R_W_S = rot_b * Rotation.from_matrix(R_B_S)
    p_b = interp1d(gt.t, gt.p, axis=0)(t)
    v_b = interp1d(gt.t, gt.v, axis=0)(t)
    omega_b = gyro @ R_B_S.T
    p_s = p_b + rot_b.apply(r)
    v_s = v_b + rot_b.apply(np.cross(omega_b, r))
    data = np.column_stack([t * 1e6, R_W_S.apply(gyro), R_W_S.apply(accel), R_W_S.as_quat(), p_s, v_s])
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "imu0_resampled.npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, data)
    description = {
        "columns_name(width)": [f"{name}({width})" for name, width in TLIO_COLUMNS],
        "num_rows": int(len(t)),
        "approximate_frequency_hz": rate_hz,
        "t_start_us": float(t[0] * 1e6),
        "t_end_us": float(t[-1] * 1e6),
        "device_frame": f"IMU sensor frame of {imu.name}",
    }
    write_text_atomic(out / "imu0_resampled_description.json", json.dumps(description, indent=2))
    calib = {
        "imu": imu.name,
        "T_B_Device": imu.T_B_S.tolist(),
        "body_frame": "Aria CPF (+X left, +Y up, +Z forward)",
        "Accelerometer": {"Bias": {"Offset": b_a.tolist()}},
        "Gyroscope": {"Bias": {"Offset": b_g.tolist()}},
    }
    write_text_atomic(out / "calibration.json", json.dumps(calib, indent=2))
    return out


def load_tlio(folder: str | os.PathLike) -> TlioSequence:
    """Read a TLIO sequence folder; :class:`InputError` (one line) when files are missing or malformed."""
    d = Path(folder)
    npy = d / "imu0_resampled.npy"
    if not npy.is_file():
        raise InputError(f"{npy}: file not found")
    try:
        a = np.load(npy)
    except (OSError, ValueError) as exc:
        raise InputError(f"{npy}: not a readable .npy file ({exc})") from exc
    if a.ndim != 2 or a.shape[1] != 17:
        raise InputError(f"{npy}: expected an (N, 17) array, got {a.shape}")
    calib_path = d / "calibration.json"
    calib = json.loads(calib_path.read_text()) if calib_path.is_file() else {}
    return TlioSequence(
        t=a[:, 0] * 1e-6, gyro_w=a[:, 1:4], accel_w=a[:, 4:7], q_xyzw=a[:, 7:11], p=a[:, 11:14], v=a[:, 14:17], calibration=calib
    )
