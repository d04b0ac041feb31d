"""A long (default 2-hour) simulated recording through the fixed-lag smoother: memory and time.

Three stages, each in its own process so that one stage's memory does not hide another's:

1. simulate the recording and write it to disk (``--recording``; reused when it exists);
2. run ``pipeline.estimate_windows`` with the fixed-lag smoother (classical graph, ``--sensors``) on
   ``FileWindows`` of the file: the recording is read from disk ``--window-s`` seconds at a
   time and the graph is built per window. The resident set size is sampled after every
   update; per ``--block-s`` block: mean and p99 update latency, RSS at the block's end;
3. load the ground truth and score the estimate (ATE, no alignment; the start state is the
   true one, as for every estimate of a recording with ground truth).

Peak RSS of stage 2 is ``ru_maxrss`` before the whole ground truth is read in stage 3.
"step" times are the wall time between consecutive updates (the update, the graph building
of new windows and all bookkeeping); "update" times are the smoother's update alone. The
JSON is rewritten after every block, marked partial until the run completes.

    nice -n 10 python scripts/long_recording_benchmark.py --duration 7200 --seed 11 \\
        --recording /tmp/mario_long_7200s_seed11.h5 --out results/long_recording.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import resource
import time
from pathlib import Path

import numpy as np

from mario_fg.atomic import write_text_atomic
from mario_fg.graph.config import FIXED_LAG_S

PAGE_MB = resource.getpagesize() / 2**20


def _rss_mb() -> float:
    """Current resident set size of this process, MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE_MB


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _simulate(args: tuple[str, float, int, str]) -> dict:
    from mario_fg.data.h5format import save_recording
    from mario_fg.sim import SimConfig, simulate_recording

    scenario, duration, seed, path = args
    t0 = time.perf_counter()
    rec = simulate_recording(SimConfig(scenario=scenario, duration=duration, seed=seed))
    save_recording(rec, path)
    return {"wall_s": time.perf_counter() - t0, "peak_rss_mb": _peak_rss_mb(), "file_mb": Path(path).stat().st_size / 2**20}


def _block_stats(t: np.ndarray, step_s: np.ndarray, rss: np.ndarray, block_s: float, update_s: np.ndarray | None = None) -> list[dict]:
    """Per ``block_s`` of recording time: time per keyframe step and, when known, per smoother
    update (ms: mean, p99), and the resident set size (MB) at the block's end and its maximum."""
    block = np.floor((t - t[0]) / block_s).astype(int)
    out = []
    for b in np.unique(block):
        sel = block == b
        row = {"block": int(b), "start_s": float(b * block_s), "updates": int(sel.sum())}
        row["step_ms_mean"], row["step_ms_p99"] = float(step_s[sel].mean() * 1e3), float(np.percentile(step_s[sel], 99) * 1e3)
        if update_s is not None:
            row["update_ms_mean"], row["update_ms_p99"] = float(update_s[sel].mean() * 1e3), float(np.percentile(update_s[sel], 99) * 1e3)
        row["rss_mb_end"], row["rss_mb_max"] = float(rss[sel][-1]), float(rss[sel].max())
        out.append(row)
    return out


class _Monitor:
    """Samples (keyframe time, wall time, RSS) after every update; writes partial results every block."""

    def __init__(self, block_s: float, write) -> None:
        self.block_s, self.write = block_s, write
        self.t: list[float] = []
        self.wall: list[float] = []
        self.rss: list[float] = []
        self.t0 = time.perf_counter()
        self.next_block = block_s

    def __call__(self, t: float) -> None:
        self.t.append(t)
        self.wall.append(time.perf_counter() - self.t0)
        self.rss.append(_rss_mb())
        if t - self.t[0] >= self.next_block:
            self.next_block += self.block_s
            print(f"{t:.0f} s of recording after {self.wall[-1]:.0f} s, RSS {self.rss[-1]:.0f} MB", flush=True)
            self.write(self.summary(partial=True))

    def summary(self, partial: bool, update_s: np.ndarray | None = None) -> dict:
        t, wall, rss = np.array(self.t), np.array(self.wall), np.array(self.rss)
        step = np.diff(np.concatenate([[0.0], wall]))
        return {
            "status": "partial: the run was still going" if partial else "complete",
            "recording_s_processed": float(t[-1] - t[0]),
            "wall_s": float(wall[-1]),
            "x_real_time": float((t[-1] - t[0]) / wall[-1]),
            "updates": len(t),
            "rss_mb_after_first_update": float(rss[0]),
            "rss_mb_max_sampled": float(rss.max()),
            "step_ms_mean": float(step.mean() * 1e3),
            "step_ms_p99": float(np.percentile(step, 99) * 1e3),
            "blocks": _block_stats(t, step, rss, self.block_s, update_s),
        }


def _estimate(args: tuple[str, str, float, float, float, dict, str]) -> dict:
    from mario_fg.data.h5format import load_recording
    from mario_fg.data.trajectory import ground_truth_trajectory
    from mario_fg.data.windows import FileWindows
    from mario_fg.eval import evaluate_trajectories
    from mario_fg.graph.incremental import RELIN_WINDOW_S
    from mario_fg.pipeline import EstimatorSpec, estimate_windows

    path, sensors, lag, block_s, window_s, payload, out = args
    rss_start = _rss_mb()
    source = FileWindows(path)
    head = {
        "method": f"classical +{sensors}, fixed-lag {lag:g} s (relinearised over the newest {RELIN_WINDOW_S:g} s), windows of {window_s:g} s read from disk",
        "recording_s": float(source.imu_t[-1] - source.imu_t[0]),
        "rss_mb_at_start": rss_start,
        "rss_mb_after_reading_timestamps": _rss_mb(),
    }

    def write(run: dict) -> None:
        write_text_atomic(out, json.dumps(payload | {"fixed_lag": head | run}, indent=2) + "\n")

    monitor = _Monitor(block_s, write)
    try:
        spec = EstimatorSpec("classical", sensors, smoother="fixed-lag", lag_s=lag, init_from_truth=True)
        result = estimate_windows(source, spec, on_update=monitor, window_s=window_s)
    except Exception as exc:
        write(monitor.summary(partial=True) | {"status": f"failed after the last update sampled: {type(exc).__name__}: {str(exc).strip()[:300]}"})
        raise
    run = monitor.summary(partial=False, update_s=result.update_times_s)
    updates = result.update_times_s
    run |= {
        "peak_rss_mb": _peak_rss_mb(),
        "keyframes": len(result.trajectory),
        "update_ms_mean": float(updates.mean() * 1e3),
        "update_ms_p99": float(np.percentile(updates, 99) * 1e3),
    }
    del source
    gt = load_recording(path).ground_truth
    m = evaluate_trajectories(result.trajectory, ground_truth_trajectory(gt)).metrics
    run |= {"ate_m": m["ate"], "ate_h_m": m["ate_h"], "ate_v_m": m["ate_v"]}
    write(run)
    return head | run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=7200.0)
    parser.add_argument("--scenario", default="mixed")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--sensors", default="all")
    parser.add_argument("--lag", type=float, default=FIXED_LAG_S)
    parser.add_argument("--block-s", type=float, default=600.0)
    parser.add_argument("--window-s", type=float, default=300.0, help="seconds per window of the smoother")
    parser.add_argument("--recording", default=None, help="where the simulated recording lives (default /tmp/...)")
    parser.add_argument("--out", default="results/long_recording.json")
    a = parser.parse_args()
    path = a.recording or f"/tmp/mario_long_{a.duration:g}s_seed{a.seed}.h5"
    ctx = mp.get_context("spawn")
    simulation: dict = {"reused": path}
    if not Path(path).exists():
        with ctx.Pool(1) as pool:
            simulation = pool.map(_simulate, [(a.scenario, a.duration, a.seed, path)])[0]
        print(json.dumps({"simulation": simulation}), flush=True)
    payload = {
        "command": (
            f"nice -n 10 python scripts/long_recording_benchmark.py --duration {a.duration:g} --scenario {a.scenario} "
            f"--seed {a.seed} --sensors {a.sensors} --lag {a.lag:g} --block-s {a.block_s:g} --window-s {a.window_s:g}"
        ),
        "data": f"simulated '{a.scenario}' recording, {a.duration:g} s, seed {a.seed}, the classical graph's keyframes, written to disk first",
        "machine": "2 CPU cores shared with other jobs (timings are upper bounds)",
        "simulation": simulation,
    }
    with ctx.Pool(1) as pool:
        run = pool.map(_estimate, [(path, a.sensors, a.lag, a.block_s, a.window_s, payload, a.out)])[0]
    print(json.dumps(run, indent=2))


if __name__ == "__main__":
    main()
