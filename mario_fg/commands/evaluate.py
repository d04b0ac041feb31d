"""``mario-fg evaluate --est EST --gt GT``: ATE / RTE / drift of a trajectory against ground truth."""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import numpy as np

from mario_fg.atomic import write_text_atomic
from mario_fg.commands.options import declare_paths
from mario_fg.data.load import RECORDING_SUFFIXES, VRS_SUFFIX, load_any
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory, read_trajectory
from mario_fg.errors import InputError
from mario_fg.eval.alignment import ALIGN_MODES, alignment
from mario_fg.eval.association import Matched, associate
from mario_fg.eval.metrics import Evaluation, evaluate_trajectories, path_length
from mario_fg.geometry import rotation_from_wxyz

MM_RATIO = (300.0, 3000.0)
"""Estimated / true path length taken as positions in millimetres."""
MIN_PATH_M = 0.5
CONVENTION_STEP_S = 1.0
CONVENTION_MIN_ERROR_DEG = 10.0
CONVENTION_GAIN = 3.0
"""A reading of the quaternions must fit this many times better than the file's to be named."""
MAX_ALIGN_TILT_DEG = 30.0
"""An se3 alignment that tilts the estimate more than this between two gravity-aligned frames is suspect."""


def load_trajectory(path: str) -> Trajectory:
    """A TUM or CSV trajectory file, or the ground truth of a recording (file or folder, see :func:`load_any`)."""
    p = Path(path)
    if p.is_dir() or p.suffix.lower() in (*RECORDING_SUFFIXES, VRS_SUFFIX):
        rec = load_any(path)
        if rec.ground_truth is None:
            raise InputError(f"{path}: recording has no ground truth trajectory")
        return ground_truth_trajectory(rec.ground_truth)
    return read_trajectory(path)


def _relative_rotation_error_deg(q_est: np.ndarray, q_gt: np.ndarray, step: int) -> float:
    """RMS angle (deg) between the est and truth rotations over ``step`` poses, in the body frame (no alignment needed)."""
    re, rg = rotation_from_wxyz(q_est), rotation_from_wxyz(q_gt)
    d_est = re[:-step].inv() * re[step:]
    d_gt = rg[:-step].inv() * rg[step:]
    return float(np.degrees(np.sqrt(np.mean((d_gt.inv() * d_est).magnitude() ** 2))))


def convention_warnings(m: Matched, est_name: str) -> list[str]:
    """What looks like a file-convention mistake in the estimate ``m.est`` against ``m.gt``, with the fix.

    Positions in millimetres (path ``MM_RATIO`` times the truth's); quaternions that fit the
    truth's rotations ``CONVENTION_GAIN`` times better when read in w,x,y,z order or inverted
    (relative rotations over ``CONVENTION_STEP_S``, so no alignment is involved; only the best
    reading is named).
    """
    out = []
    length_est, length_gt = path_length(m.est.p), path_length(m.gt.p)
    if length_gt > MIN_PATH_M and MM_RATIO[0] <= length_est / length_gt <= MM_RATIO[1]:
        out.append(f"{est_name}: path {length_est:.4g} m long against {length_gt:.4g} m of the ground truth: positions in millimetres? divide by 1000")
    if len(m.t) < 3:
        return out
    step = max(int(round(CONVENTION_STEP_S / float(np.median(np.diff(m.t))))), 1)
    if step >= len(m.t):
        return out
    as_given = _relative_rotation_error_deg(m.est.q, m.gt.q, step)
    conj = m.est.q * np.array([1.0, -1.0, -1.0, -1.0])
    readings = {
        "stored in w,x,y,z order (TUM wants qx qy qz qw)? reorder the columns": m.est.q[:, [1, 2, 3, 0]],
        "inverted (q_B_W instead of q_W_B)? conjugate them": conj,
    }
    errors = {fix: _relative_rotation_error_deg(q, m.gt.q, step) for fix, q in readings.items()}
    fix = min(errors, key=errors.get)
    if as_given > CONVENTION_MIN_ERROR_DEG and errors[fix] * CONVENTION_GAIN < as_given:
        out.append(f"{est_name}: quaternions look {fix} (rotation error {errors[fix]:.3g} deg read that way, {as_given:.3g} deg as given)")
    return out


def alignment_warning(m: Matched, align: str) -> str | None:
    """A warning when an ``se3`` alignment tilts the estimate by more than ``MAX_ALIGN_TILT_DEG``."""
    if align != "se3":
        return None
    R, _ = alignment(m.est.p, m.gt.p, align)
    tilt = float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
    if tilt <= MAX_ALIGN_TILT_DEG:
        return None
    return (
        f"--align se3 tilts the estimate by {tilt:.0f} deg (both frames are gravity-aligned, so a near-planar path "
        "lets the fit flip or tilt it and the metrics look better than they are): use --align yaw"
    )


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
    m = associate(est, gt)
    for text in [*convention_warnings(m, str(args.est)), alignment_warning(m, args.align)]:
        if text:
            warnings.warn(text, stacklevel=1)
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
    declare_paths(p, inputs=("est", "gt"), outputs=("json",))
