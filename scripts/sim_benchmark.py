"""Simulator speed: simulated seconds per wall second, all sensors at native rates.

    python scripts/sim_benchmark.py [--scenarios mixed walk] [--duration 1200] [--repeats 2]
        [--out results/sim_benchmark.json]
    python scripts/sim_benchmark.py --protocol [--cache DIR] [--out results/sim_protocol.json]

``--protocol`` generates the benchmark protocol (``mario_fg.sim.benchmark.PROTOCOL``) into the
cache (``$MARIO_FG_CACHE`` or ~/.cache/mario-fg) and records its size and the CPU time it took.

Each run times :func:`mario_fg.sim.simulate_recording` (subject, schedule, lower body,
head, both IMUs at 1000/800 Hz, magnetometer 10 Hz, barometer 50 Hz, 1 kHz ground truth,
100 Hz lower-body pose); the best of ``--repeats`` is reported, with CPU time beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

from mario_fg.atomic import write_text_atomic
from mario_fg.sim import SimConfig, simulate_recording
from mario_fg.sim.benchmark import PROTOCOL, protocol_root


def protocol(cache: str, out: str) -> None:
    """Generate the benchmark protocol and write its manifest summary and CPU time to ``out``."""
    from dataclasses import asdict

    from mario_fg.train.config import default_cache_dir

    w0, c0 = time.perf_counter(), time.process_time()
    root = protocol_root(cache or default_cache_dir())
    manifest = json.loads((root / "manifest.json").read_text())
    per_split = {}
    for e in manifest["recordings"]:
        d = per_split.setdefault(e["split"], {"recordings": 0, "hours": 0.0, "scenarios": {}})
        d["recordings"] += 1
        d["hours"] += manifest["duration_s"] / 3600.0
        d["scenarios"][e["scenario"]] = d["scenarios"].get(e["scenario"], 0) + 1
    report = {
        "benchmark": "benchmark protocol generation (mario_fg.sim.benchmark.PROTOCOL)",
        "folder": str(root),
        "spec": asdict(PROTOCOL),
        "subjects": {k: len(v) for k, v in manifest["subjects"].items()},
        "per_split": per_split,
        "wall_s": round(time.perf_counter() - w0, 1),
        "cpu_s": round(time.process_time() - c0, 1),
        "note": "wall/cpu 0 when the folder already existed; the first generation's figures are kept in git",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "load_average_1min": os.getloadavg()[0],
    }
    write_text_atomic(out, json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["mixed", "walk", "stairs", "office"])
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="")
    ap.add_argument("--protocol", action="store_true", help="generate the benchmark protocol instead (see above)")
    ap.add_argument("--cache", default="", help="--protocol: cache folder (default $MARIO_FG_CACHE or ~/.cache/mario-fg)")
    args = ap.parse_args()
    if args.protocol:
        protocol(args.cache, args.out or "results/sim_protocol.json")
        return
    args.out = args.out or "results/sim_benchmark.json"
    runs = []
    for scenario in args.scenarios:
        best_wall, best_cpu = float("inf"), float("inf")
        for _ in range(args.repeats):
            cfg = SimConfig(scenario=scenario, duration=args.duration, seed=args.seed)
            w0, c0 = time.perf_counter(), time.process_time()
            rec = simulate_recording(cfg)
            best_wall = min(best_wall, time.perf_counter() - w0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        runs.append(
            {
                "scenario": scenario,
                "simulated_s": rec.duration,
                "wall_s": round(best_wall, 3),
                "cpu_s": round(best_cpu, 3),
                "x_real_time_wall": round(rec.duration / best_wall, 1),
                "x_real_time_cpu": round(rec.duration / best_cpu, 1),
                "samples": {k: int(len(s.t)) for k, s in rec.streams().items()},
            }
        )
        print(json.dumps(runs[-1]))
    report = {
        "benchmark": "simulator throughput (simulated seconds per wall second)",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "runs": runs,
    }
    write_text_atomic(args.out, json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
