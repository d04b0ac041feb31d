"""``mario-fg simulate``: synthetic Aria-like recordings, or a whole benchmark.

    mario-fg simulate --scenario mixed --duration 1200 --seed 1 --out rec.h5 \\
        [--tum gt.tum] [--tlio DIR] [--plot fig.png] [--noise-free] [--fault pressure-step:step_pa=20 ...]
    mario-fg simulate --virtual closed_loop_trajectory.csv --out rec.h5
    mario-fg simulate --benchmark DIR [--subjects 10] [--per-subject 2] [--duration 600]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mario_fg.commands.options import declare_paths, float_in, non_negative_int, positive_int
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.sim.config import SCENARIOS, SimConfig
from mario_fg.sim.faults import FAULT_TYPES, parse_fault

PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("simulate", help="simulate a recording (or a benchmark) of a person wearing the glasses")
    p.add_argument("--scenario", default="walk", help=f"activity mix: {', '.join(SCENARIOS)} (default walk)")
    p.add_argument("--duration", type=float_in(1.0, 24 * 3600.0, "s"), default=None, help="seconds, 1 s to 24 h (default 60; benchmark 600)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="random seed (default 0)")
    p.add_argument("--subject", type=non_negative_int, default=None, help="subject id (default: the seed)")
    p.add_argument("--noise-free", action="store_true", help="ideal sensors (no noise, bias, offsets, disturbances)")
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND[:key=value,...]",
        help=f"inject a sensor fault, repeatable ({', '.join(FAULT_TYPES)}; vectors as a/b/c), e.g. dropout:stream=baro,t_s=10,duration_s=3",
    )
    p.add_argument("--out", help="output recording (.h5)")
    p.add_argument("--tum", help="also write the ground-truth device trajectory as TUM")
    p.add_argument("--tlio", help="also export to a TLIO sequence folder")
    p.add_argument("--plot", help="also write an overview figure (PNG)")
    p.add_argument(
        "--virtual", metavar="MPS_CSV", help="synthesise the sensors along an MPS closed_loop_trajectory.csv"
    )
    p.add_argument("--benchmark", metavar="DIR", help="generate a benchmark (train/val/test split by subject) into DIR")
    p.add_argument("--subjects", type=positive_int, default=10, help="benchmark: number of subjects (default 10)")
    p.add_argument("--per-subject", type=positive_int, default=2, help="benchmark: recordings per subject (default 2)")
    p.set_defaults(func=run)
    declare_paths(p, inputs=("virtual",), outputs=("out", "tum", "plot"), folders=("tlio", "benchmark"))


def _check(args: argparse.Namespace) -> None:
    if args.scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {args.scenario!r} (choose from {', '.join(SCENARIOS)})")
    if args.plot and Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
        raise InputError(f"--plot {args.plot}: the figure must be {', '.join(PLOT_SUFFIXES)}")
    if args.fault and (args.benchmark or args.virtual):
        raise InputError("--fault is for single simulated recordings (not with --benchmark or --virtual)")
    if not args.benchmark and not args.out:
        raise InputError("--out FILE.h5 is required (or use --benchmark DIR)")


def run(args: argparse.Namespace) -> int:
    _check(args)
    if args.benchmark:
        from mario_fg.sim.benchmark import BenchmarkSpec, generate_benchmark

        spec = BenchmarkSpec(
            subjects=args.subjects,
            recordings_per_subject=args.per_subject,
            duration=args.duration or 600.0,
            seed=args.seed,
        )
        manifest = generate_benchmark(args.benchmark, spec)
        print(
            json.dumps(
                {
                    "benchmark": args.benchmark,
                    "subjects": manifest["subjects"],
                    "recordings": len(manifest["recordings"]),
                }
            )
        )
        return 0

    from mario_fg.data.h5format import save_recording
    from mario_fg.sim.simulate import simulate_recording

    cfg = SimConfig(
        scenario=args.scenario,
        duration=args.duration or 60.0,
        seed=args.seed,
        subject_id=args.subject,
        noise_free=args.noise_free,
        faults=[parse_fault(spec) for spec in args.fault],
    )
    start = time.perf_counter()
    if args.virtual:
        from mario_fg.sim.virtual import virtual_recording_from_mps

        rec = virtual_recording_from_mps(args.virtual, cfg)
    else:
        rec = simulate_recording(cfg, progress=cfg.duration >= 300.0)
    wall = time.perf_counter() - start
    validate_recording(rec, "simulated recording")
    save_recording(rec, args.out)
    if args.tum:
        from mario_fg.data.trajectory import ground_truth_trajectory, write_tum

        write_tum(args.tum, ground_truth_trajectory(rec.ground_truth))
    if args.tlio:
        from mario_fg.data.tlio import export_tlio

        export_tlio(rec, args.tlio)
    if args.plot:
        if rec.ground_truth.lower_body is None:
            raise InputError("--plot needs a simulated person (not available with --virtual)")
        from mario_fg.sim.plot import plot_recording

        plot_recording(rec, args.plot)
    print(json.dumps({"out": args.out, "duration_s": round(rec.duration, 3), "sim_wall_s": round(wall, 3)}))
    return 0
