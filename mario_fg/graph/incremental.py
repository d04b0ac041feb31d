"""Incremental smoothers of the classical graph: ISAM2 and an incremental fixed-lag smoother.

Both add one keyframe per update (its IMU factors, aux factors and the IMU-predicted
state) and use QR factorisation: Cholesky failed on stiff IMU models ("Indeterminate
linear system", DESIGN.md). ``isam2`` keeps every state and returns the smoothed
trajectory at the end. ``fixed-lag`` (``gtsam.IncrementalFixedLagSmoother``) marginalises
states older than ``lag_s``, so memory stays flat in the recording length; each keyframe's
pose is the estimate of the last update in which it was still inside the window. Shared
states (magnetic north psi0, hard iron) get their timestamp refreshed every update so they
are never marginalised.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, V, X
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.geometry import wxyz_from_rotation
from mario_fg.graph.builder import HARD_IRON_KEY, PSI0_KEY, ClassicalGraph, baro_bias_key, build_graph
from mario_fg.graph.config import GraphConfig
from mario_fg.graph.smoother import copy_keys, initial_values, predict_keyframe

SMOOTHERS = ("batch", "isam2", "fixed-lag")


@dataclass
class IncrementalResult:
    """Keyframe trajectory and the wall time (s) of every update."""

    trajectory: Trajectory
    update_times_s: np.ndarray


def _isam2_params() -> gtsam.ISAM2Params:
    params = gtsam.ISAM2Params()
    params.setFactorization("QR")
    params.setRelinearizeThreshold(0.01)
    return params


def _pose_velocity(estimate: gtsam.Values, k: int) -> tuple[gtsam.Pose3, np.ndarray]:
    return estimate.atPose3(X(k)), estimate.atVector(V(k))


def _keyframe_keys(cg: ClassicalGraph, k: int) -> list[int]:
    """Keys of the states of keyframe k."""
    keys = [X(k), V(k), B(k)]
    if cg.imu2 is not None:
        keys.append(C(k))
    if cg.has_baro:
        keys.append(baro_bias_key(k))
    return keys


def solve_incremental(
    rec: Recording,
    config: GraphConfig | None = None,
    smoother: str = "isam2",
    lag_s: float = 5.0,
    progress: bool = False,
) -> IncrementalResult:
    """Estimate ``rec`` keyframe by keyframe with ``smoother`` ('isam2' or 'fixed-lag')."""
    if smoother not in ("isam2", "fixed-lag"):
        raise ValueError(f"smoother must be 'isam2' or 'fixed-lag', got {smoother!r}")
    config = config or GraphConfig()
    start = initial_state(rec)
    cg = build_graph(rec, start, config)
    values = initial_values(rec, cg, start)
    n = len(cg.kf_t)
    fixed_lag = smoother == "fixed-lag"
    engine = gtsam.IncrementalFixedLagSmoother(lag_s, _isam2_params()) if fixed_lag else gtsam.ISAM2(_isam2_params())
    poses: dict[int, tuple[gtsam.Pose3, np.ndarray]] = {}
    shared = [key for key, present in ((PSI0_KEY, cg.has_mag), (HARD_IRON_KEY, cg.has_mag)) if present]
    update_times = np.zeros(n)
    for k in tqdm(range(n), desc=smoother, unit="kf", disable=not progress):
        if k > 0:
            predict_keyframe(cg, values, k - 1)
        factors = gtsam.NonlinearFactorGraph()
        for i in cg.keyframe_factors[k] + (cg.interval_factors[k - 1] if k > 0 else []):
            factors.add(cg.graph.at(i))
        new = copy_keys(values, _keyframe_keys(cg, k) + (shared if k == 0 else []))
        t0 = time.perf_counter()
        if fixed_lag:
            stamps = {key: float(cg.kf_t[k]) for key in list(new.keys()) + shared}
            engine.update(factors, new, stamps)
        else:
            engine.update(factors, new)
        estimate = engine.calculateEstimate()
        update_times[k] = time.perf_counter() - t0
        first = max(0, k - int(lag_s * config.keyframe_hz) - 1)
        for j in range(first, k + 1):
            if estimate.exists(X(j)):
                poses[j] = _pose_velocity(estimate, j)
        values.update(copy_keys(estimate, _keyframe_keys(cg, k)))
    if not fixed_lag:
        estimate = engine.calculateEstimate()
        poses = {k: _pose_velocity(estimate, k) for k in range(n)}
    p = np.array([poses[k][0].translation() for k in range(n)])
    R = np.array([poses[k][0].rotation().matrix() for k in range(n)])
    v = np.array([poses[k][1] for k in range(n)])
    traj = Trajectory(t=cg.kf_t.copy(), p=p, q=wxyz_from_rotation(Rotation.from_matrix(R)), v=v)
    return IncrementalResult(trajectory=traj, update_times_s=update_times)
