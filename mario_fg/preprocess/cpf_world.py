"""The paper's CPF-world frame (supplement, "Coordinate Details"), an export/reporting option.

Stage 1, device -> CPF: T_world_cpf(t) = T_world_device(t) @ T_device_cpf (the paper states the
rotation part; the translation moves the origin to the central pupil point).
Stage 2, CPF -> CPF-world: at the reference time t0 (30 s after the start, to let SLAM settle;
the first pose when the sequence is shorter), the CPF forward axis z = R_world_cpf(t0) e_z is
projected onto the horizontal plane; the CPF-world axes in world coordinates are
y = (0, 0, 1) (up), z = z_hor / ||z_hor||, x = y x z, i.e. R_world_cpfw = [x y z]; positions
p_cpfw = R_world_cpfw^T (p_world - p_ref) with p_ref the position at t0, and orientations
R_cpfw_cpf = R_world_cpfw^T R_world_cpf. The input world must be gravity aligned with Z up.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.trajectory import Trajectory
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation

REFERENCE_TIME_S = 30.0


def device_to_cpf(traj_device: Trajectory, T_device_cpf: np.ndarray) -> Trajectory:
    """Stage 1: poses of the device frame in the world -> poses of the CPF in the world.

    Velocities are dropped: the CPF origin's velocity differs from the device origin's by
    omega x r, which a pose trajectory does not carry.
    """
    r_wd = rotation_from_wxyz(traj_device.q)
    R_dc = T_device_cpf[:3, :3]
    p = traj_device.p + r_wd.apply(T_device_cpf[:3, 3])
    q = wxyz_from_rotation(r_wd * Rotation.from_matrix(R_dc))
    return Trajectory(t=traj_device.t, p=p, q=q)


def cpf_world_rotation(q_world_cpf_t0: np.ndarray) -> np.ndarray:
    """R_world_cpfw (3x3) from the CPF attitude (wxyz) at the reference time."""
    z = rotation_from_wxyz(q_world_cpf_t0).apply(np.array([0.0, 0.0, 1.0]))
    z_hor = np.array([z[0], z[1], 0.0])
    norm = np.linalg.norm(z_hor)
    if norm < 1e-6:
        raise ValueError("the CPF forward axis is vertical at the reference time; heading undefined")
    z_axis = z_hor / norm
    y_axis = np.array([0.0, 0.0, 1.0])
    return np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis])


def reference_index(t: np.ndarray, t0_s: float = REFERENCE_TIME_S) -> int:
    """Index of the pose nearest to ``t0_s`` after the start (the first pose if the sequence is shorter)."""
    target = t[0] + t0_s
    if target > t[-1]:
        return 0
    return int(np.argmin(np.abs(t - target)))


def to_cpf_world(traj_cpf: Trajectory, t0_s: float = REFERENCE_TIME_S) -> tuple[Trajectory, np.ndarray, np.ndarray]:
    """Stage 2: CPF poses in a Z-up world -> CPF-world. Returns (trajectory, R_world_cpfw, p_ref)."""
    k = reference_index(traj_cpf.t, t0_s)
    R = cpf_world_rotation(traj_cpf.q[k])
    p_ref = traj_cpf.p[k].copy()
    p = (traj_cpf.p - p_ref) @ R
    q = wxyz_from_rotation(Rotation.from_matrix(R.T) * rotation_from_wxyz(traj_cpf.q))
    v = None if traj_cpf.v is None else traj_cpf.v @ R
    return Trajectory(t=traj_cpf.t, p=p, q=q, v=v), R, p_ref
