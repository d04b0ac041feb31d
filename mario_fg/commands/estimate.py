"""``mario-fg estimate REC --method ... --out EST.tum``: estimate a trajectory from a recording.

A thin command over :func:`mario_fg.pipeline.estimate`: parse, load, run the spec, write.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from mario_fg.commands.options import KEYFRAME_HZ, declare_paths, positive_float
from mario_fg.data.trajectory import write_trajectory
from mario_fg.errors import InputError
from mario_fg.graph.config import FIXED_LAG_S
from mario_fg.pipeline import ATTITUDES, BACKBONES, METHODS, SMOOTHERS, EstimatorSpec
from mario_fg.sensors import SENSOR_SETS

PEDESTRIAN_COUNTS = "pedestrian_"
"""Detections that count the pedestrian model's steps, still and quiet windows, not faults."""


def spec_from_args(args: argparse.Namespace) -> EstimatorSpec:
    """The :class:`EstimatorSpec` of ``mario-fg estimate``'s options."""
    return EstimatorSpec(
        method=args.method,
        sensors=args.sensors,
        backbone=args.backbone,
        smoother=args.smoother,
        lag_s=args.lag,
        keyframe_hz=args.keyframe_hz,
        imu_rate=args.imu_rate,
        init_from_truth=args.init_from_truth,
        attitude=args.attitude,
    )


def run(args: argparse.Namespace) -> int:
    from mario_fg.data.load import load_any
    from mario_fg.data.windows import FileWindows
    from mario_fg.pipeline import estimate, estimate_windows

    spec = spec_from_args(args)
    spec.check()
    t0 = time.perf_counter()
    if streams_from_disk(spec, args.recording):
        source = FileWindows(args.recording, ground_truth=spec.init_from_truth)
        imu_t = source.imu_t
        _check_keyframe_rate(spec.keyframe_rate(), imu_t)
        result = estimate_windows(source, spec, progress=not args.quiet)
    else:
        rec = load_any(args.recording, ground_truth=spec.init_from_truth)
        imu_t = rec.imu.t
        _check_keyframe_rate(spec.keyframe_rate(), imu_t)
        result = estimate(rec, spec, progress=not args.quiet)
    wall = time.perf_counter() - t0
    write_trajectory(args.out, result.trajectory)
    fired = {k: v for k, v in result.detections.items() if v and not k.startswith(PEDESTRIAN_COUNTS)}
    if fired:
        warnings.warn("fault protections fired: " + ", ".join(f"{k} {v}" for k, v in sorted(fired.items())) + " (docs/robustness.md)", stacklevel=1)
    duration = float(imu_t[-1] - imu_t[0])
    print(f"{args.method} ({args.sensors}): {len(result.trajectory)} poses over {duration:.1f} s in {wall:.2f} s "
          f"({duration / max(wall, 1e-9):.0f}x real time) -> {args.out}")
    return 0


def streams_from_disk(spec: EstimatorSpec, path: str) -> bool:
    """Whether the recording is read window by window: the classical isam2 / fixed-lag smoothers on an
    mario-fg HDF5 recording (.h5; memory flat in its length) rather than loaded whole."""
    return spec.method == "classical" and spec.smoother != "batch" and str(path).lower().endswith(".h5")


def _check_keyframe_rate(keyframe_hz: float, imu_t) -> None:
    rate = 1.0 / float(np.median(np.diff(imu_t))) if len(imu_t) > 1 else 0.0
    if keyframe_hz > rate:
        raise InputError(f"--keyframe-hz {keyframe_hz:g} must be in (0, {rate:.0f}] (the primary IMU rate)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("estimate", help="estimate the head trajectory of a recording")
    p.add_argument("recording", help="recording: .h5, Aria .vrs, Aria/Nymeria/AEA sequence folder or TLIO folder")
    p.add_argument("--method", choices=METHODS, default="classical", help="estimator (default: classical)")
    p.add_argument(
        "--sensors",
        choices=SENSOR_SETS,
        default="all",
        help="classical: analytic factors besides the primary IMU; network / network-fused: the model's sensor set; "
        "graph-fused: analytic factors (+ PoseNet gait cues for pose / all); hybrid: both (default: all)",
    )
    p.add_argument("--backbone", choices=BACKBONES, default="tlio", help="network backbone (default: tlio)")
    p.add_argument("--smoother", choices=SMOOTHERS, default="batch", help="smoother for graph methods (default: batch)")
    p.add_argument("--lag", type=positive_float, default=FIXED_LAG_S, help="window of the fixed-lag smoother, s (default: %(default)g)")
    p.add_argument(
        "--keyframe-hz",
        type=KEYFRAME_HZ,
        default=None,
        help="keyframe rate of the graph, 0.1-1000 Hz (default: the method's, 5 for the classical graph, 10 for the learned ones)",
    )
    p.add_argument("--imu-rate", action="store_true", help="batch graphs: a pose at every primary-IMU sample, not only keyframes")
    p.add_argument("--out", required=True, help="output trajectory: .tum (TUM) or .csv")
    p.add_argument(
        "--init-from-truth",
        action="store_true",
        help="benchmark protocol: start from the recording's true initial state (default: from the primary IMU; no ground truth is read)",
    )
    p.add_argument("--attitude", choices=ATTITUDES, default="auto",
                   help="networks' test-time attitude: auto = imu (gyro + accelerometer) for every network; orient = the IMU + magnetometer smoother; gyro")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    declare_paths(p, inputs=("recording",), outputs=("out",))
