"""Virtual sensors on an external trajectory, e.g. a real head trajectory from Aria MPS.

``mps_cpf_poses`` reads an MPS ``closed_loop_trajectory.csv`` with :mod:`mario_fg.data.mps`
(pose of the Aria *device* frame in the MPS world, Z up) and converts it to the CPF:
``T_W_CPF = T_W_Device @ T_Device_CPF``. The poses are lightly smoothed and resampled
before the quintic spline, so accelerations do not amplify the MPS pose noise.
"""

from __future__ import annotations

import os

import numpy as np
from scipy.ndimage import gaussian_filter1d

from mario_fg.data.mps import ground_truth_from_mps, read_mps_trajectory
from mario_fg.data.recording import GroundTruth, Recording
from mario_fg.geometry import rotation_from_wxyz
from mario_fg.sim.config import SimConfig
from mario_fg.sim.device import T_DEVICE_CPF
from mario_fg.sim.simulate import sensors_on_trajectory, site_metadata
from mario_fg.sim.trajectory import DeviceTrajectory, cpf_angles


def mps_cpf_poses(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (N,) s from the first pose, CPF positions (N,3) m and R_W_CPF (N,3,3) of an MPS trajectory
    CSV, read and levelled by :mod:`mario_fg.data.mps` (Z-up world)."""
    traj = read_mps_trajectory(path)
    gt, _ = ground_truth_from_mps(traj, T_DEVICE_CPF, int(traj.t_ns[0]))
    return gt.t, gt.p, rotation_from_wxyz(gt.q).as_matrix()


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
    t, p, R = mps_cpf_poses(path)
    return virtual_recording(trajectory_from_poses(t, p, R), cfg, source=str(path))
