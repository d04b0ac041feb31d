"""Virtual sensors on an external trajectory, e.g. a real head trajectory from Aria MPS.

``read_mps_trajectory`` parses an MPS ``closed_loop_trajectory.csv`` (columns
``tracking_timestamp_us``, ``tx/ty/tz_world_device``, ``qx/qy/qz/qw_world_device``: pose of
the Aria *device* frame in the MPS world, Z up) and converts it to the CPF:
``T_W_CPF = T_W_Device @ T_Device_CPF``. The poses are lightly smoothed and resampled
before the quintic spline, so accelerations do not amplify the MPS pose noise.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import GroundTruth, Recording
from mario_fg.errors import InputError
from mario_fg.sim.config import SimConfig
from mario_fg.sim.device import T_DEVICE_CPF
from mario_fg.sim.simulate import sensors_on_trajectory, site_metadata
from mario_fg.sim.trajectory import DeviceTrajectory, cpf_angles

_MPS_COLUMNS = (
    "tracking_timestamp_us",
    "tx_world_device",
    "ty_world_device",
    "tz_world_device",
    "qx_world_device",
    "qy_world_device",
    "qz_world_device",
    "qw_world_device",
)


def read_mps_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (N,) s from the first pose, CPF positions (N,3) m and R_W_CPF (N,3,3)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    with p.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or any(c not in header for c in _MPS_COLUMNS):
            raise InputError(f"{p}: not an MPS trajectory CSV (needs columns {', '.join(_MPS_COLUMNS)})")
        idx = [header.index(c) for c in _MPS_COLUMNS]
        try:
            rows = np.array([[float(r[i]) for i in idx] for r in reader if r], dtype=np.float64)
        except (ValueError, IndexError) as exc:
            raise InputError(f"{p}: malformed row ({exc})") from exc
    if len(rows) < 10:
        raise InputError(f"{p}: only {len(rows)} poses")
    t = (rows[:, 0] - rows[0, 0]) * 1e-6
    R_W_D = Rotation.from_quat(rows[:, 4:8]).as_matrix()
    T_D_C = T_DEVICE_CPF
    pos = rows[:, 1:4] + R_W_D @ T_D_C[:3, 3]
    return t, pos, R_W_D @ T_D_C[:3, :3]


def trajectory_from_poses(
    t: np.ndarray, p: np.ndarray, R_W_B: np.ndarray, rate_hz: float = 100.0, smooth_s: float = 0.01
) -> DeviceTrajectory:
    """A C4 trajectory through (smoothed, resampled) poses of B in W."""
    ang = cpf_angles(R_W_B)
    tu = np.arange(t[0], t[-1], 1.0 / rate_hz)
    sig = smooth_s / np.median(np.diff(t))
    x = gaussian_filter1d(np.hstack([p, ang]), sig, axis=0, mode="nearest") if sig > 0 else np.hstack([p, ang])
    xu = np.column_stack([np.interp(tu, t, x[:, i]) for i in range(6)])
    return DeviceTrajectory(tu - tu[0], xu[:, :3], xu[:, 3:])


def virtual_recording(traj: DeviceTrajectory, cfg: SimConfig | None = None, source: str = "external") -> Recording:
    """Both IMUs, magnetometer and barometer (as in :func:`mario_fg.sim.simulate`) along ``traj``."""
    cfg = cfg or SimConfig()
    rng = np.random.default_rng([cfg.seed, 0x71])
    t_gt = np.arange(0.0, traj.t1 - traj.t0, 1.0 / cfg.gt_rate_hz)
    p, q, v = traj.states(t_gt + traj.t0)
    streams, errors = sensors_on_trajectory(traj, cfg, rng, p[:: max(1, len(p) // 2000)])
    gt = GroundTruth(t=t_gt, p=p, q=q, v=v)
    meta = {
        "source": f"mario_fg.sim.virtual ({source})",
        "seed": cfg.seed,
        "site": site_metadata(cfg),
        "sim_config": cfg.to_dict(),
        "sensor_errors": errors,
    }
    return Recording(ground_truth=gt, metadata=meta, **streams)


def virtual_recording_from_mps(path: str | os.PathLike, cfg: SimConfig | None = None) -> Recording:
    """Virtual sensors along an MPS ``closed_loop_trajectory.csv``."""
    t, p, R = read_mps_trajectory(path)
    return virtual_recording(trajectory_from_poses(t, p, R), cfg, source=str(path))
