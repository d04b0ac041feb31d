"""``mario-fg estimate REC --method ... --out EST.tum``: estimate a trajectory from a recording.

A thin command over :func:`mario_fg.pipeline.estimate`: parse, load, run the spec, write.
"""

from __future__ import annotations

import argparse
import time

from mario_fg.data.trajectory import write_trajectory
from mario_fg.errors import InputError
from mario_fg.pipeline import BACKBONES, METHODS, SMOOTHERS, EstimatorSpec
from mario_fg.sensors import SENSOR_SETS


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
    )


def run(args: argparse.Namespace) -> int:
    from mario_fg.data.load import load_any
    from mario_fg.pipeline import estimate

    spec = spec_from_args(args)
    spec.check()
    rec = load_any(args.recording)
    if args.keyframe_hz > rec.imu.rate_hz:
        raise InputError(f"--keyframe-hz {args.keyframe_hz:g} must be in (0, {rec.imu.rate_hz:.0f}] (the primary IMU rate)")
    t0 = time.perf_counter()
    result = estimate(rec, spec, progress=not args.quiet)
    wall = time.perf_counter() - t0
    write_trajectory(args.out, result.trajectory)
    print(f"{args.method} ({args.sensors}): {len(result.trajectory)} poses over {rec.duration:.1f} s in {wall:.2f} s "
          f"({rec.duration / max(wall, 1e-9):.0f}x real time) -> {args.out}")
    return 0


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
    p.add_argument("--lag", type=float, default=5.0, help="window of the fixed-lag smoother, s (default: 5)")
    p.add_argument("--keyframe-hz", type=float, default=10.0, help="keyframe rate of the graph (default: 10)")
    p.add_argument("--imu-rate", action="store_true", help="batch graphs: a pose at every primary-IMU sample, not only keyframes")
    p.add_argument("--out", required=True, help="output trajectory: .tum (TUM) or .csv")
    p.add_argument(
        "--init-from-truth",
        action="store_true",
        help="benchmark protocol: start from the recording's true initial state (default: from the primary IMU; no ground truth is read)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
