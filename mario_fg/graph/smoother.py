"""Batch smoothing of the graph: an initial guess, then one global solve.

The values start from the chained guess (``GraphConfig.initial_guess`` = ``chained``,
``graph.chained``): the keyframe attitudes of an attitude estimate (a learned graph's network
attitude; for the classical graph the primary IMU's complementary filter, ``graph.attitude``),
the positions and velocities chained from the graph's displacement, velocity, step and stillness
rows in one sparse linear solve. A graph without such rows (or ``initial_guess`` = ``chunks``) is
initialised chunk by chunk (``chunk_s``): each chunk predicted by IMU preintegration from the end
of the previous one, then solved with the previous chunk's end state held by tight priors (from
pure dead reckoning the batch solve converged to wrong minima). The final Levenberg-Marquardt
pass over all factors (``mario_fg.solver``) starts from these values.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, V, X
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from factors._math import rot_z
from mario_fg.data.recording import ImuStream, Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.estimate.strapdown import NavState, initial_state, integrate_imu
from mario_fg.geometry import heading, rotation_from_wxyz, wxyz_from_rotation
from mario_fg.graph.attitude import attitude_at
from mario_fg.graph.builder import HARD_IRON_KEY, PSI0_KEY, ClassicalGraph, baro_bias_key, build_graph
from mario_fg.graph.chained import chained_states, has_learned_rows, mag_globals
from mario_fg.graph.config import GraphConfig
from mario_fg.graph.covariance import marginal_covariances
from mario_fg.graph.mag_disturbance import weight_mag_by_place
from mario_fg.graph.ordering import keyframe_orderings
from mario_fg.preprocess.lever_arm import imu_at_body_origin
from mario_fg.solver import graph_error, levenberg_marquardt

HOLD_SIGMA = 1e-4


@dataclass
class GraphSolution:
    """Keyframe trajectory, primary-IMU biases (accel, gyro) per keyframe (its bias node's), and scalar states.

    With covariances requested: ``pose_cov`` (n, 6, 6) on each keyframe pose's tangent
    [rotation rad, translation m] (T_true = T_est Exp(xi)) and ``velocity_cov`` (n, 3, 3) in
    (m/s)^2, W frame (``graph.covariance``).
    """

    trajectory: Trajectory
    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    psi0: float | None
    hard_iron: np.ndarray | None
    baro_bias: np.ndarray | None
    final_error: float
    pose_cov: np.ndarray | None = None
    velocity_cov: np.ndarray | None = None
    solver: dict = field(default_factory=dict)
    """The global solve's Levenberg-Marquardt ``iterations`` and ``stop`` reason, the most
    iterations any initialisation chunk used (``chunk_iterations_max``), the chained guess's
    bias-prefix solve used (``prefix_iterations``), and from a magnetometer-turned chained guess the
    first solve's ``mag_mean_error`` and the ``heading_restart`` (None, or what
    ``_unwrap_heading`` did; ``iterations`` then counts both solves)."""


def predict_keyframe(cg: ClassicalGraph, values: gtsam.Values, k: int) -> None:
    """Insert the IMU-predicted state of keyframe k + 1 from keyframe k (its biases, where k + 1
    starts a bias node, at those of keyframe k's node)."""
    state = gtsam.NavState(values.atPose3(X(k)), values.atVector(V(k)))
    node, new = int(cg.bias_keyframe[k]), int(cg.bias_keyframe[k + 1]) == k + 1
    bias = values.atConstantBias(B(node))
    pred = cg.imu1.pims[k].predict(state, bias)
    values.insert(X(k + 1), pred.pose())
    values.insert(V(k + 1), pred.velocity())
    if new:
        values.insert(B(k + 1), constant_bias=bias)
    if cg.imu2 is not None and new:
        values.insert(C(k + 1), constant_bias=values.atConstantBias(C(node)))
    if cg.has_baro:
        values.insert(baro_bias_key(k + 1), c=values.atDouble(baro_bias_key(k)))


def _hold(values: gtsam.Values, cg: ClassicalGraph, k: int) -> gtsam.NonlinearFactorGraph:
    """Tight priors keeping keyframe k (its pose, velocity, baro bias and its node's IMU biases) at their current values."""
    g = gtsam.NonlinearFactorGraph()
    node = int(cg.bias_keyframe[k])
    g.add(gtsam.PriorFactorPose3(X(k), values.atPose3(X(k)), gtsam.noiseModel.Isotropic.Sigma(6, HOLD_SIGMA)))
    g.add(gtsam.PriorFactorVector(V(k), values.atVector(V(k)), gtsam.noiseModel.Isotropic.Sigma(3, HOLD_SIGMA)))
    g.add(gtsam.PriorFactorConstantBias(B(node), values.atConstantBias(B(node)), gtsam.noiseModel.Isotropic.Sigma(6, HOLD_SIGMA)))
    if cg.imu2 is not None:
        g.add(gtsam.PriorFactorConstantBias(C(node), values.atConstantBias(C(node)), gtsam.noiseModel.Isotropic.Sigma(6, HOLD_SIGMA)))
    if cg.has_baro:
        g.add(gtsam.PriorFactorDouble(baro_bias_key(k), values.atDouble(baro_bias_key(k)), gtsam.noiseModel.Isotropic.Sigma(1, HOLD_SIGMA)))
    return g


def span_factors(cg: ClassicalGraph, k0: int, k1: int) -> list[int]:
    """Indices of the factors inside keyframes k0..k1: those of the intervals k0..k1-1 and of the
    keyframes k0+1..k1, with keyframe 0's (the priors) when k0 is 0."""
    indices = [i for k in range(k0, k1) for i in cg.interval_factors[k]]
    indices += [i for k in range(k0 + 1, k1 + 1) for i in cg.keyframe_factors[k]]
    return indices + list(cg.keyframe_factors[0]) if k0 == 0 else indices


def _subgraph(cg: ClassicalGraph, indices: list[int]) -> gtsam.NonlinearFactorGraph:
    g = gtsam.NonlinearFactorGraph()
    for i in indices:
        g.add(cg.graph.at(i))
    return g


def initial_values(rec: Recording, cg: ClassicalGraph, start: NavState) -> gtsam.Values:
    values = gtsam.Values()
    values.insert(X(0), gtsam.Pose3(gtsam.Rot3(rotation_from_wxyz(start.q).as_matrix()), start.p))
    values.insert(V(0), start.v)
    values.insert(B(0), gtsam.imuBias.ConstantBias())
    if cg.imu2 is not None:
        values.insert(C(0), gtsam.imuBias.ConstantBias())
    if cg.has_baro:
        values.insert(baro_bias_key(0), float(cg.baro_altitude[0] - start.p[2]))
    if cg.has_mag:
        m_W = rotation_from_wxyz(start.q).apply(rec.mag.T_B_S[:3, :3] @ rec.mag.field[0])
        values.insert(PSI0_KEY, float(np.arctan2(m_W[1], m_W[0])))
        values.insert(HARD_IRON_KEY, np.zeros(3))
    return values


PREFIX_FRACTION_MAX = 0.25
"""The bias prefix runs only on recordings at least four times its length: on the 60-s speed
benchmark recording LM took 5 iterations with and without it, and the prefix solve doubled the
solve's CPU (0.81 -> 1.48 s)."""


def chained_values(
    rec: Recording, cg: ClassicalGraph, start: NavState, config: GraphConfig, attitude: np.ndarray, stats: dict | None = None
) -> gtsam.Values:
    """Every state at the chained guess (``graph.chained``): poses at the keyframe attitudes
    ``attitude`` (n,3,3) R_W_B, biases zero, the baro bias as in :func:`initial_values`, psi0 and
    the hard iron fitted at those attitudes (``chained.mag_globals``). With
    ``config.bias_prefix_s`` the graph's first seconds are solved first (:func:`solve_prefix`) and
    the chain is made again with every B_k at the primary gyro bias found there and the attitudes
    turned by the heading drift the prefix showed (:func:`heading_drift_rate`), unless the
    magnetometer's heading correction turns them (``config.mag_heading_knot_s``, ``chained.mag_globals``);
    ``stats``, if given, receives the prefix solve's LM ``iterations`` (0 without one)."""
    stats = {} if stats is None else stats
    stats["iterations"] = 0
    values = _chained(rec, cg, start, config, attitude, np.zeros(3))
    n_prefix = int(round(config.bias_prefix_s * config.keyframe_hz))
    if n_prefix < 1 or PREFIX_FRACTION_MAX * len(cg.kf_t) < n_prefix or _mag_turns_heading(cg, config):
        return values
    solved = solve_prefix(cg, values, n_prefix, config, stats)
    bias = np.mean([solved.atConstantBias(B(int(cg.bias_keyframe[k]))).gyroscope() for k in range(n_prefix + 1)], axis=0)
    solved_R = np.stack([solved.atPose3(X(k)).rotation().matrix() for k in range(n_prefix + 1)])
    rate = heading_drift_rate(attitude[: n_prefix + 1], solved_R, cg.kf_t[: n_prefix + 1])
    tau = cg.kf_t - cg.kf_t[0]
    turned = Rotation.from_rotvec(-rate * tau[:, None] * np.array([0.0, 0.0, 1.0])).as_matrix() @ attitude
    return _chained(rec, cg, start, config, turned, bias, values)


def _mag_turns_heading(cg: ClassicalGraph, config: GraphConfig) -> bool:
    """Whether the chained guess takes its heading from the magnetometer (``config.mag_heading_knot_s``),
    which then replaces the bias prefix's drift rate."""
    return cg.has_mag and bool(config.mag_heading_knot_s)


def _chained(
    rec: Recording,
    cg: ClassicalGraph,
    start: NavState,
    config: GraphConfig,
    attitude: np.ndarray,
    gyro_bias: np.ndarray,
    previous: gtsam.Values | None = None,
) -> gtsam.Values:
    """The chained guess at keyframe attitudes ``attitude`` with every primary-IMU bias state at gyro bias ``gyro_bias`` (rad/s).

    ``previous``: an earlier chained guess of the same graph, whose second-IMU and baro biases are
    kept (a copy). Biases and doubles go in by keyword (``constant_bias=``, ``c=``): pybind then
    skips the ~40 overloads before theirs, each a failed numpy conversion (15 instead of 47-53 us a call)."""
    R_B_S = rec.mag.T_B_S[:3, :3] if cg.has_mag else None
    if _mag_turns_heading(cg, config):
        drift = mag_globals(cg, attitude, R_B_S, config.hard_iron_sigma_ut, config.mag_heading_knot_s)
        attitude = attitude if drift is None else rot_z(drift.heading) @ attitude
    p, v = _chain(cg, attitude, start, config)
    weight_mag_by_place(cg, p, config)
    R = Rotation.from_matrix(attitude).as_matrix()
    values = initial_values(rec, cg, start) if previous is None else gtsam.Values(previous)
    fit = mag_globals(cg, R, R_B_S, config.hard_iron_sigma_ut) if cg.has_mag else None
    if fit is not None:
        values.update(PSI0_KEY, fit.psi0)
        values.update(HARD_IRON_KEY, fit.hard_iron)
    bias = gtsam.imuBias.ConstantBias(np.zeros(3), np.asarray(gyro_bias, dtype=float))
    zero = gtsam.imuBias.ConstantBias()
    baro0 = values.atDouble(baro_bias_key(0)) if cg.has_baro else 0.0
    for k in range(len(cg.kf_t)):
        pose = gtsam.Pose3(gtsam.Rot3(R[k]), p[k])
        node = cg.bias_keyframe[k] == k
        if k == 0 or previous is not None:
            values.update(X(k), pose)
            values.update(V(k), v[k])
            if k and node:
                values.update(B(k), constant_bias=bias)
            continue
        if node:
            values.insert(B(k), constant_bias=bias)
        if cg.imu2 is not None and node:
            values.insert(C(k), constant_bias=zero)
        if cg.has_baro:
            values.insert(baro_bias_key(k), c=baro0)
        values.insert(X(k), pose)
        values.insert(V(k), v[k])
    return values


def _chain(cg: ClassicalGraph, attitude: np.ndarray, start: NavState, config: GraphConfig) -> tuple[np.ndarray, np.ndarray]:
    """Keyframe positions and velocities chained at ``attitude`` (``chained.chained_states``), the
    start held with the config's (or the start state's own) sigmas."""
    vel_sigma = config.initial_velocity_sigma if start.vel_sigma is None else start.vel_sigma
    return chained_states(cg, attitude, start, config.initial_pose_sigma[1], vel_sigma, config.baro_sigma_m)


def solve_prefix(cg: ClassicalGraph, values: gtsam.Values, n: int, config: GraphConfig, stats: dict | None = None) -> gtsam.Values:
    """The states of keyframes 0..n solved from ``values`` on every factor inside the graph's
    first n keyframe intervals (``stats``: the LM statistics, ``solver.levenberg_marquardt``)."""
    indices = span_factors(cg, 0, n)
    sub = _subgraph(cg, indices)
    start = copy_keys(values, sub.keyVector())
    return levenberg_marquardt(
        sub, start, config.max_iterations, config.rel_tol, stats, batched=cg.batches.restrict(indices), orderings=keyframe_orderings(sub, start.keys())
    )


def heading_drift_rate(attitude: np.ndarray, solved: np.ndarray, t: np.ndarray) -> float:
    """The rate (rad/s) at which the heading of ``attitude`` (n,3,3) R_W_B runs away from that of
    ``solved`` (n,3,3) over the times ``t`` (n,) s: the least-squares slope through the first
    keyframe of heading(attitude) - heading(solved), unwrapped."""
    diff = np.unwrap(heading(attitude) - heading(solved))
    tau, diff = t - t[0], diff - diff[0]
    return float(np.dot(diff, tau) / max(np.dot(tau, tau), 1e-12))


def solve_batch(rec: Recording, config: GraphConfig | None = None, progress: bool = False, covariances: bool = False) -> GraphSolution:
    """Classical batch estimate of ``rec`` (keyframe trajectory), starting from :func:`initial_state`."""
    config = config or GraphConfig()
    start = initial_state(rec)
    return solve_graph(rec, build_graph(rec, start, config), start, config, progress, covariances)


def solve_graph(
    rec: Recording,
    cg: ClassicalGraph,
    start: NavState,
    config: GraphConfig,
    progress: bool = False,
    covariances: bool = False,
    attitude: np.ndarray | None = None,
) -> GraphSolution:
    """Initialisation and the global solve of an assembled graph ``cg``; marginal covariances of
    the keyframe poses and velocities with ``covariances``.

    With ``config.initial_guess`` ``chained`` and rows to chain (a learned graph's displacements
    or velocities, the pedestrian model's steps and stillness) the values start from the chained
    guess (:func:`chained_values`) at the keyframe attitudes ``attitude`` (n,3,3) R_W_B of the
    attitude estimate, by default the primary IMU's (``graph.attitude.attitude_at``, ``imu``);
    else chunk by chunk (:func:`chunked_values`).
    """
    chained = config.initial_guess == "chained" and has_learned_rows(cg)
    prefix: dict = {"iterations": 0}
    if chained:
        if attitude is None:
            attitude = attitude_at(rec, start, cg.kf_t, "imu")
        values, chunk_iterations = chained_values(rec, cg, start, config, attitude, prefix), 0
    else:
        values, chunk_iterations = chunked_values(rec, cg, start, config, progress)
        weight_mag_by_place(cg, np.array([values.atPose3(X(k)).translation() for k in range(len(cg.kf_t))]), config)
    stats: dict = {}
    result = _solve(cg, values, config, stats)
    restart, mag_error = None, None
    if chained and _mag_turns_heading(cg, config):
        mag_error = mag_mean_error(cg, result)
        result, stats, restart = _unwrap_heading(rec, cg, start, config, attitude, result, stats, prefix, mag_error)
    solution = _solution(cg, result, stats["error"])
    solution.solver = {
        **stats,
        "chunk_iterations_max": chunk_iterations,
        "prefix_iterations": prefix["iterations"],
        "initial_guess": "chained" if chained else "chunks",
        "mag_mean_error": mag_error,
        "heading_restart": restart,
    }
    if stats["stop"] == "max_iterations":
        warnings.warn(f"graph solve stopped at its iteration cap ({config.max_iterations}) before rel_tol {solve_tolerance(cg, config):g}", stacklevel=2)
    if covariances:
        n = len(cg.kf_t)
        cov = marginal_covariances(cg.graph, result, [X(k) for k in range(n)] + [V(k) for k in range(n)])
        solution.pose_cov = np.stack([cov[X(k)] for k in range(n)])
        solution.velocity_cov = np.stack([cov[V(k)] for k in range(n)])
    return solution


def solve_tolerance(cg: ClassicalGraph, config: GraphConfig) -> float:
    """The relative tolerance of ``cg``'s global solve: ``config.rel_tol``, tightened to
    ``config.gap_rel_tol`` where the graph bridges a primary-IMU gap (``bridge_gaps`` found one)."""
    if config.gap_rel_tol is not None and cg.detections.get("imu_gap_intervals"):
        return min(config.rel_tol, config.gap_rel_tol)
    return config.rel_tol


def _solve(cg: ClassicalGraph, values: gtsam.Values, config: GraphConfig, stats: dict) -> gtsam.Values:
    """The global Levenberg-Marquardt solve of ``cg`` from ``values`` (``stats``: ``solver.levenberg_marquardt``'s) to :func:`solve_tolerance`."""
    return levenberg_marquardt(
        cg.graph, values, config.max_iterations, solve_tolerance(cg, config), stats, batched=cg.batches, orderings=keyframe_orderings(cg.graph, values.keys())
    )


def mag_mean_error(cg: ClassicalGraph, values: gtsam.Values) -> float | None:
    """Mean error of the graph's magnetometer field-heading factors at ``values`` (None without any)."""
    indices = cg.batches.family_indices("mag_field_heading")
    if not indices:
        return None
    return cg.batches.restrict(indices).bind(values).error(values) / len(indices)


def _unwrap_heading(
    rec: Recording,
    cg: ClassicalGraph,
    start: NavState,
    config: GraphConfig,
    attitude: np.ndarray,
    result: gtsam.Values,
    stats: dict,
    prefix: dict,
    before: float | None,
) -> tuple[gtsam.Values, dict, dict | None]:
    """A second solve where the first one, from the magnetometer-turned chained guess, left the
    magnetometer factors far off (``before``, :func:`mag_mean_error`, above
    ``config.heading_restart_mag_error``; fresh 300-s recordings, seeds 9881-9884, classical +all,
    ended at 0.0008-0.11, a 20-min walk, seed 9886, that had wrapped at 1.93): from the guess turned by the
    bias prefix's heading drift instead (``mag_heading_knot_s`` None). The magnetometer residuals
    are periodic in heading, so a solve can settle where the heading has turned a whole circle
    over minutes, every factor family worse than at the optimum (20-min walk, seed 9886: final
    cost 56 913 against 27 889). Keeps the solution of lower final cost on the graph (its
    magnetometer sigmas weighted by the kept solution's places); returns it, its LM statistics
    and what was done (None when the first solve looked sound)."""
    threshold = config.heading_restart_mag_error
    if before is None or threshold is None or before <= threshold:
        return result, stats, None
    alt_stats: dict = {}
    alt = _solve(cg, chained_values(rec, cg, start, replace(config, mag_heading_knot_s=None), attitude, prefix), config, alt_stats)
    first_error = graph_error(cg.graph, result, cg.batches)
    keep_alt = alt_stats["error"] < first_error
    kept = alt if keep_alt else result
    weight_mag_by_place(cg, np.array([kept.atPose3(X(k)).translation() for k in range(len(cg.kf_t))]), config)
    kept_stats = {**(alt_stats if keep_alt else stats), "error": graph_error(cg.graph, kept, cg.batches)}
    kept_stats["iterations"] = stats["iterations"] + alt_stats["iterations"]
    restart = {"kept": "prefix guess" if keep_alt else "first", "first_error": first_error, "prefix_error": alt_stats["error"]}
    return kept, kept_stats, restart


def chunked_values(
    rec: Recording, cg: ClassicalGraph, start: NavState, config: GraphConfig, progress: bool = False
) -> tuple[gtsam.Values, int]:
    """Chunk-wise initial values of ``cg`` and the most LM iterations a chunk used.

    Factors may reach back beyond a chunk (e.g. 1 s learned displacements): poses before the
    chunk that they touch are held at their current values while the chunk is solved.
    """
    values = initial_values(rec, cg, start)
    n = len(cg.kf_t)
    per_chunk = max(int(round(config.chunk_s * config.keyframe_hz)), 1)
    chunk_starts = range(0, n - 1, per_chunk)
    chunk_iterations = 0
    for k0 in tqdm(chunk_starts, desc="initialising", unit="chunk", disable=not progress):
        k1 = min(k0 + per_chunk, n - 1)
        for k in range(k0, k1):
            predict_keyframe(cg, values, k)
        indices = span_factors(cg, k0, k1)
        sub = _subgraph(cg, indices)
        if k0 > 0:
            sub.push_back(_hold(values, cg, k0))
            for key in sub.keyVector():
                symbol = gtsam.Symbol(key)
                if chr(symbol.chr()) == "x" and symbol.index() < k0:
                    sub.add(gtsam.PriorFactorPose3(key, values.atPose3(key), gtsam.noiseModel.Isotropic.Sigma(6, HOLD_SIGMA)))
        if cg.has_mag and k0 > 0:
            sub.add(gtsam.PriorFactorDouble(PSI0_KEY, values.atDouble(PSI0_KEY), gtsam.noiseModel.Isotropic.Sigma(1, 0.05)))
            sub.add(gtsam.PriorFactorVector(HARD_IRON_KEY, values.atVector(HARD_IRON_KEY), gtsam.noiseModel.Isotropic.Sigma(3, 5.0)))
        chunk_values = copy_keys(values, sub.keyVector())
        chunk_stats: dict = {}
        solved = levenberg_marquardt(
            sub,
            chunk_values,
            config.max_iterations,
            config.rel_tol,
            chunk_stats,
            batched=cg.batches.restrict(indices),
            orderings=keyframe_orderings(sub, chunk_values.keys()),
        )
        chunk_iterations = max(chunk_iterations, chunk_stats["iterations"])
        values.update(solved)
    return values, chunk_iterations


def copy_keys(values: gtsam.Values, keys, rename: dict[int, int] | None = None) -> gtsam.Values:
    """The entries of ``values`` for ``keys`` (typed by the key's symbol letter), under ``rename[key]`` if given."""
    out = gtsam.Values()
    for key in keys:
        letter = chr(gtsam.Symbol(key).chr())
        new = rename.get(key, key) if rename else key
        if letter == "x":
            out.insert(new, values.atPose3(key))
        elif letter in "vi":
            out.insert(new, values.atVector(key))
        elif letter in "bc":
            out.insert(new, constant_bias=values.atConstantBias(key))
        else:
            out.insert(new, c=values.atDouble(key))
    return out


def _solution(cg: ClassicalGraph, values: gtsam.Values, final_error: float) -> GraphSolution:
    """The keyframe states of ``values`` (the graph's error there: ``final_error``), read in batches:
    the poses are the graph's only Pose3 states and the velocities its only 'v' vectors, both in key
    (= keyframe) order."""
    n = len(cg.kf_t)
    P = gtsam.utilities.extractPose3(values)
    q = wxyz_from_rotation(Rotation.from_matrix(P[:, :9].reshape(n, 3, 3)))
    biases = [values.atConstantBias(B(int(k))) for k in cg.bias_keyframe]
    return GraphSolution(
        trajectory=Trajectory(t=cg.kf_t.copy(), p=P[:, 9:].copy(), q=q, v=gtsam.utilities.extractVectors(values, "v")),
        accel_bias=np.array([b.accelerometer() for b in biases]),
        gyro_bias=np.array([b.gyroscope() for b in biases]),
        psi0=values.atDouble(PSI0_KEY) if cg.has_mag else None,
        hard_iron=values.atVector(HARD_IRON_KEY) if cg.has_mag else None,
        baro_bias=np.array([values.atDouble(baro_bias_key(k)) for k in range(n)]) if cg.has_baro else None,
        final_error=final_error,
    )


def imu_rate_trajectory(rec: Recording, solution: GraphSolution) -> Trajectory:
    """The solution at every primary-IMU sample: bias-corrected strapdown from each keyframe.

    Within keyframe interval [t_k, t_k+1) the IMU (moved to the body origin, minus the
    keyframe's estimated biases) is integrated from the smoothed state of keyframe k.
    """
    imu = imu_at_body_origin(rec.imu)
    kf = solution.trajectory
    bounds = np.searchsorted(imu.t, kf.t)
    parts = []
    for k in range(len(kf.t)):
        a = int(bounds[k])
        b = int(bounds[k + 1]) + 1 if k + 1 < len(kf.t) else len(imu.t)
        if b - a < 2:
            continue
        piece = ImuStream(
            name=imu.name, t=imu.t[a:b], gyro=imu.gyro[a:b] - solution.gyro_bias[k], accel=imu.accel[a:b] - solution.accel_bias[k]
        )
        traj = integrate_imu(piece, NavState(t=float(kf.t[k]), q=kf.q[k], p=kf.p[k], v=kf.v[k]))
        keep = len(traj) - 1 if k + 1 < len(kf.t) else len(traj)
        parts.append((traj.t[:keep], traj.p[:keep], traj.q[:keep], traj.v[:keep]))
    t, p, q, v = (np.concatenate(x) for x in zip(*parts))
    return Trajectory(t=t, p=p, q=q, v=v)
