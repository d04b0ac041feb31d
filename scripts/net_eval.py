"""Held-out trajectories of the shipped networks through ``mario_fg.pipeline.estimate`` (benchmark protocol).

    python scripts/net_eval.py [--backbones tlio airio] [--sensors base pose all] [--methods network]
        [--attitude auto] [--per-subject 1] [--out results/nets_eval]

Test split of the benchmark protocol (``mario_fg.sim.benchmark.PROTOCOL``: 10 people unseen in
training and validation, 300-s recordings; ``--per-subject 1`` takes the first recording of each
test subject, 2 takes both). Every cell is ``pipeline.estimate(rec, EstimatorSpec(method,
sensors, backbone, init_from_truth=True, attitude))``: the true start state, then no ground truth;
the recording is reduced to the streams the sensor set names. ATE (m), horizontal / vertical ATE
and heading RMSE (deg) with no alignment (``mario_fg.eval.evaluate_trajectories``). Per cell the
change of ATE against Base of the same backbone and method is reported as the mean over recordings
of the per-recording change, with the number of recordings where the set beats Base.
Cells are cached in ``<mario-fg cache>/net_eval_cells.json`` keyed by recording, cell, attitude and the
shipped model file's modification time, so a rerun computes only new or retrained cells.
Writes ``<out>.json`` and ``<out>.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from mario_fg.atomic import write_text_atomic
from mario_fg.data.h5format import load_recording
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sensors import SENSOR_SETS
from mario_fg.sim.benchmark import PROTOCOL, protocol_root
from mario_fg.train.config import default_cache_dir
from mario_fg.train.dataset import split_files

KEYS = ("ate", "ate_h", "ate_v", "heading_rmse_deg")


def test_files(per_subject: int) -> list[Path]:
    """The protocol's test recordings, at most ``per_subject`` per test subject (in list order)."""
    files, seen = [], {}
    for f in split_files(protocol_root(default_cache_dir()), "test"):
        subj = f.name.split("_")[0]
        if seen.get(subj, 0) < per_subject:
            files.append(f)
            seen[subj] = seen.get(subj, 0) + 1
    return files


def model_stamp(spec: EstimatorSpec) -> str:
    """The shipped network file's modification time (a retrained model recomputes its cells)."""
    from mario_fg.nets.registry import WEIGHTS_DIR, shipped_index

    name = spec.network_name()
    rec = shipped_index().get(name or "", {})
    return str((WEIGHTS_DIR / rec["file"]).stat().st_mtime_ns) if rec else "none"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backbones", nargs="+", default=["tlio", "airio"])
    ap.add_argument("--sensors", nargs="+", default=["base", "pose", "all"])
    ap.add_argument("--methods", nargs="+", default=["network"])
    ap.add_argument("--attitude", default="auto")
    ap.add_argument("--models", nargs="*", default=[], help="extra shipped models run with method network (e.g. tlio-base-ft), as cells network/<arch>/<rest of the name>")
    ap.add_argument("--per-subject", type=int, default=1)
    ap.add_argument("--max-recordings", type=int, default=0, help="only the first N test recordings (0: all)")
    ap.add_argument("--out", default="results/nets_eval")
    args = ap.parse_args()
    torch.set_num_threads(1)
    files = test_files(args.per_subject)
    files = files[: args.max_recordings] if args.max_recordings else files
    cache_file = default_cache_dir() / "net_eval_cells.json"
    cache = json.loads(cache_file.read_text()) if cache_file.exists() else {}
    rows = []
    for f in files:
        rec = load_recording(f)
        gt = ground_truth_trajectory(rec.ground_truth)
        row = {"file": f.name, "duration_s": round(float(gt.t[-1] - gt.t[0]), 1), "cells": {}}
        for method in args.methods:
            for bb in args.backbones:
                extra = [f"model:{m}" for m in args.models if m.startswith(bb + "-")] if method == "network" else []
                for s in list(args.sensors) + extra:
                    model = ""
                    if s.startswith("model:"):
                        model, s = s[len("model:"):], s[len("model:"):].split("-", 1)[1]
                    sensors = next(x for x in sorted(SENSOR_SETS, key=len, reverse=True) if s.startswith(x)) if model else s
                    spec = EstimatorSpec(method=method, sensors=sensors, backbone=bb, model=model, init_from_truth=True, attitude=args.attitude)
                    key = f"{f.name}|{method}|{bb}|{s}|{args.attitude}|{model_stamp(spec)}"
                    if key not in cache:
                        t0 = time.perf_counter()
                        ev = evaluate_trajectories(estimate(rec, spec).trajectory, gt)
                        cache[key] = {**{k: float(ev.metrics[k]) for k in KEYS}, "path_length_m": ev.path_length_m,
                                      "seconds": round(time.perf_counter() - t0, 1)}
                        write_text_atomic(cache_file, json.dumps(cache, indent=1))
                    cell = dict(cache[key])
                    row["path_length_m"] = cell.pop("path_length_m")
                    row["cells"][f"{method}/{bb}/{s}"] = cell
        rows.append(row)
        print(f.name, {k: round(v["ate"], 2) for k, v in row["cells"].items()}, flush=True)
    summary = {}
    for cell in rows[0]["cells"]:
        method, bb, s = cell.split("/")
        vals = {k: [r["cells"][cell][k] for r in rows] for k in KEYS}
        base = [r["cells"][f"{method}/{bb}/base"]["ate"] for r in rows] if f"{method}/{bb}/base" in rows[0]["cells"] else None
        d = {**{k: float(np.mean(v)) for k, v in vals.items()}, "ate_std": float(np.std(vals["ate"]))}
        if base is not None and s != "base":
            change = [100.0 * (a / b - 1.0) for a, b in zip(vals["ate"], base)]
            d["ate_change_pct_mean"] = float(np.mean(change))
            d["ate_change_pct_of_means"] = float(100.0 * (np.mean(vals["ate"]) / np.mean(base) - 1.0))
            d["beats_base"] = int(sum(c < 0 for c in change))
        summary[cell] = d
    out = {
        "command": "python scripts/net_eval.py " + " ".join(sys.argv[1:]),
        "protocol": {"benchmark": f"mario_fg.sim.benchmark.PROTOCOL (seed {PROTOCOL.seed})", "split": "test",
                     "recordings": len(rows), "init_from_truth": True, "alignment": "none", "attitude": args.attitude},
        "summary": summary, "recordings": rows,
    }
    write_text_atomic(f"{args.out}.json", json.dumps(out, indent=2) + "\n")
    lines = [
        "# Networks on the held-out test split (benchmark protocol, `mario_fg.pipeline.estimate`)",
        "",
        f"Generated by `{out['command']}`. {len(rows)} recordings of {rows[0]['duration_s']:.0f} s, one per test subject",
        f"(unseen in training and validation), path length {np.mean([r['path_length_m'] for r in rows]):.0f} m on average;",
        f"true start state, then no ground truth; attitude `{args.attitude}`; no alignment. ATE mean ± std over recordings (m);",
        "change vs Base: mean over recordings of the per-recording change, and how many recordings beat Base.",
        "",
        "| method | backbone | sensors | ATE (m) | ATE-H | ATE-V | heading RMSE (deg) | vs Base | beats Base |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cell, d in summary.items():
        method, bb, s = cell.split("/")
        vs = f"{d['ate_change_pct_mean']:+.0f} %" if "ate_change_pct_mean" in d else "-"
        beats = f"{d['beats_base']}/{len(rows)}" if "beats_base" in d else "-"
        lines.append(f"| {method} | {bb} | {s} | {d['ate']:.2f} ± {d['ate_std']:.2f} | {d['ate_h']:.2f} | {d['ate_v']:.2f} | "
                     f"{d['heading_rmse_deg']:.1f} | {vs} | {beats} |")
    lines.append("")
    write_text_atomic(f"{args.out}.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
