"""Matching an estimate to ground truth by timestamp.

Both trajectories are evaluated at the timestamps of the one with the *lower* rate
(larger median step), restricted to the time span the two share; the other one is
interpolated there (positions and velocities linearly, orientations by slerp). A
timestamp is dropped when the interpolated trajectory has a gap around it longer than
``max_gap`` (default: 5 of its median steps), so that dropouts are not bridged silently.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Slerp

from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.eval.alignment import alignment
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation


@dataclass
class Matched:
    """Estimate and ground truth at the same timestamps ``t`` (s)."""

    t: np.ndarray
    est: Trajectory
    gt: Trajectory


def interpolate(traj: Trajectory, t: np.ndarray) -> Trajectory:
    """``traj`` at times ``t`` (inside its span): linear positions/velocities, slerp orientations."""
    p = np.column_stack([np.interp(t, traj.t, traj.p[:, k]) for k in range(3)])
    q = wxyz_from_rotation(Slerp(traj.t, rotation_from_wxyz(traj.q))(t))
    v = None
    if traj.v is not None:
        v = np.column_stack([np.interp(t, traj.t, traj.v[:, k]) for k in range(3)])
    return Trajectory(t=t, p=p, q=q, v=v)


def _median_step(traj: Trajectory) -> float:
    return float(np.median(np.diff(traj.t))) if len(traj) > 1 else np.inf


def associate(est: Trajectory, gt: Trajectory, max_gap: float | None = None) -> Matched:
    """Pair ``est`` and ``gt`` at common timestamps; raise :class:`InputError` if they barely overlap."""
    if len(est) < 2 or len(gt) < 2:
        raise InputError(f"trajectories too short to evaluate ({len(est)} estimated, {len(gt)} ground-truth poses)")
    lo, hi = max(est.t[0], gt.t[0]), min(est.t[-1], gt.t[-1])
    if hi <= lo:
        raise InputError(
            f"estimate [{est.t[0]:.3f}, {est.t[-1]:.3f}] s and ground truth [{gt.t[0]:.3f}, {gt.t[-1]:.3f}] s do not overlap in time"
        )
    base, other = (est, gt) if _median_step(est) >= _median_step(gt) else (gt, est)
    eps = 1e-9
    t = base.t[(base.t >= lo - eps) & (base.t <= hi + eps)]
    t = np.clip(t, other.t[0], other.t[-1])
    gap = max_gap if max_gap is not None else 5.0 * _median_step(other)
    idx = np.clip(np.searchsorted(other.t, t), 1, len(other) - 1)
    keep = (other.t[idx] - other.t[idx - 1]) <= gap + eps
    t = t[keep]
    if len(t) < 2:
        raise InputError("fewer than 2 matched poses between estimate and ground truth")
    if base is est:
        est_m, gt_m = _select(est, t), interpolate(gt, t)
    else:
        est_m, gt_m = interpolate(est, t), _select(gt, t)
    return Matched(t=t, est=est_m, gt=gt_m)


def _select(traj: Trajectory, t: np.ndarray) -> Trajectory:
    """The samples of ``traj`` whose timestamps are ``t`` (a subset of ``traj.t``)."""
    idx = np.clip(np.searchsorted(traj.t, t - 1e-9), 0, len(traj) - 1)
    return Trajectory(t=t, p=traj.p[idx], q=traj.q[idx], v=None if traj.v is None else traj.v[idx])


def aligned_to(traj: Trajectory, gt: Trajectory, align: str) -> Trajectory:
    """``traj`` with its positions moved by the ``align`` alignment to ``gt`` (``eval.alignment``), the one
    the metrics use: for figures that show what was scored."""
    if align == "none":
        return traj
    m = associate(traj, gt)
    R, t = alignment(m.est.p, m.gt.p, align)
    return replace(traj, p=traj.p @ R.T + t)
