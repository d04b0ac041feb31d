"""Which elimination ordering gtsam's Cholesky passes on, over the estimators' own solves.

    OMP_NUM_THREADS=1 python scripts/cholesky_orderings.py [--durations 60 300] [--seeds 880005 880006] \
        [--variants graph-fused:tlio:all graph-fused:tlio:base classical:tlio:all classical:tlio:base] \
        [--out results/cholesky_orderings]
    python scripts/cholesky_orderings.py --from-json results/cholesky_orderings.json   # the report again, no runs

Each run simulates a ``mixed`` recording (``--seeds``: never used for tuning) and estimates it
through ``mario_fg.pipeline.estimate`` (benchmark protocol start). Every linear solve of the
run is counted by the ordering that solved it (``graph.ordering.keyframe_orderings``, then plain
COLAMD) or QR. On the first damped system of a learned graph (graph-fused) each ordering is also tried on
its own: pass / fail, CPU seconds, and the largest difference from the QR solution relative to
its largest entry. The run's LM iterations and ATE are recorded beside.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import gtsam
import numpy as np
from _common import provenance, score, single_thread

from mario_fg.atomic import write_text_atomic

ORDERINGS = ("colamd_root_last", "backwards_in_time", "colamd")
"""Names of the orderings ``levenberg_marquardt`` hands ``solve_linear`` for the keyframe graphs."""


def _first_system(lin: gtsam.GaussianFactorGraph, orderings: list) -> dict:
    """Each ordering on its own on ``lin``: pass, CPU s, max |x - x_QR| / max |x_QR|."""
    t0 = time.process_time()
    ref = lin.optimize(orderings[-1], gtsam.EliminateQR)
    out = {"qr_s": time.process_time() - t0}
    keys = list(lin.keys())
    scale = max(float(np.abs(ref.at(k)).max()) for k in keys)
    for name, ordering in zip(ORDERINGS, orderings):
        t0 = time.process_time()
        try:
            x = lin.optimize(ordering)
        except RuntimeError:
            out[name] = {"passed": False, "cpu_s": time.process_time() - t0}
            continue
        diff = max(float(np.abs(x.at(k) - ref.at(k)).max()) for k in keys) / scale
        out[name] = {"passed": True, "cpu_s": time.process_time() - t0, "rel_diff_to_qr": diff}
    return out


def run(method: str, backbone: str, sensors: str, duration: float, seed: int) -> dict:
    """One estimate with every linear solve counted by the ordering (or QR) that solved it."""
    import mario_fg.pipeline as pipeline
    from mario_fg import solver
    from mario_fg.sim import SimConfig, simulate_recording

    solved: Counter = Counter()
    first: dict = {}
    original = solver.solve_linear

    def counted(lin, orderings, state=None):
        orderings = list(orderings)
        if len(orderings) == len(ORDERINGS) and lin.size() > 10 * len(orderings) and not first and method != "classical":
            first.update(_first_system(lin, orderings))
        x = original(lin, orderings, state)
        failed = (state or {}).get("failed", 0)
        solved["qr" if failed >= len(orderings) else ORDERINGS[len(ORDERINGS) - len(orderings) + failed]] += 1
        return x

    rec = simulate_recording(SimConfig(scenario="mixed", duration=duration, seed=seed))
    spec = pipeline.EstimatorSpec(method=method, sensors=sensors, backbone=backbone, init_from_truth=True)
    solver.solve_linear = counted
    try:
        c0 = time.process_time()
        est = pipeline.estimate(rec, spec)
        cpu = time.process_time() - c0
    finally:
        solver.solve_linear = original
    metrics = score(est.trajectory, rec)
    return {
        "method": method, "backbone": backbone, "sensors": sensors, "duration_s": rec.duration, "seed": seed,
        "solves": dict(solved), "first_system": first or None, "solver": est.solution.solver, "cpu_s": cpu,
        "ate_m": metrics["ate"], "heading_rmse_deg": metrics["heading_rmse_deg"],
    }


def _report(runs: list[dict], source: dict) -> str:
    lines = [
        "# Cholesky by elimination ordering",
        "",
        f"`{source['command']}` (commit {source['commit']}). Simulated `mixed` recordings, benchmark protocol start.",
        "Solves: how many linear solves of the run each ordering solved (a failed ordering is skipped for the rest of",
        "its LM run). First system: each ordering alone on the first damped system of the learned graph's solve.",
        "",
        "| run | solves by ordering | QR solves | first system: pass (CPU s) | LM iterations | CPU s | ATE m |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        solves = ", ".join(f"{k} {v}" for k, v in r["solves"].items() if k != "qr") or "-"
        fs = r["first_system"]
        first = "-" if fs is None else ", ".join(
            f"{name} {'pass' if fs[name]['passed'] else 'FAIL'} ({fs[name]['cpu_s']:.2f})" for name in ORDERINGS
        ) + f", QR ({fs['qr_s']:.2f})"
        name = f"{r['method']} {r['backbone']} {r['sensors']} {r['duration_s']:.0f} s seed {r['seed']}"
        lines.append(f"| {name} | {solves} | {r['solves'].get('qr', 0)} | {first} | {r['solver']['iterations']} | {r['cpu_s']:.1f} | {r['ate_m']:.3f} |")
    diffs = [fs[n]["rel_diff_to_qr"] for fs in (r["first_system"] for r in runs) if fs for n in ORDERINGS if fs[n]["passed"]]
    qr = sum(r["solves"].get("qr", 0) for r in runs)
    lines += ["", f"{len(runs)} runs, {qr} QR solves. Largest difference of a Cholesky solution from QR's over the {len(diffs)} "
              f"first systems it passed: {max(diffs, default=float('nan')):.1e} of the solution's largest entry."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", type=float, nargs="+", default=[60.0, 300.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[880005, 880006])
    ap.add_argument("--variants", nargs="+", default=["graph-fused:tlio:all", "graph-fused:tlio:base", "classical:tlio:all", "classical:tlio:base"])
    ap.add_argument("--out", type=Path, default=Path("results/cholesky_orderings"))
    ap.add_argument("--from-json", type=Path, help="rewrite the report of this JSON record (no runs)")
    a = ap.parse_args(argv)
    if a.from_json:
        record = json.loads(a.from_json.read_text())
        write_text_atomic(a.from_json.with_suffix(".md"), _report(record["runs"], record["_source"]))
        return 0
    single_thread()
    warnings.simplefilter("ignore")
    runs = []
    for seed in a.seeds:
        for duration in a.durations:
            for variant in a.variants:
                method, backbone, sensors = variant.split(":")
                runs.append(run(method, backbone, sensors, duration, seed))
                print(json.dumps({k: runs[-1][k] for k in ("method", "sensors", "duration_s", "seed", "solves", "cpu_s", "ate_m")}), flush=True)
    source = provenance(seeds=a.seeds, data=f"simulated mixed recordings, seeds {a.seeds}, durations {a.durations}")
    write_text_atomic(a.out.with_suffix(".json"), json.dumps({"_source": source, "runs": runs}, indent=1))
    write_text_atomic(a.out.with_suffix(".md"), _report(runs, source))
    return 0


if __name__ == "__main__":
    sys.exit(main())
