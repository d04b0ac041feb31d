"""Rigid alignment of an estimated trajectory onto ground truth (positions only, no scale).

Modes: ``none``; ``se3`` (Umeyama 1991 without scale: rotation + translation);
``yaw`` (4-DoF: rotation about world +Z + translation, the unobservable directions of
gravity-aware inertial odometry).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.geometry import rot_z

ALIGN_MODES = ("none", "se3", "yaw")


def umeyama_se3(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t minimising sum ||R src_i + t - dst_i||^2 over rotations R (det +1)."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    cov = (dst - mu_d).T @ (src - mu_s) / len(src)
    U, sv, Vt = np.linalg.svd(cov)
    if sv[1] <= 1e-12 * sv[0] or sv[0] == 0.0:
        # collinear points (e.g. two poses): the rotation about their line is free; take the smallest
        R = np.eye(3) if sv[0] == 0.0 else Rotation.align_vectors([U[:, 0]], [Vt[0]])[0].as_matrix()
        return R, mu_d - R @ mu_s
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    return R, mu_d - R @ mu_s


def align_yaw(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R = R_z(phi), t minimising sum ||R src_i + t - dst_i||^2 (closed form)."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_s, dst - mu_d
    num = np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    den = np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    R = rot_z(np.arctan2(num, den))
    return R, mu_d - R @ mu_s


def alignment(src: np.ndarray, dst: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """The transform (R, t) of ``mode`` taking ``src`` positions onto ``dst``."""
    if mode == "none":
        return np.eye(3), np.zeros(3)
    if mode == "se3":
        return umeyama_se3(src, dst)
    if mode == "yaw":
        return align_yaw(src, dst)
    raise ValueError(f"unknown alignment mode {mode!r}; choose one of {', '.join(ALIGN_MODES)}")
