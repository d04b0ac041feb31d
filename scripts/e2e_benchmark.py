"""End-to-end speed: recording on disk -> networks -> graph -> metrics, per estimator variant.

    python scripts/e2e_benchmark.py [--recording REC.h5] [--duration S] [--out results/e2e_benchmark.json]

Default recording: the first 60 s of the first test recording of the shipped weights'
simulated benchmark (a test subject, benchmark seed 0), loaded from disk by every variant. Each learned graph
variant runs through ``mario_fg.pipeline.estimate`` (what ``mario-fg estimate`` runs; benchmark
protocol), timed in wall and CPU seconds (CPU: all threads of this process, i.e. what idle cores
would need); the pipeline's own stage timings (wall) are recorded beside them.
Speed = seconds of recording per second. The target (issue 6): graph-fused TLIO +All >= 50x
real time on 2 CPU cores. One warm-up run on a 5 s crop first keeps imports and model loading
out of the timings. Torch runs on 1 thread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from contextlib import contextmanager

import torch

from mario_fg.ablate.config import BENCHMARK
from mario_fg.ablate.sequences import crop_recording, split_sequences
from mario_fg.atomic import write_text_atomic
from mario_fg.data.load import load_any
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.train.dataset import benchmark_root

VARIANTS: tuple[tuple[str, str, str], ...] = (
    ("graph-fused", "tlio", "all"),
    ("network", "tlio", "all"),
    ("network-fused", "tlio", "all"),
    ("hybrid", "tlio", "all"),
    ("graph-fused", "tlio", "base"),
    ("graph-fused", "eqnio", "all"),
    ("graph-fused", "ronin", "all"),
    ("graph-fused", "airio", "all"),
)
"""(method, backbone, sensor set) per run; the first is the issue's target."""
TARGET_X = 50.0
KEYFRAME_HZ = 10.0


class Stages:
    """Wall and CPU seconds per named stage."""

    def __init__(self) -> None:
        self.times: dict[str, dict[str, float]] = {}

    @contextmanager
    def __call__(self, name: str):
        w, c = time.perf_counter(), time.process_time()
        yield
        self.times[name] = {"wall_s": time.perf_counter() - w, "cpu_s": time.process_time() - c}


def run_variant(path: str, duration: float, method: str, backbone: str, sensors: str) -> tuple[dict, object, object]:
    """Stage timings, the estimate and the loaded recording of one variant (:func:`mario_fg.pipeline.estimate`,
    benchmark protocol; its stage timings are wall-clock, the total's CPU time is measured here)."""
    stage = Stages()
    with stage("load recording"):
        rec = load_any(path)
        rec = crop_recording(rec, rec.imu.t[0] + duration) if duration > 0 else rec
    with stage("estimate"):
        result = estimate(rec, EstimatorSpec(method, sensors, backbone, keyframe_hz=KEYFRAME_HZ, init_from_truth=True))
    with stage("metrics"):
        ev = evaluate_trajectories(result.trajectory, ground_truth_trajectory(rec.ground_truth))
    total = {k: sum(s[k] for s in stage.times.values()) for k in ("wall_s", "cpu_s")}
    return {
        "method": method, "backbone": backbone, "sensors": sensors, "stages": stage.times, "pipeline_stages_wall_s": result.timings,
        "total": total, "x_real_time_wall": rec.duration / total["wall_s"], "x_real_time_cpu": rec.duration / total["cpu_s"],
        "ate_m": ev.metrics["ate"],
    }, result.trajectory, rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", default="", help="recording file (default: the first simulated test recording)")
    ap.add_argument("--duration", type=float, default=60.0, help="crop to the first S seconds (0 = whole; default: %(default)g)")
    ap.add_argument("--out", default="results/e2e_benchmark.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    path = a.recording or split_sequences(benchmark_root(BENCHMARK), 1)[0].path
    run_variant(path, 5.0, *VARIANTS[0])
    load_before = os.getloadavg()
    runs = []
    for method, backbone, sensors in VARIANTS:
        try:
            result, traj, rec = run_variant(path, a.duration, method, backbone, sensors)
        except Exception as exc:  # noqa: BLE001 - a variant that cannot run is reported, the others go on
            runs.append({"method": method, "backbone": backbone, "sensors": sensors, "error": f"{type(exc).__name__}: {exc}"})
            continue
        runs.append(result)
        print(f"{method} {backbone} {sensors}: {result['x_real_time_wall']:.1f}x wall, {result['x_real_time_cpu']:.1f}x CPU, "
              f"ATE {result['ate_m']:.2f} m", flush=True)
    target = runs[0]
    record = {
        "command": "python scripts/e2e_benchmark.py " + " ".join(sys.argv[1:]),
        "recording": path, "duration_s": a.duration or "whole", "keyframe_hz": KEYFRAME_HZ, "torch_threads": 1,
        "machine": {"cpu_count": os.cpu_count(), "loadavg_before": load_before, "loadavg_after": os.getloadavg()},
        "note": "x_real_time_wall = recording s / wall s on this (shared) machine; x_real_time_cpu = recording s / CPU s "
                "of this process, the speed on one idle core for the single-threaded stages.",
        "target": {"variant": "graph-fused tlio all", "x_required": TARGET_X,
                   "met_wall": target.get("x_real_time_wall", 0.0) >= TARGET_X, "met_cpu": target.get("x_real_time_cpu", 0.0) >= TARGET_X},
        "runs": runs,
    }
    write_text_atomic(a.out, json.dumps(record, indent=2) + "\n")
    print(f"target graph-fused TLIO +All: {target.get('x_real_time_cpu', 0):.1f}x (CPU), required {TARGET_X:g}x -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
