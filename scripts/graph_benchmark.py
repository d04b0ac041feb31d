"""Speed of the classical graph: batch, ISAM2 and fixed-lag side by side on one simulated recording.

The graph is the classical estimator's (``CLASSICAL``: the pedestrian model, the protections),
with the ``--sensors`` set's analytic sensors; the start state is the true one (benchmark protocol).

Reports seconds of recording per wall second (x real time), per-update latency (mean, p99)
for the incremental smoothers, peak RSS of each run (a separate process per smoother, so
one run's memory does not hide another's), and the ATE of each.

    python scripts/graph_benchmark.py --duration 300 --seed 3 --out results/graph_benchmark.json
    python scripts/graph_benchmark.py --smoothers fixed-lag --keyframe-hz 5 10   # keyframe rates side by side
    python scripts/graph_benchmark.py --lag 5 10   # fixed-lag windows side by side
    python scripts/graph_benchmark.py --smoothers fixed-lag --relin-window 3 lag   # relinearise 3 s / the whole lag
    python scripts/graph_benchmark.py --smoothers fixed-lag --engines time-ordered gtsam   # ours against gtsam's smoother
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import resource
import time
from dataclasses import replace

import numpy as np

from mario_fg.atomic import write_text_atomic
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph.config import CLASSICAL, FIXED_LAG_S, SENSOR_SETS
from mario_fg.graph.incremental import FIXED_LAG_ENGINES, RELIN_WINDOW_S, solve_incremental
from mario_fg.graph.smoother import solve_batch
from mario_fg.sim import SimConfig, simulate_recording


def _run(args: tuple[str, str, float, int, str, float, float, float | None, str]) -> dict:
    smoother, scenario, duration, seed, sensors, lag, keyframe_hz, relin_window, engine = args
    rec = simulate_recording(SimConfig(scenario=scenario, duration=duration, seed=seed))
    config = replace(CLASSICAL, sensors=SENSOR_SETS[sensors], keyframe_hz=keyframe_hz)
    t0 = time.perf_counter()
    if smoother == "batch":
        traj = solve_batch(rec, config).trajectory
        updates = None
    else:
        result = solve_incremental(rec, config, smoother, lag, relin_window_s=relin_window, engine=engine)
        traj, updates = result.trajectory, result.update_times_s
    wall = time.perf_counter() - t0
    m = evaluate_trajectories(traj, ground_truth_trajectory(rec.ground_truth)).metrics
    out = {
        "smoother": smoother,
        "keyframe_hz": keyframe_hz,
        "lag_s": lag if smoother == "fixed-lag" else None,
        "engine": engine if smoother == "fixed-lag" else None,
        "relin_window_s": (relin_window if relin_window is not None else "lag") if smoother == "fixed-lag" else None,
        "wall_s": wall,
        "x_real_time": rec.duration / wall,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "ate_m": m["ate"],
        "ate_v_m": m["ate_v"],
        "keyframes": len(traj),
    }
    if updates is not None:
        out["update_ms_mean"] = float(np.mean(updates) * 1e3)
        out["update_ms_p90"] = float(np.percentile(updates, 90) * 1e3)
        out["update_ms_p99"] = float(np.percentile(updates, 99) * 1e3)
        out["update_ms_max"] = float(np.max(updates) * 1e3)
        half = len(updates) // 2
        out["update_ms_mean_first_half"] = float(np.mean(updates[:half]) * 1e3)
        out["update_ms_mean_second_half"] = float(np.mean(updates[half:]) * 1e3)
    return out


def _windows(smoother: str, lags: list[float], relin: list[float | None], engines: list[str]) -> list[tuple[float, float | None, str]]:
    """(lag, relinearisation window, engine) runs of one smoother: one run unless it is the fixed lag."""
    if smoother != "fixed-lag":
        return [(lags[0], relin[0], engines[0])]
    return [(lag, w, e) for lag in lags for e in engines for w in (relin if e == "time-ordered" else [None])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--scenario", default="mixed")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--sensors", default="all", choices=tuple(SENSOR_SETS))
    parser.add_argument("--lag", type=float, nargs="+", default=[FIXED_LAG_S], help="fixed-lag windows to run, s (default: %(default)s)")
    parser.add_argument(
        "--relin-window", nargs="+", default=[f"{RELIN_WINDOW_S:g}"],
        help="how far back the fixed-lag smoother relinearises, s, or 'lag' for the whole lag (default: %(default)s)",
    )
    parser.add_argument(
        "--engines", nargs="+", choices=tuple(FIXED_LAG_ENGINES), default=["time-ordered"],
        help="fixed-lag engines to run ('gtsam': gtsam's IncrementalFixedLagSmoother, which relinearises the whole lag)",
    )
    parser.add_argument("--smoothers", nargs="+", choices=("batch", "isam2", "fixed-lag"), default=["batch", "isam2", "fixed-lag"])
    parser.add_argument("--keyframe-hz", type=float, nargs="+", default=[CLASSICAL.keyframe_hz], help="keyframe rates to run (default: the classical graph's, %(default)s)")
    parser.add_argument("--out", default="results/graph_benchmark.json")
    a = parser.parse_args()
    try:
        relin = [None if w == "lag" else float(w) for w in a.relin_window]
    except ValueError:
        parser.error(f"--relin-window takes seconds or 'lag', got {a.relin_window}")
    runs = []
    ctx = mp.get_context("spawn")
    jobs = [(s, h, lag, w, e) for h in a.keyframe_hz for s in a.smoothers for lag, w, e in _windows(s, a.lag, relin, a.engines)]
    for smoother, keyframe_hz, lag, relin_window, engine in jobs:
        with ctx.Pool(1) as pool:
            runs.append(pool.map(_run, [(smoother, a.scenario, a.duration, a.seed, a.sensors, lag, keyframe_hz, relin_window, engine)])[0])
        print(json.dumps(runs[-1]))
    payload = {
        "command": f"python scripts/graph_benchmark.py --duration {a.duration:g} --scenario {a.scenario} --seed {a.seed} --sensors {a.sensors} --lag {' '.join(f'{x:g}' for x in a.lag)} --relin-window {' '.join(a.relin_window)} --engines {' '.join(a.engines)} --smoothers {' '.join(a.smoothers)} --keyframe-hz {' '.join(f'{h:g}' for h in a.keyframe_hz)}",
        "data": f"simulated '{a.scenario}' recording, {a.duration:g} s, seed {a.seed}, keyframes at {', '.join(f'{h:g}' for h in a.keyframe_hz)} Hz",
        "runs": runs,
    }
    write_text_atomic(a.out, json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
