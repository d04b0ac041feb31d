"""``mario-fg evaluate --est EST --gt GT``: ATE / RTE / drift of a trajectory against ground truth."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from mario_fg.atomic import write_text_atomic
from mario_fg.data.load import RECORDING_SUFFIXES, VRS_SUFFIX, load_any
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory, read_trajectory
from mario_fg.errors import InputError
from mario_fg.eval.alignment import ALIGN_MODES
from mario_fg.eval.metrics import Evaluation, evaluate_trajectories


def load_trajectory(path: str) -> Trajectory:
    """A TUM or CSV trajectory file, or the ground truth of a recording (file or folder, see :func:`load_any`)."""
    p = Path(path)
    if p.is_dir() or p.suffix.lower() in (*RECORDING_SUFFIXES, VRS_SUFFIX):
        rec = load_any(path)
        if rec.ground_truth is None:
            raise InputError(f"{path}: recording has no ground truth trajectory")
        return ground_truth_trajectory(rec.ground_truth)
    return read_trajectory(path)


def format_table(ev: Evaluation) -> str:
    """The metrics as a two-column text table (m, %, deg)."""
    m = ev.metrics

    def f(x: float, unit: str) -> str:
        return "n/a" if not math.isfinite(x) else f"{x:.4f} {unit}"

    rows = [
        ("ATE", f(m["ate"], "m")),
        ("ATE horizontal", f(m["ate_h"], "m")),
        ("ATE vertical", f(m["ate_v"], "m")),
        ("RTE-1s (mean)", f(m["rte_1s"], "m")),
        ("RTE-5s (mean)", f(m["rte_5s"], "m")),
        ("RTE-1s (RMSE)", f(m["rte_1s_rmse"], "m")),
        ("RTE-5s (RMSE)", f(m["rte_5s_rmse"], "m")),
        ("drift", f(m["drift_pct"], "%")),
        ("rotation RMSE", f(m["rot_rmse_deg"], "deg")),
        ("heading RMSE", f(m["heading_rmse_deg"], "deg")),
    ]
    head = f"alignment: {ev.align}; {ev.n_poses} matched poses over {ev.duration_s:.2f} s, path {ev.path_length_m:.2f} m"
    return "\n".join([head] + [f"  {name:<16} {value}" for name, value in rows])


def run(args: argparse.Namespace) -> int:
    est, gt = load_trajectory(args.est), load_trajectory(args.gt)
    ev = evaluate_trajectories(est, gt, align=args.align)
    print(format_table(ev))
    if args.json:
        payload = ev.to_json() | {"est": str(args.est), "gt": str(args.gt)}
        write_text_atomic(args.json, json.dumps(payload, indent=2) + "\n")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="ATE (H/V), RTE-1s/5s and drift of an estimate against ground truth")
    p.add_argument("--est", required=True, help="estimated trajectory: TUM (.tum/.txt), CSV, or a recording with ground truth")
    p.add_argument("--gt", required=True, help="ground truth: TUM, CSV, or a recording with ground truth (.h5, .vrs with MPS, sequence or TLIO folder)")
    p.add_argument("--align", choices=ALIGN_MODES, default="none", help="alignment before the metrics (default: none)")
    p.add_argument("--json", metavar="OUT", help="also write the metrics to this JSON file")
    p.set_defaults(func=run)
