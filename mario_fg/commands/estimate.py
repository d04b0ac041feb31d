"""``mario-fg estimate REC --method ... --out EST.tum``: estimate a trajectory from a recording."""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import replace

import numpy as np

from mario_fg.data.load import load_any
from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory, write_trajectory
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import initial_state, strapdown
from mario_fg.graph.config import CLASSICAL, SENSOR_SETS, GraphConfig
from mario_fg.graph.incremental import SMOOTHERS, solve_incremental
from mario_fg.graph.smoother import GraphSolution, imu_rate_trajectory, solve_batch

METHODS = ("strapdown", "classical", "network", "network-fused", "graph-fused", "hybrid")
GRAPH_VARIANTS = {
    "network-fused": (True, False),
    "graph-fused": (False, True),
    "hybrid": (True, True),
}
"""Learned graph variants: (the network sees the sensor set, the graph gets its analytic factors)."""
BACKBONES = ("tlio", "airio", "ronin", "eqnio")
STRAPDOWN_OUTPUT_HZ = 200.0


def decimate(traj: Trajectory, rate_hz: float) -> Trajectory:
    """Every k-th pose so that the output rate is about ``rate_hz`` (the last pose is kept)."""
    step = max(int(round(1.0 / (rate_hz * float(np.median(np.diff(traj.t)))))), 1)
    idx = np.unique(np.append(np.arange(0, len(traj), step), len(traj) - 1))
    return Trajectory(t=traj.t[idx], p=traj.p[idx], q=traj.q[idx], v=None if traj.v is None else traj.v[idx])


def _check_network_input(rec: Recording, method: str, sensors: str, backbone: str) -> None:
    """InputError if ``rec`` is not longer than one window of ``backbone``; warn about streams the network lacks."""
    from mario_fg.nets.config import SENSOR_SETS as NETWORK_SENSOR_SETS
    from mario_fg.nets.features import RATE_HZ
    from mario_fg.nets.inference import WINDOW

    window_s = WINDOW.get(backbone, WINDOW["tlio"]) / RATE_HZ
    if rec.duration <= window_s:
        raise InputError(f"recording lasts {rec.duration:.3f} s, too short for {method}: {backbone} needs more than {window_s:g} s (one window)")
    if method != "network" and not GRAPH_VARIANTS[method][0]:
        return
    missing = [s for s in NETWORK_SENSOR_SETS.get(sensors, ()) if s in ("imu2", "baro", "mag") and getattr(rec, s) is None]
    if missing:
        warnings.warn(
            f"recording has no {', '.join(missing)} stream: the {backbone}-{sensors} network gets placeholders for it "
            "(imu2: the primary IMU; baro, mag: zeros)",
            stacklevel=3,
        )


def estimate(
    rec: Recording,
    method: str,
    sensors: str = "all",
    keyframe_hz: float = 10.0,
    progress: bool = False,
    smoother: str = "batch",
    lag_s: float = 5.0,
    backbone: str = "tlio",
    imu_rate: bool = False,
    graph_config: GraphConfig | None = None,
) -> Trajectory:
    """Run one estimator on ``rec``: ``strapdown`` (200 Hz output), ``classical`` (keyframes) or
    ``network`` (the paper's way: the shipped ``{backbone}-{sensors}`` model's outputs
    integrated, attitude from the orientation smoother, or the gyro without a magnetometer),
    or a learned graph (``GRAPH_VARIANTS``, any ``backbone``: displacement factors for TLIO /
    EqNIO, velocity factors for RoNIN / AirIO; docs/learned_factors.md): ``network-fused``
    (the ``{backbone}-{sensors}`` network's factors + IMU preintegration), ``graph-fused`` (the
    ``{backbone}-base`` network + the analytic factors of ``sensors`` + PoseNet gait cues with
    ``pose`` / ``all``) or ``hybrid`` (the fused network + analytic factors + gait cues).

    ``classical`` uses ``graph.config.CLASSICAL`` (a tighter convergence tolerance) unless
    ``graph_config`` is given. Every graph with the magnetometer is AHRS-aided by default
    (``GraphConfig.attitude_prior``).
    ``smoother`` (classical): ``batch``, ``isam2`` or ``fixed-lag`` (window ``lag_s`` seconds).
    ``imu_rate`` (batch graphs): poses at every primary-IMU sample instead of at keyframes.
    ``graph_config`` (graph methods): base settings, e.g. fault protections; ``keyframe_hz`` and ``sensors`` override it.

    :class:`InputError` when the recording is too short for the method: strapdown needs two
    IMU samples, the graph at least one keyframe interval (two keyframes), the network
    methods more than one window of the backbone (1 s for TLIO).
    """
    if len(rec.imu.t) < 2:
        raise InputError(f"recording has {len(rec.imu.t)} primary IMU sample(s); {method} needs at least 2")
    if method == "classical" and rec.duration < 1.0 / keyframe_hz:
        raise InputError(
            f"recording lasts {rec.duration:.3f} s, too short for the classical graph at {keyframe_hz:g} Hz keyframes "
            f"(needs at least {1.0 / keyframe_hz:.3f} s: two keyframes)"
        )
    if method == "strapdown":
        return decimate(strapdown(rec), STRAPDOWN_OUTPUT_HZ)
    if method in GRAPH_VARIANTS or method == "network":
        _check_network_input(rec, method, sensors, backbone)
    if imu_rate and (method not in GRAPH_VARIANTS and method != "classical" or smoother != "batch"):
        raise InputError("IMU-rate output is for the batch graph methods (classical, network-fused, graph-fused, hybrid)")
    if method in GRAPH_VARIANTS:
        solution = _learned_graph(rec, method, sensors, keyframe_hz, backbone, progress, graph_config)
        return imu_rate_trajectory(rec, solution) if imu_rate else solution.trajectory
    if method == "network":
        from mario_fg.nets.inference import network_trajectory

        name = _shipped_model(backbone, sensors, "")
        return network_trajectory(rec, name, "orient" if rec.mag is not None else "gyro")
    if method == "classical":
        if sensors not in SENSOR_SETS:
            raise InputError(f"sensor set '{sensors}' has no analytic factors: the pose prior needs --method network")
        config = replace(graph_config or CLASSICAL, keyframe_hz=keyframe_hz, sensors=SENSOR_SETS[sensors])
        if smoother == "batch":
            solution = solve_batch(rec, config, progress=progress)
            return imu_rate_trajectory(rec, solution) if imu_rate else solution.trajectory
        return solve_incremental(rec, config, smoother, lag_s, progress=progress).trajectory
    raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


def _shipped_model(backbone: str, sensors: str, purpose: str) -> str:
    """The shipped model name ``{backbone}-{sensors}``; InputError naming the shipped ones if absent."""
    from mario_fg.nets.registry import list_models

    name = f"{backbone}-{sensors}"
    if name not in list_models():
        shipped = ", ".join(m for m in list_models() if m.startswith(backbone))
        raise InputError(f"no shipped model '{name}'{purpose} (shipped for {backbone}: {shipped})")
    return name


def _learned_graph(
    rec: Recording, method: str, sensors: str, keyframe_hz: float, backbone: str, progress: bool, graph_config: GraphConfig | None = None
) -> GraphSolution:
    """network-fused / graph-fused / hybrid: the backbone's learned factors + IMU preintegration
    (+ the analytic factors of ``sensors``; + PoseNet gait cues for graph-fused / hybrid with
    ``pose`` or ``all``: ``GAIT_SENSOR_SETS``)."""
    from mario_fg.graph.builder import build_graph
    from mario_fg.graph.gait import GAIT_SENSOR_SETS, add_gait_factors
    from mario_fg.graph.learned import add_learned_factors, network_streams
    from mario_fg.graph.smoother import solve_graph

    network_sees, graph_gets = GRAPH_VARIANTS[method]
    model = _shipped_model(backbone, sensors if network_sees else "base", f" for {method}")
    analytic = sensors if graph_gets and sensors in SENSOR_SETS else "base"
    config = replace(graph_config or GraphConfig(), keyframe_hz=keyframe_hz, sensors=SENSOR_SETS[analytic])
    start = initial_state(rec)
    st = network_streams(rec, start)
    cg = build_graph(rec, start, config, st.R if rec.mag is not None else None)
    add_learned_factors(cg, rec, start, model, keyframe_hz, st)
    if graph_gets and sensors in GAIT_SENSOR_SETS:
        add_gait_factors(cg, rec, st)
    return solve_graph(rec, cg, start, config, progress)


def run(args: argparse.Namespace) -> int:
    rec = load_any(args.recording)
    if not 0 < args.keyframe_hz <= rec.imu.rate_hz:
        raise InputError(f"--keyframe-hz {args.keyframe_hz:g} must be in (0, {rec.imu.rate_hz:.0f}] (the primary IMU rate)")
    t0 = time.perf_counter()
    if args.lag <= 0:
        raise InputError(f"--lag {args.lag:g} must be > 0 seconds")
    traj = estimate(rec, args.method, args.sensors, args.keyframe_hz, not args.quiet, args.smoother, args.lag, args.backbone, args.imu_rate)
    wall = time.perf_counter() - t0
    write_trajectory(args.out, traj)
    print(f"{args.method} ({args.sensors}): {len(traj)} poses over {rec.duration:.1f} s in {wall:.2f} s "
          f"({rec.duration / max(wall, 1e-9):.0f}x real time) -> {args.out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("estimate", help="estimate the head trajectory of a recording")
    p.add_argument("recording", help="recording: .h5, Aria .vrs, Aria/Nymeria/AEA sequence folder or TLIO folder")
    p.add_argument("--method", choices=METHODS, default="classical", help="estimator (default: classical)")
    p.add_argument(
        "--sensors",
        choices=tuple(SENSOR_SETS) + ("pose",),
        default="all",
        help="classical: analytic factors besides the primary IMU; network / network-fused: the model's sensor set; "
        "graph-fused: analytic factors (+ PoseNet gait cues for pose / all); hybrid: both (default: all)",
    )
    p.add_argument("--backbone", choices=BACKBONES, default="tlio", help="network backbone (default: tlio)")
    p.add_argument("--smoother", choices=SMOOTHERS, default="batch", help="smoother for graph methods (default: batch)")
    p.add_argument("--lag", type=float, default=5.0, help="window of the fixed-lag smoother, s (default: 5)")
    p.add_argument("--keyframe-hz", type=float, default=10.0, help="keyframe rate of the graph (default: 10)")
    p.add_argument("--imu-rate", action="store_true", help="batch graphs: a pose at every primary-IMU sample, not only keyframes")
    p.add_argument("--out", required=True, help="output trajectory: .tum (TUM) or .csv")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
