"""TLIO dataset layout: one folder per sequence with ``imu0_resampled.npy`` and JSON files.

``imu0_resampled.npy`` (N, 17) float64, the TLIO convention (``imu0_resampled_description.json``
names the columns): ``ts_us(1)``, ``gyr_compensated_rotated_in_World(3)`` rad/s,
``acc_compensated_rotated_in_World(3)`` m/s^2 (specific force, gravity included),
``qxyzw_World_Device(4)`` (scalar last), ``pos_World_Device(3)`` m, ``vel_World(3)`` m/s.
Here "Device" is the primary IMU's sensor frame S (so rotating its measurements into W
and integrating reproduces ``pos``); samples are resampled to a uniform rate (default
200 Hz). ``calibration.json`` holds the IMU extrinsic and the biases that were removed.

A TLIO *dataset* is a root folder with one such folder per sequence id and the split lists
``train_list.txt``, ``val_list.txt``, ``test_list.txt`` (one id a line; ``all_ids.txt`` lists
every id), as the TLIO code reads them.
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
from mario_fg.data.files import require_input
from mario_fg.data.recording import GroundTruth, ImuStream, Recording
from mario_fg.errors import InputError
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation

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
    """A TLIO sequence in memory: ``ts_us`` (N,) µs as stored (``t`` in s), gyro/accel (N,3)
    in W, ``q_xyzw`` (N,4) of S in W, ``p``/``v`` (N,3) in W, and the calibration dictionary."""

    ts_us: np.ndarray
    gyro_w: np.ndarray
    accel_w: np.ndarray
    q_xyzw: np.ndarray
    p: np.ndarray
    v: np.ndarray
    calibration: dict

    @property
    def t(self) -> np.ndarray:
        """Timestamps in s (same clock as ``ts_us``)."""
        return self.ts_us * 1e-6


def tlio_sequence(rec: Recording, rate_hz: float = 200.0) -> TlioSequence:
    """The TLIO view of ``rec`` (primary IMU + ground truth) on a uniform ``rate_hz`` grid.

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
    calib = {
        "imu": imu.name,
        "T_B_Device": imu.T_B_S.tolist(),
        "body_frame": "Aria CPF (+X left, +Y up, +Z forward)",
        "Accelerometer": {"Bias": {"Offset": b_a.tolist()}},
        "Gyroscope": {"Bias": {"Offset": b_g.tolist()}},
    }
    return TlioSequence(
        ts_us=rec.start_ns * 1e-3 + t * 1e6,
        gyro_w=R_W_S.apply(gyro),
        accel_w=R_W_S.apply(accel),
        q_xyzw=R_W_S.as_quat(),
        p=p_s,
        v=v_s,
        calibration=calib,
    )


def write_tlio(seq: TlioSequence, folder: str | os.PathLike, device_frame: str = "IMU sensor frame") -> Path:
    """Write ``seq`` as a TLIO sequence folder (``imu0_resampled.npy`` + JSON files); returns it.

    Every column is written as given (float64), so :func:`load_tlio` gives back the same
    arrays bit for bit.
    """
    data = np.column_stack([seq.ts_us, seq.gyro_w, seq.accel_w, seq.q_xyzw, seq.p, seq.v])
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "imu0_resampled.npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, data)
    rate = float(1.0 / np.median(np.diff(seq.t))) if len(seq.t) > 1 else 0.0
    description = {
        "columns_name(width)": [f"{name}({width})" for name, width in TLIO_COLUMNS],
        "num_rows": int(len(seq.t)),
        "approximate_frequency_hz": round(rate, 6),
        "t_start_us": float(data[0, 0]) if len(data) else 0.0,
        "t_end_us": float(data[-1, 0]) if len(data) else 0.0,
        "device_frame": device_frame,
    }
    write_text_atomic(out / "imu0_resampled_description.json", json.dumps(description, indent=2))
    write_text_atomic(out / "calibration.json", json.dumps(seq.calibration, indent=2))
    return out


def export_tlio(rec: Recording, folder: str | os.PathLike, rate_hz: float = 200.0) -> Path:
    """Write ``rec`` (primary IMU + ground truth) as a TLIO sequence folder; returns it."""
    return write_tlio(tlio_sequence(rec, rate_hz), folder, device_frame=f"IMU sensor frame of {rec.imu.name}")


def load_tlio(folder: str | os.PathLike) -> TlioSequence:
    """Read a TLIO sequence folder; :class:`InputError` (one line) when files are missing or malformed."""
    d = Path(folder)
    npy = require_input(d / "imu0_resampled.npy")
    try:
        a = np.load(npy)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"{npy}: not a readable .npy file ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    if not isinstance(a, np.ndarray) or a.ndim != 2 or a.shape[1] != 17:
        raise InputError(f"{npy}: expected an (N, 17) array, got {getattr(a, 'shape', type(a).__name__)}")
    if not np.issubdtype(a.dtype, np.number):
        raise InputError(f"{npy}: expected numbers, got dtype {a.dtype}")
    a = a.astype(np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        name = next(n for n, lo, hi in _column_spans() if lo <= col < hi)
        raise InputError(f"{npy}: column {name} has NaN or Inf in {int(bad.any(axis=1).sum())} rows, first at row {row}")
    if len(a) < 2 or not np.all(np.diff(a[:, 0]) > 0):
        raise InputError(f"{npy}: ts_us must hold at least 2 strictly increasing timestamps")
    _check_ts_us(npy, a[:, 0])
    qn = np.linalg.norm(a[:, 7:11], axis=1)
    off = np.abs(qn - 1.0) > QUATERNION_NORM_TOLERANCE
    if off.any():
        row = int(np.flatnonzero(off)[0])
        raise InputError(f"{npy}: qxyzw_World_Device is not a unit quaternion in {int(off.sum())} rows (first: row {row}, norm {qn[row]:.4g})")
    calib_path = d / "calibration.json"
    calib = {}
    if calib_path.exists():
        require_input(calib_path)
        try:
            calib = json.loads(calib_path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{calib_path}: not valid JSON ({exc.__class__.__name__})") from None
        if not isinstance(calib, dict):
            raise InputError(f"{calib_path}: calibration must be a JSON object, got {type(calib).__name__}")
        if "T_B_Device" in calib:
            _calibration_extrinsic(calib, str(calib_path))
    return TlioSequence(
        ts_us=a[:, 0],
        gyro_w=a[:, 1:4],
        accel_w=a[:, 4:7],
        q_xyzw=a[:, 7:11],
        p=a[:, 11:14],
        v=a[:, 14:17],
        calibration=calib,
    )


QUATERNION_NORM_TOLERANCE = 1e-2
"""Largest deviation of |q| from 1 accepted in ``imu0_resampled.npy`` (rounding in other writers)."""
TLIO_RATE_RANGE_HZ = (10.0, 20_000.0)


def _column_spans() -> list[tuple[str, int, int]]:
    spans, lo = [], 0
    for name, width in TLIO_COLUMNS:
        spans.append((name, lo, lo + width))
        lo += width
    return spans


def _check_ts_us(npy: Path, ts: np.ndarray) -> None:
    """``ts_us`` must be microseconds: a median step giving an IMU rate in ``TLIO_RATE_RANGE_HZ``."""
    step = float(np.median(np.diff(ts)))
    rate = 1e6 / step
    lo, hi = TLIO_RATE_RANGE_HZ
    if lo <= rate <= hi:
        return
    hint = ""
    if lo <= rate / 1e6 <= hi:
        hint = ": in seconds? multiply by 1e6"
    elif lo <= rate / 1e3 <= hi:
        hint = ": in milliseconds? multiply by 1000"
    elif lo <= rate * 1e3 <= hi:
        hint = ": in nanoseconds? divide by 1000"
    raise InputError(f"{npy}: ts_us median step {step:.4g} gives a {rate:.4g} Hz IMU (expected {lo:g}-{hi:g} Hz){hint}")


def _calibration_extrinsic(calib: dict, source: str) -> np.ndarray:
    """``calib["T_B_Device"]`` (identity when absent) as a checked 4x4 rigid transform."""
    value = calib.get("T_B_Device", None)
    if value is None:
        return np.eye(4)
    try:
        T = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{source}: T_B_Device is not a 4x4 matrix of numbers") from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{source}: T_B_Device must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) <= 0 or not np.allclose(T[3], [0, 0, 0, 1]):
        raise InputError(f"{source}: T_B_Device is not a rigid transform (rotation and [0 0 0 1] last row)")
    return T


def recording_from_tlio(seq: TlioSequence, name: str = "imu0") -> Recording:
    """A :class:`Recording` from a TLIO sequence: the IMU back in its sensor frame S, ground truth of B.

    T_B_S is ``calibration["T_B_Device"]`` when present (files written here), else the
    identity (body = TLIO device frame). Measurements are rotated back with the ground-truth
    R_W_S (TLIO stores them rotated into W); B pose: T_W_B = T_W_S T_B_S⁻¹,
    v_B = v_S − R_W_B (ω_B × t_B_S).
    """
    T_B_S = _calibration_extrinsic(seq.calibration, "TLIO calibration")
    start_ns = int(np.rint(seq.ts_us[0] * 1e3))
    t = (seq.ts_us - seq.ts_us[0]) * 1e-6
    r_ws = Rotation.from_quat(seq.q_xyzw)
    gyro = r_ws.inv().apply(seq.gyro_w)
    accel = r_ws.inv().apply(seq.accel_w)
    R_B_S, r = T_B_S[:3, :3], T_B_S[:3, 3]
    r_wb = r_ws * Rotation.from_matrix(R_B_S).inv()
    p_b = seq.p - r_wb.apply(r)
    v_b = seq.v - r_wb.apply(np.cross(gyro @ R_B_S.T, r))
    imu_name = seq.calibration.get("imu", name)
    imu = ImuStream(name=imu_name if isinstance(imu_name, str) else name, t=t, gyro=gyro, accel=accel, T_B_S=T_B_S)
    gt = GroundTruth(t=t.copy(), p=p_b, q=wxyz_from_rotation(r_wb), v=v_b)
    return Recording(
        imu=imu, ground_truth=gt, start_ns=start_ns, metadata={"source": "tlio", "calibration": seq.calibration}
    )


SPLITS: tuple[str, ...] = ("train", "val", "test")
"""The TLIO dataset's split lists: ``<split>_list.txt`` in the dataset root, one sequence id a line."""


def split_list_path(root: str | os.PathLike, split: str) -> Path:
    """Path of the ``split`` list file of the dataset at ``root``."""
    return Path(root) / f"{split}_list.txt"


def read_split(root: str | os.PathLike, split: str) -> list[str]:
    """Sequence ids of one split (blank lines and ``#`` comments skipped); each must have a folder."""
    path = split_list_path(root, split)
    if not path.is_file():
        raise InputError(f"{path}: file not found (TLIO split list '{split}')")
    ids = [line.strip() for line in path.read_text(encoding="utf-8").splitlines()]
    ids = [i for i in ids if i and not i.startswith("#")]
    missing = [i for i in ids if not (Path(root) / i / "imu0_resampled.npy").is_file()]
    if missing:
        raise InputError(f"{path}: {len(missing)} listed sequences have no imu0_resampled.npy (first: {missing[0]})")
    return ids


def write_splits(root: str | os.PathLike, splits: dict[str, list[str]]) -> None:
    """Write ``<split>_list.txt`` for each split (atomically), plus ``all_ids.txt``."""
    unknown = set(splits) - set(SPLITS)
    if unknown:
        raise ValueError(f"unknown splits {sorted(unknown)}; TLIO uses {SPLITS}")
    for split, ids in splits.items():
        write_text_atomic(split_list_path(root, split), "".join(f"{i}\n" for i in ids))
    all_ids = sorted({i for ids in splits.values() for i in ids})
    write_text_atomic(Path(root) / "all_ids.txt", "".join(f"{i}\n" for i in all_ids))


def export_tlio_dataset(
    recordings: dict[str, Recording], root: str | os.PathLike, splits: dict[str, list[str]], rate_hz: float = 200.0
) -> Path:
    """Write every recording as ``root/<id>/`` and the split lists; ids in ``splits`` must be exported."""
    listed = {i for ids in splits.values() for i in ids}
    if not listed <= set(recordings):
        raise ValueError(f"split lists name sequences that are not exported: {sorted(listed - set(recordings))[:3]}")
    for seq_id, rec in recordings.items():
        export_tlio(rec, Path(root) / seq_id, rate_hz)
    write_splits(root, splits)
    return Path(root)


def is_tlio_folder(path: str | os.PathLike) -> bool:
    """True for a TLIO sequence folder (it holds ``imu0_resampled.npy``)."""
    return (Path(path) / "imu0_resampled.npy").is_file()
