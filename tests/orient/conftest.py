"""Fixtures for the orientation tests: noise-free synthetic IMU + magnetometer trials.

Helpers are handed out as fixtures because the suite runs with --import-mode=importlib.
"""

from __future__ import annotations

from collections.abc import Callable

import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

G = 9.81
FIELD_W = np.array([0.0, 15.5, -41.0])
"""Earth field in ENU, µT (BROAD's lab: north and down, dip ≈ −69°)."""


def _true_rotation(t: np.ndarray, still_s: float) -> Rotation:
    """R_W_B(t): still until ``still_s``, then smooth yaw/pitch/roll sinusoids (rad)."""
    s = np.clip(t - still_s, 0.0, None)
    ramp = 1.0 - np.exp(-((s / 1.5) ** 2))
    yaw = 0.3 + ramp * (1.2 * np.sin(0.7 * s) + 0.4 * np.sin(1.9 * s))
    pitch = ramp * 0.5 * np.sin(1.1 * s + 0.3)
    roll = ramp * 0.4 * np.sin(0.9 * s + 1.0)
    return Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]))


@pytest.fixture
def synthetic_trial() -> Callable[..., dict]:
    """Factory: ``make(duration_s, rate_hz, still_s, gyro_bias, seed, noise)`` -> dict with t (s),
    gyr (rad/s), acc (m/s²), mag (µT), q_true (w,x,y,z, R_W_B in ENU).

    Gyro samples are the exact mean rates over the interval ending at each sample,
    Log(R_{i-1}^T R_i)/dt (sample 0 repeats sample 1); acc = R^T·(0,0,g); mag = R^T·FIELD_W.
    ``noise`` scales white noise (gyro 0.002 rad/s, acc 0.02 m/s², mag 0.3 µT per sample).
    """

    def make(
        duration_s: float = 30.0,
        rate_hz: float = 100.0,
        still_s: float = 3.0,
        gyro_bias: tuple[float, float, float] = (0.01, -0.02, 0.015),
        seed: int = 0,
        noise: float = 0.0,
    ) -> dict:
        t = np.arange(int(duration_s * rate_hz)) / rate_hz
        rot = _true_rotation(t, still_s)
        rel = (rot[:-1].inv() * rot[1:]).as_rotvec() * rate_hz
        gyr = np.vstack([rel[:1], rel]) + np.asarray(gyro_bias)
        acc = rot.inv().apply(np.array([0.0, 0.0, G]))
        mag = rot.inv().apply(FIELD_W)
        rng = np.random.default_rng(seed)
        gyr = gyr + noise * 0.002 * rng.standard_normal(gyr.shape)
        acc = acc + noise * 0.02 * rng.standard_normal(acc.shape)
        mag = mag + noise * 0.3 * rng.standard_normal(mag.shape)
        q = rot.as_quat()[:, [3, 0, 1, 2]]
        return {"t": t, "gyr": gyr, "acc": acc, "mag": mag, "q_true": q, "rate_hz": rate_hz}

    return make


@pytest.fixture
def write_broad() -> Callable[..., None]:
    """Factory: ``write(path, trial)`` stores a synthetic trial in BROAD's HDF5 layout."""

    def write(path, trial: dict) -> None:
        with h5py.File(path, "w") as f:
            f.attrs["sampling_rate"] = trial["rate_hz"]
            f["imu_gyr"] = trial["gyr"]
            f["imu_acc"] = trial["acc"]
            f["imu_mag"] = trial["mag"]
            f["opt_quat"] = trial["q_true"]
            f["movement"] = np.ones(len(trial["t"]), dtype=bool)

    return write
