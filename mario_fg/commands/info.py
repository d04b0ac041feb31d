"""``mario-fg info FILE``: streams, rates, duration and calibration of a recording (any format of :func:`load_any`)."""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.commands.options import declare_paths
from mario_fg.data import Recording
from mario_fg.data.load import load_any


def summary(rec: Recording) -> dict:
    """A JSON-ready summary: per stream its name, samples, rate, span and extrinsic."""
    streams = {}
    for role, s in rec.streams().items():
        T = s.T_B_S
        entry = {
            "name": s.name,
            "samples": int(len(s.t)),
            "rate_hz": round(s.rate_hz, 3),
            "start_s": float(s.t[0]),
            "end_s": float(s.t[-1]),
            "T_B_S_translation_m": [round(float(x), 6) for x in T[:3, 3]],
            "T_B_S_rotation_deg": [round(float(x), 3) for x in Rotation.from_matrix(T[:3, :3]).as_rotvec(degrees=True)],
        }
        noise = getattr(s, "noise", None)
        if noise is not None:
            entry["noise"] = vars(noise)
        elif getattr(s, "noise_std", None) is not None:
            entry["noise_std"] = s.noise_std
        streams[role] = entry
    out = {"duration_s": round(rec.duration, 6), "start_ns": int(rec.start_ns), "streams": streams}
    gt = rec.ground_truth
    if gt is not None:
        length = float(np.sum(np.linalg.norm(np.diff(gt.p, axis=0), axis=1)))
        out["ground_truth"] = {
            "poses": int(len(gt.t)),
            "rate_hz": round(float(1 / np.median(np.diff(gt.t))), 3) if len(gt.t) > 1 else 0.0,
            "path_length_m": round(length, 3),
            "altitude_range_m": round(float(np.ptp(gt.p[:, 2])), 3),
            "lower_body": gt.lower_body is not None,
            "activities": list(gt.activity_names),
        }
    out["metadata"] = rec.metadata
    return out


def format_summary(info: dict) -> str:
    lines = [f"duration {info['duration_s']:.3f} s"]
    lines.append(f"{'stream':<6} {'name':<12} {'samples':>9} {'rate Hz':>9}  T_B_S translation (m)")
    for role, s in info["streams"].items():
        tr = " ".join(f"{x:+.4f}" for x in s["T_B_S_translation_m"])
        lines.append(f"{role:<6} {s['name']:<12} {s['samples']:>9d} {s['rate_hz']:>9.2f}  {tr}")
    gt = info.get("ground_truth")
    if gt:
        lines.append(
            f"ground truth: {gt['poses']} poses at {gt['rate_hz']:.1f} Hz, path {gt['path_length_m']:.2f} m, "
            f"altitude range {gt['altitude_range_m']:.2f} m, lower body: {'yes' if gt['lower_body'] else 'no'}"
        )
    else:
        lines.append("ground truth: none")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    info = summary(load_any(args.file))
    print(json.dumps(info, indent=2) if args.json else format_summary(info))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summarise a recording: streams, rates, duration, calibration")
    p.add_argument("file", help="recording: .h5, Aria .vrs, Aria/Nymeria/AEA sequence folder or TLIO folder")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)
    declare_paths(p, inputs=("file",))
