"""Trajectory metrics of the paper (section 4.3), as fixed in ``docs/metrics.md``.

On matched samples (see :mod:`mario_fg.eval.association`) after the chosen alignment:

* ``ate`` = sqrt(mean ||p_est - p_gt||^2); ``ate_h`` the same over x, y; ``ate_v`` over z.
* ``rte_1s``, ``rte_5s``: over every window [t_i, t_i + dt] (the sample nearest to
  t_i + dt, within half a median step), e_i = ||(p_j - p_i) - (p_est_j - p_est_i)||;
  the mean of e_i (paper text) and, under ``*_rmse``, the RMSE (official code).
* ``drift_pct`` = 100 * ||p_est_end - p_gt_end|| / ground-truth path length (official
  MARIO / TLIO code; not the paper text's window-wise ratio).
* ``rot_rmse_deg``: RMSE of the rotation angle of q_gt^-1 * q_est (aligned), degrees.
* ``heading_rmse_deg``: RMSE of the wrapped difference of the body forward axis' azimuths
  (``geometry.heading``; the yaw a magnetometer observes), degrees.

Metrics that cannot be computed (e.g. RTE-5s on a 3 s trajectory) are NaN in memory and
``null`` in JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.trajectory import Trajectory
from mario_fg.eval.alignment import alignment
from mario_fg.eval.association import associate
from mario_fg.geometry import heading, rotation_from_wxyz, wrap_angle, wxyz_from_rotation

METRIC_KEYS = ("ate", "ate_h", "ate_v", "rte_1s", "rte_5s", "rte_1s_rmse", "rte_5s_rmse", "drift_pct", "rot_rmse_deg", "heading_rmse_deg")
RTE_WINDOWS_S = (1.0, 5.0)


@dataclass
class Evaluation:
    """Metrics of one sequence plus the per-window RTE errors (for CDF plots)."""

    metrics: dict[str, float]
    align: str
    n_poses: int
    duration_s: float
    path_length_m: float
    rte_errors: dict[str, np.ndarray] = field(default_factory=dict)

    def to_json(self) -> dict:
        """JSON-ready dict: metric keys at top level (NaN as None), plus context."""
        out: dict = {k: _finite_or_none(v) for k, v in self.metrics.items()}
        out.update(align=self.align, n_poses=self.n_poses, duration_s=self.duration_s, path_length_m=self.path_length_m)
        return out


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def ate(p_est: np.ndarray, p_gt: np.ndarray) -> tuple[float, float, float]:
    """(total, horizontal, vertical) absolute trajectory error, m."""
    d = p_est - p_gt
    return (
        float(np.sqrt(np.mean(np.sum(d**2, axis=1)))),
        float(np.sqrt(np.mean(np.sum(d[:, :2] ** 2, axis=1)))),
        float(np.sqrt(np.mean(d[:, 2] ** 2))),
    )


def rte_errors(t: np.ndarray, p_est: np.ndarray, p_gt: np.ndarray, window_s: float) -> np.ndarray:
    """Per-window relative translation errors (m) over windows of ``window_s`` seconds."""
    if len(t) < 2:
        return np.empty(0)
    tol = 0.5 * float(np.median(np.diff(t))) + 1e-9
    target = t + window_s
    j = np.clip(np.searchsorted(t, target), 1, len(t) - 1)
    j = np.where(np.abs(t[j - 1] - target) < np.abs(t[j] - target), j - 1, j)
    ok = np.abs(t[j] - target) <= tol
    i = np.flatnonzero(ok)
    j = j[ok]
    d = (p_gt[j] - p_gt[i]) - (p_est[j] - p_est[i])
    return np.linalg.norm(d, axis=1)


def path_length(p: np.ndarray) -> float:
    """Length (m) of the polyline through ``p``."""
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def drift_pct(p_est: np.ndarray, p_gt: np.ndarray) -> float:
    """100 * end-point error / ground-truth path length (NaN for a zero-length path)."""
    length = path_length(p_gt)
    return 100.0 * float(np.linalg.norm(p_est[-1] - p_gt[-1])) / length if length > 0 else math.nan


def rotation_rmse_deg(q_est: np.ndarray, q_gt: np.ndarray) -> float:
    """RMSE of the angle of q_gt^-1 q_est, degrees."""
    err = rotation_from_wxyz(q_gt).inv() * rotation_from_wxyz(q_est)
    return float(np.degrees(np.sqrt(np.mean(err.magnitude() ** 2))))


def heading_rmse_deg(q_est: np.ndarray, q_gt: np.ndarray) -> float:
    """RMSE of the wrapped forward-axis azimuth difference, degrees."""
    err = wrap_angle(heading(rotation_from_wxyz(q_est).as_matrix()) - heading(rotation_from_wxyz(q_gt).as_matrix()))
    return float(np.degrees(np.sqrt(np.mean(err**2))))


def evaluate_trajectories(est: Trajectory, gt: Trajectory, align: str = "none") -> Evaluation:
    """All metrics of ``est`` against ``gt`` (matched by timestamp, then aligned by ``align``)."""
    m = associate(est, gt)
    R, t_align = alignment(m.est.p, m.gt.p, align)
    p_est = m.est.p @ R.T + t_align
    q_est = m.est.q
    if align != "none":
        q_est = wxyz_from_rotation(Rotation.from_matrix(R) * rotation_from_wxyz(m.est.q))
    a, a_h, a_v = ate(p_est, m.gt.p)
    metrics = {"ate": a, "ate_h": a_h, "ate_v": a_v}
    errors: dict[str, np.ndarray] = {}
    for w in RTE_WINDOWS_S:
        key = f"rte_{w:g}s"
        e = rte_errors(m.t, p_est, m.gt.p, w)
        errors[key] = e
        metrics[key] = float(np.mean(e)) if len(e) else math.nan
        metrics[f"{key}_rmse"] = float(np.sqrt(np.mean(e**2))) if len(e) else math.nan
    metrics["drift_pct"] = drift_pct(p_est, m.gt.p)
    metrics["rot_rmse_deg"] = rotation_rmse_deg(q_est, m.gt.q)
    metrics["heading_rmse_deg"] = heading_rmse_deg(q_est, m.gt.q)
    return Evaluation(
        metrics={k: metrics[k] for k in METRIC_KEYS},
        align=align,
        n_poses=len(m.t),
        duration_s=float(m.t[-1] - m.t[0]),
        path_length_m=path_length(m.gt.p),
        rte_errors=errors,
    )


def aggregate(evaluations: list[Evaluation]) -> dict[str, dict[str, float | None]]:
    """Mean and standard deviation (ddof = 0) of every metric over sequences, ignoring NaN."""
    out: dict[str, dict[str, float | None]] = {}
    for k in METRIC_KEYS:
        x = np.array([e.metrics[k] for e in evaluations], dtype=np.float64)
        x = x[np.isfinite(x)]
        out[k] = {
            "mean": _finite_or_none(float(np.mean(x))) if len(x) else None,
            "std": _finite_or_none(float(np.std(x))) if len(x) else None,
            "n": int(len(x)),
        }
    return out


def rte_cdf(errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sorted errors, cumulative fraction) for an RTE CDF plot."""
    e = np.sort(np.asarray(errors))
    return e, np.arange(1, len(e) + 1) / max(len(e), 1)
