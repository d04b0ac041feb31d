"""Incremental smoothers of the classical graph: ISAM2 and an incremental fixed-lag smoother.

Both add one keyframe per update (its IMU factors, aux factors and the IMU-predicted
state) and use QR factorisation: Cholesky failed on stiff IMU models ("Indeterminate
linear system", docs/graph.md). ``isam2`` keeps every state and returns the smoothed
trajectory at the end. ``fixed-lag`` (:class:`~mario_fg.graph.fixed_lag.TimeOrderedFixedLag`,
ISAM2 with the keyframes eliminated in time order) marginalises states older than ``lag_s``;
each keyframe's pose is the estimate of the last update in which it was still inside the lag.
Shared states (magnetic north psi0, hard iron) are never marginalised. Relinearisation reaches
back ``relin_window_s`` (``RELIN_WINDOW_S``) seconds; older keyframes keep their linearisation
point until they leave the lag (None: the whole lag, gtsam's ``IncrementalFixedLagSmoother``).

So that memory stays flat in the recording's length, the fixed-lag smoother works in
windows of ``window_s`` (``WINDOW_S``) seconds, read one at a time
(:mod:`mario_fg.data.windows`, also straight from an HDF5 file): the graph of a window is
built, solved keyframe by keyframe and dropped. At the window's boundary keyframe b (the
last on an IMU sample at or before ``t_a + window_s``) the posterior marginal on b's states
and the shared states, given the data up to b, is handed to the next window as a linear
prior (:class:`Handover`); the window itself goes on for ``lag_s`` more so that the
keyframes up to b get their full smoothing, and the next window starts at b. Up to
linearisation points (the prior is linearised at b's filtering estimate) this is the same
estimator as one window over the whole recording. The second IMU's clock offset is
estimated on the first window and applied to the later ones. Within a window, the factors
and preintegrated measurements handed to the smoother are released as it goes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, V, X
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.data.windows import MemoryWindows, RecordingWindows
from mario_fg.estimate.strapdown import NavState, initial_state
from mario_fg.geometry import wxyz_from_rotation
from mario_fg.graph.builder import HARD_IRON_KEY, PSI0_KEY, ClassicalGraph, baro_bias_key, build_graph
from mario_fg.graph.config import FIXED_LAG_S, GraphConfig
from mario_fg.graph.fixed_lag import GtsamFixedLag, TimeOrderedFixedLag
from mario_fg.graph.smoother import copy_keys, initial_values, predict_keyframe
from mario_fg.preprocess.time_offset import shifted

SMOOTHERS = ("batch", "isam2", "fixed-lag")
FIXED_LAG_ENGINES = {"time-ordered": TimeOrderedFixedLag, "gtsam": GtsamFixedLag}
"""The fixed-lag smoother's engines: ours (the default) and gtsam's, the reference it is measured against."""
WINDOW_S = 300.0
"""Seconds of recording per window of the fixed-lag smoother (graph built and held per window)."""
RELIN_WINDOW_S = 3.0
"""Seconds back from the newest keyframe that the fixed-lag smoother relinearises (docs/graph.md)."""


@dataclass
class IncrementalResult:
    """Keyframe trajectory, and the wall time (s) and keyframe time (s) of every update
    (keyframes in the overlap of two windows are updated twice)."""

    trajectory: Trajectory
    update_times_s: np.ndarray
    update_t: np.ndarray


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


def _release_interval(cg: ClassicalGraph, k: int) -> None:
    """Drop the preintegrated measurements of interval k once the smoother holds its factors."""
    cg.imu1.pims[k] = None
    if cg.imu2 is not None:
        cg.imu2.pims[k] = None


@dataclass
class Handover:
    """What one window passes to the next: its boundary keyframe and a Gaussian prior there.

    ``factors`` are the marginal of the smoother's posterior, after the boundary keyframe's
    update, on that keyframe's states and the shared states, renamed to the next window's
    keys (keyframe 0); ``values`` is their linearisation point under those keys.
    """

    t: float
    start: NavState
    factors: list[gtsam.NonlinearFactor]
    values: gtsam.Values


_TANGENT_DIM = {"x": 6, "v": 3, "b": 6, "c": 6, "h": 1, "m": 1, "i": 3}
TIE_SIGMA = 1e-6
"""Tangent-space sigma of the tie between a boundary state and its next-window name."""
VAGUE_SIGMA = 1e3
"""Sigma of the vague prior on every handed-over state (tangent units: rad, m, m/s, ...)."""


def _handover(engine: TimeOrderedFixedLag | GtsamFixedLag, cg: ClassicalGraph, k: int, shared: list[int]) -> Handover:
    """The marginal on keyframe k's states and ``shared`` (see :class:`Handover`).

    The smoother's factors are linearised at its estimate; stiff ties (``TIE_SIGMA``, not
    hard constraints: those would stay in the marginal as constraints) join each state of
    keyframe k to its keyframe-0 name; eliminating everything else leaves the marginal. A
    vague prior (``VAGUE_SIGMA``) on every handed-over state keeps a state the window barely
    informed (a second-IMU bias while the head is still) from making the next window's system
    indeterminate.
    """
    estimate = engine.calculateEstimate()
    old = _keyframe_keys(cg, k) + shared
    new = _keyframe_keys(cg, 0) + shared
    linear = gtsam.GaussianFactorGraph()
    graph = engine.getFactors()
    for i in range(graph.size()):
        factor = graph.at(i)
        if factor is not None:
            linear.push_back(factor.linearize(estimate))
    for a, b in zip(old, new):
        if a != b:
            d = _TANGENT_DIM[chr(gtsam.Symbol(a).chr())]
            linear.push_back(gtsam.JacobianFactor(a, np.eye(d), b, -np.eye(d), np.zeros(d), gtsam.noiseModel.Isotropic.Sigma(d, TIE_SIGMA)))
    keys = gtsam.KeyVector()
    for key in new:
        keys.append(key)
    marginal = linear.marginal(keys, gtsam.EliminateQR)  # QR: the stiff ties defeat Cholesky
    values = copy_keys(estimate, old, rename=dict(zip(old, new)))
    pose, v = _pose_velocity(estimate, k)
    start = NavState(t=float(cg.kf_t[k]), q=wxyz_from_rotation(Rotation.from_matrix(pose.rotation().matrix())), p=pose.translation(), v=v)
    factors = [gtsam.LinearContainerFactor(marginal.at(i), values) for i in range(marginal.size())]
    for key in new:
        d = _TANGENT_DIM[chr(gtsam.Symbol(key).chr())]
        vague = gtsam.JacobianFactor(key, np.eye(d), np.zeros(d), gtsam.noiseModel.Isotropic.Sigma(d, VAGUE_SIGMA))
        factors.append(gtsam.LinearContainerFactor(vague, values))
    return Handover(t=float(cg.kf_t[k]), start=start, factors=factors, values=values)


@dataclass
class _WindowResult:
    t: np.ndarray
    poses: list[tuple[gtsam.Pose3, np.ndarray]]
    update_times_s: list[float]
    update_t: list[float]
    handover: Handover | None
    imu2_offset_s: float


def _solve_window(
    rec: Recording,
    config: GraphConfig,
    smoother: str,
    lag_s: float,
    handover: Handover | None,
    t_cut: float | None,
    progress: bool,
    on_update: Callable[[float], None] | None,
    start: NavState | None = None,
    relin_window_s: float | None = RELIN_WINDOW_S,
    engine_name: str = "time-ordered",
) -> _WindowResult:
    """One window: keyframes from the start (or ``handover``) on; poses up to the last keyframe at or before ``t_cut``."""
    if handover is not None:
        start = handover.start
    elif start is None:
        start = initial_state(rec)
    cg = build_graph(rec, start, config)
    n = len(cg.kf_t)
    values = initial_values(rec, cg, start) if handover is None else handover.values
    fixed_lag = smoother == "fixed-lag"
    shared = [key for key in (PSI0_KEY, HARD_IRON_KEY) if values.exists(key)]
    if fixed_lag:
        relin_keyframes = None if relin_window_s is None else max(1, round(relin_window_s * config.keyframe_hz))
        engine = FIXED_LAG_ENGINES[engine_name](lag_s, _isam2_params(), shared, relin_keyframes)
    else:
        engine = gtsam.ISAM2(_isam2_params())
    on_samples = np.isin(cg.kf_t, rec.imu.t)
    last = n - 1
    if t_cut is not None:
        last = int(np.flatnonzero(on_samples[: int(np.searchsorted(cg.kf_t, t_cut, "right"))])[-1])
    poses: dict[int, tuple[gtsam.Pose3, np.ndarray]] = {}
    update_times: list[float] = []
    update_t: list[float] = []
    result_handover = None
    for k in tqdm(range(n), desc=smoother, unit="kf", disable=not progress):
        factors = gtsam.NonlinearFactorGraph()
        if k > 0:
            predict_keyframe(cg, values, k - 1)
            if fixed_lag:
                _release_interval(cg, k - 1)
        if k == 0 and handover is not None:
            for factor in handover.factors:
                factors.add(factor)
            indices = []
        else:
            indices = cg.keyframe_factors[k] + (cg.interval_factors[k - 1] if k > 0 else [])
        for i in indices:
            factors.add(cg.graph.at(i))
            if fixed_lag:
                cg.graph.remove(i)
        new = copy_keys(values, _keyframe_keys(cg, k) + (shared if k == 0 else []))
        t0 = time.perf_counter()
        if fixed_lag:
            engine.update(factors, new, k, float(cg.kf_t[k]))
        else:
            engine.update(factors, new)
        estimate = engine.calculateEstimate()
        update_times.append(time.perf_counter() - t0)
        update_t.append(float(cg.kf_t[k]))
        first = max(0, k - int(lag_s * config.keyframe_hz) - 1)
        for j in range(first, min(k, last) + 1):
            if estimate.exists(X(j)):
                poses[j] = _pose_velocity(estimate, j)
        values.update(copy_keys(estimate, _keyframe_keys(cg, k)))
        if on_update is not None:
            on_update(float(cg.kf_t[k]))
        if t_cut is not None and k == last:
            result_handover = _handover(engine, cg, k, shared)
    if not fixed_lag:
        estimate = engine.calculateEstimate()
        poses = {k: _pose_velocity(estimate, k) for k in range(n)}
    first = 0 if handover is None else 1
    keep = range(first, last + 1)
    return _WindowResult(
        t=cg.kf_t[first : last + 1],
        poses=[poses[k] for k in keep],
        update_times_s=update_times,
        update_t=update_t,
        handover=result_handover,
        imu2_offset_s=cg.imu2_offset_s,
    )


def solve_incremental(
    rec: Recording | RecordingWindows,
    config: GraphConfig | None = None,
    smoother: str = "isam2",
    lag_s: float = FIXED_LAG_S,
    progress: bool = False,
    on_update: Callable[[float], None] | None = None,
    window_s: float = WINDOW_S,
    start: NavState | None = None,
    relin_window_s: float | None = RELIN_WINDOW_S,
    engine: str = "time-ordered",
) -> IncrementalResult:
    """Estimate ``rec`` keyframe by keyframe with ``smoother`` ('isam2' or 'fixed-lag').

    ``rec`` is a recording in memory or :class:`~mario_fg.data.windows.RecordingWindows`
    (e.g. ``FileWindows(path)``, read from disk window by window). The fixed-lag smoother
    builds and solves the graph in windows of ``window_s`` seconds (each extended by the
    lag, see the module docstring); ISAM2 keeps every state and runs as one window.
    ``on_update(t)`` is called after every update with the keyframe's time (s; benchmarks
    sample memory and time there). ``start``: the first keyframe's state (default
    :func:`initial_state` of the first window). ``relin_window_s``: how far back (s) the
    fixed-lag smoother relinearises (None: the whole lag); ``engine``: the fixed-lag engine, a key of
    ``FIXED_LAG_ENGINES`` ('gtsam' relinearises the whole lag). The incremental smoothers keep an IMU-bias state
    per keyframe (``config.bias_node_s`` is not used): the lag and the windows' hand-over are per
    keyframe, and a node's bias would be read by keyframes on both sides of them.
    """
    if smoother not in ("isam2", "fixed-lag"):
        raise ValueError(f"smoother must be 'isam2' or 'fixed-lag', got {smoother!r}")
    if engine not in FIXED_LAG_ENGINES:
        raise ValueError(f"engine must be one of {sorted(FIXED_LAG_ENGINES)}, got {engine!r}")
    config = dataclasses.replace(config or GraphConfig(), bias_node_s=None)
    source = MemoryWindows(rec) if isinstance(rec, Recording) else rec
    t_first, t_last = float(source.imu_t[0]), float(source.imu_t[-1])
    step = 1.0 / config.keyframe_hz
    if smoother == "isam2" or window_s >= t_last - t_first:
        window_s = math.inf
    parts, update_times, update_t = [], [], []
    t_a, handover, window_config = t_first, None, config
    while True:
        final = t_a + window_s + lag_s + 2 * step >= t_last
        t_cut = None if final else t_a + window_s
        t_b = t_last if final else t_a + window_s + lag_s + 2 * step
        rec_w = source.window(t_a, t_b)
        if handover is not None and rec_w.imu2 is not None:
            rec_w.imu2 = shifted(rec_w.imu2, parts[0].imu2_offset_s)
        part = _solve_window(rec_w, window_config, smoother, lag_s, handover, t_cut, progress, on_update, start, relin_window_s, engine)
        # the second IMU's clock offset is estimated once, on the first window
        window_config = dataclasses.replace(config, align_imu2_clock=False)
        parts.append(part)
        update_times += part.update_times_s
        update_t += part.update_t
        if final:
            break
        t_a, handover = part.handover.t, part.handover
    poses = [pv for part in parts for pv in part.poses]
    p = np.array([pose.translation() for pose, _ in poses])
    R = np.array([pose.rotation().matrix() for pose, _ in poses])
    v = np.array([vel for _, vel in poses])
    t = np.concatenate([part.t for part in parts])
    traj = Trajectory(t=t, p=p, q=wxyz_from_rotation(Rotation.from_matrix(R)), v=v)
    return IncrementalResult(trajectory=traj, update_times_s=np.array(update_times), update_t=np.array(update_t))
