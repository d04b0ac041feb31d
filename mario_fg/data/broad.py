"""Reader for BROAD trials (Laidig et al., Data 6(7), 2021), one HDF5 file per trial.

Datasets: ``imu_gyr`` (N,3) rad/s, ``imu_acc`` (N,3) m/s², ``imu_mag`` (N,3) µT, all in the IMU
frame; optional ``opt_quat`` (N,4) w,x,y,z orientation of the IMU w.r.t. ENU from optical motion
capture (NaN where the markers were lost), ``movement`` (N,) bool; attribute ``sampling_rate`` Hz.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from mario_fg.data.files import require_input
from mario_fg.errors import InputError

_IMU_DATASETS = ("imu_gyr", "imu_acc", "imu_mag")


@dataclass(frozen=True)
class BroadTrial:
    """One BROAD trial. ``t`` in s from the first sample; IMU arrays in the IMU frame."""

    name: str
    rate_hz: float
    t: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    opt_quat: np.ndarray | None
    movement: np.ndarray | None


def _numeric(f: h5py.File, key: str, p: Path) -> np.ndarray:
    """Dataset ``key`` as float64; :class:`InputError` when it is a group or not numeric."""
    obj = f[key]
    if not isinstance(obj, h5py.Dataset) or not (np.issubdtype(obj.dtype, np.number) or np.issubdtype(obj.dtype, np.bool_)):
        raise InputError(f"{p}: {key} must be a numeric dataset")
    return np.asarray(obj[()], dtype=np.float64)


def load_broad_trial(path: str | os.PathLike) -> BroadTrial:
    """Read a BROAD trial; raises :class:`InputError` (one line) on a missing or malformed file."""
    p = require_input(path)
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise InputError(f"{p}: not a readable HDF5 file ({exc.__class__.__name__})") from None
    with f:
        missing = [k for k in _IMU_DATASETS if k not in f]
        if missing:
            raise InputError(f"{p}: not a BROAD trial, missing dataset(s) {', '.join(missing)}")
        if "sampling_rate" not in f.attrs:
            raise InputError(f"{p}: not a BROAD trial, missing attribute sampling_rate")
        value = f.attrs["sampling_rate"]
        try:
            rate = float(np.asarray(value).item())
        except (TypeError, ValueError):
            raise InputError(f"{p}: sampling_rate must be one number in Hz, got {value!r:.40}") from None
        arrays = {k: _numeric(f, k, p) for k in _IMU_DATASETS}
        opt = _numeric(f, "opt_quat", p) if "opt_quat" in f else None
        mov = _numeric(f, "movement", p).astype(bool) if "movement" in f else None
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"{p}: sampling_rate must be positive, got {rate}")
    n = len(arrays["imu_gyr"])
    for k, a in arrays.items():
        if a.shape != (n, 3):
            raise InputError(f"{p}: {k} has shape {a.shape}, expected ({n}, 3)")
        if not np.all(np.isfinite(a)):
            raise InputError(f"{p}: {k} contains non-finite values")
    if n < 2:
        raise InputError(f"{p}: needs at least 2 samples, got {n}")
    if opt is not None and opt.shape != (n, 4):
        raise InputError(f"{p}: opt_quat has shape {opt.shape}, expected ({n}, 4)")
    if mov is not None and mov.shape != (n,):
        raise InputError(f"{p}: movement has shape {mov.shape}, expected ({n},)")
    return BroadTrial(
        name=p.stem,
        rate_hz=rate,
        t=np.arange(n) / rate,
        gyr=arrays["imu_gyr"],
        acc=arrays["imu_acc"],
        mag=arrays["imu_mag"],
        opt_quat=opt,
        movement=mov,
    )
