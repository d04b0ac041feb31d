"""Injected sensor faults with and without the graph's protections -> results/robustness.{md,json}.

For each fault (``mario_fg.sim.faults``) on simulated ``walk`` recordings, the classical
graph (+all) and graph-fused TLIO (+all: IMU-only TLIO factors + the analytic factors + gait cues)
(``mario_fg.pipeline.estimate`` with a ``graph`` config) are run on the clean recording
(default config), on the faulty one with the protection aimed at the fault off
(``GraphConfig.without_protection(name)``) and on the faulty one with the defaults (all
protections on). Same seed, same sensor errors: only the fault differs.

    python scripts/robustness.py --seeds 1 --duration 60 --jobs 2    (about 7 min idle, 30 on a loaded 2-core machine per seed)
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from mario_fg.atomic import write_report
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph.builder import build_graph
from mario_fg.graph.config import PROTECTIONS, GraphConfig
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig
from mario_fg.sim.faults import Dropout, ImuBiasJump, MagDisturbance, PressureStep, TimeOffset, WeatherFront, fault_to_dict

PROTECTED = GraphConfig()
FAULTS = {
    "mag-steel": (MagDisturbance(t_start_s=20.0, duration_s=8.0, field_w_ut=(40.0, -30.0, 20.0)), "mag"),
    "weather-front": (WeatherFront(t_start_s=10.0, duration_s=180.0, delta_pa=-300.0), "baro_step"),
    "pressure-step": (PressureStep(t_s=30.0, step_pa=12.0), "baro_step"),
    "imu-bias-jump": (ImuBiasJump(stream="imu", t_s=30.0, accel_mps2=(0.3, 0.0, 0.0), gyro_rads=(0.0, 0.02, 0.0)), "bias_jump"),
    "dropout imu": (Dropout(stream="imu", t_s=30.0, duration_s=2.0), "gaps"),
    "time-offset imu2": (TimeOffset(stream="imu2", offset_s=0.03), "clock"),
}
"""Fault name -> (fault, the protection (``graph.config.PROTECTIONS``) aimed at it)."""
RUNS = [("clean", "on"), ("clean", "off")] + [(f, c) for f in FAULTS for c in ("off", "on")] + [("mag-steel", "kernel only")]
METHODS = ("classical", "graph-fused")
METRICS = ("ate", "ate_v", "rot_rmse_deg")


def config_for(fault: str, label: str) -> GraphConfig:
    """``on``: defaults; ``off``: the fault's protection off (all of them for ``clean``);
    ``kernel only``: the mag field gate off, the older Cauchy kernel and raw-norm gate kept."""
    if label == "on":
        return PROTECTED
    if label == "kernel only":
        return replace(PROTECTED, mag_gate_field=False)
    return PROTECTED.without_protection() if fault == "clean" else PROTECTED.without_protection(FAULTS[fault][1])


def _init_worker() -> None:
    """One thread per worker; the estimators' lazy imports done once, at start."""
    import torch

    import mario_fg.graph.gait  # noqa: F401
    import mario_fg.graph.learned  # noqa: F401

    torch.set_num_threads(1)


def run_one(job: tuple[int, float, str, str, str]) -> dict:
    """One estimate: (seed, duration, fault name or 'clean', config label, method) -> metrics and detections."""
    seed, duration, fault, label, method = job
    faults = [] if fault == "clean" else [FAULTS[fault][0]]
    rec = simulate_recording(SimConfig(duration=duration, seed=seed, faults=faults))
    config = config_for(fault, label)
    t0 = time.perf_counter()
    traj = estimate(rec, EstimatorSpec(method, "all", keyframe_hz=config.keyframe_hz, graph=config, init_from_truth=True)).trajectory
    wall = time.perf_counter() - t0
    detections = build_graph(rec, initial_state(rec), config).detections if method == "classical" and label == "on" else {}
    m = evaluate_trajectories(traj, ground_truth_trajectory(rec.ground_truth)).metrics
    return {"seed": seed, "fault": fault, "config": label, "method": method, "wall_s": wall, "detections": detections, **{k: float(m[k]) for k in METRICS}}


def _mean(rows: list[dict], fault: str, label: str, method: str, key: str) -> float:
    vals = [r[key] for r in rows if r["fault"] == fault and r["config"] == label and r["method"] == method]
    return float(np.mean(vals)) if vals else float("nan")


def _detections(rows: list[dict], fault: str) -> str:
    found: dict[str, list[int]] = {}
    for r in rows:
        if r["fault"] == fault and r["config"] == "on" and r["method"] == "classical":
            for k, v in r["detections"].items():
                found.setdefault(k, []).append(v)
    return ", ".join(f"{k} {'/'.join(map(str, v))}" for k, v in found.items() if any(v)) or "none"


def table(rows: list[dict], method: str) -> list[str]:
    head = "| fault | " + " | ".join(f"{n} clean | {n} off | {n} on" for n in ("ATE m", "ATE-V m", "rot °")) + " | fired (per seed) |"
    lines = [head, "|" + "---|" * 11]
    for fault in ("clean", *FAULTS):
        name = fault if fault == "clean" else f"{fault} ({FAULTS[fault][1]})"
        cells = []
        for key in METRICS:
            clean = _mean(rows, "clean", "on", method, key)
            off = _mean(rows, fault, "off", method, key)
            on = _mean(rows, fault, "on", method, key)
            cells += [f"{clean:.2f}", f"{off:.2f}", f"**{on:.2f}**" if on < off else f"{on:.2f}"]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {_detections(rows, fault)} |")
    cells = []
    for key in METRICS:
        cells += [f"{_mean(rows, 'clean', 'on', method, key):.2f}", f"{_mean(rows, 'mag-steel', 'off', method, key):.2f}", f"{_mean(rows, 'mag-steel', 'kernel only', method, key):.2f}"]
    lines.append("| mag-steel, Cauchy + raw-norm gate only (in *on*) | " + " | ".join(cells) + " | |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="results/robustness")
    a = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    jobs = [(s, a.duration, f, c, m) for s in a.seeds for f, c in RUNS for m in METHODS]
    t0 = time.perf_counter()
    rows: list[dict] = []
    with Pool(a.jobs, initializer=_init_worker) as pool:
        for r in pool.imap_unordered(run_one, jobs):
            rows.append(r)
            print(f"{r['seed']} {r['fault']:>18} {r['config']:>11} {r['method']:>11} ATE {r['ate']:8.2f} ATE-V {r['ate_v']:6.2f} rot {r['rot_rmse_deg']:6.2f} ({r['wall_s']:.0f} s)", flush=True)
            report(a, rows, len(jobs), time.perf_counter() - t0)
    print(f"wrote {a.out}.md/.json in {time.perf_counter() - t0:.0f} s")


def report(a: argparse.Namespace, rows: list[dict], n_jobs: int, total: float) -> None:
    """Write the JSON and Markdown reports of the runs done so far (rewritten after every run)."""
    command = f"python scripts/robustness.py --seeds {' '.join(map(str, a.seeds))} --duration {a.duration:g} --jobs {a.jobs}"
    data = f"simulated 'walk' recordings (mario_fg.sim defaults), {a.duration:g} s, seeds {a.seeds}; shipped weights (tlio-base)"
    done = "complete" if len(rows) == n_jobs else f"PARTIAL: {len(rows)} of {n_jobs} runs done; missing cells are nan"
    payload = {
        "command": command,
        "data": data,
        "status": done,
        "total_wall_s": total,
        "faults": {name: {"fault": fault_to_dict(f), "protection": p, "off": {k: str(v) for k, v in PROTECTIONS[p].items()}} for name, (f, p) in FAULTS.items()},
        "runs": sorted(rows, key=lambda r: (r["fault"], r["config"], r["method"], r["seed"])),
    }
    lines = [
        "# Sensor faults with and without the estimator's protections",
        "",
        f"Generated by `{command}` ({total / 60:.1f} min wall, {done}). Data: {data}.",
        "Each fault is injected into the same simulated recording (same seed and sensor errors) by",
        "`SimConfig.faults`; parameters in the JSON. Columns: **clean** = clean recording, default",
        "config; **off** = faulty, defaults with the protection named in brackets off",
        "(`GraphConfig.without_protection(name)`; the *clean* row: all protections off on the clean",
        "recording); **on** = faulty, defaults. Means over seeds, no trajectory alignment; bold where",
        "*on* beats *off*.",
        "`fired`: what the protections flagged on the faulty recording (classical run, per seed).",
        "",
        "## Classical graph (+all: second IMU, barometer, magnetometer)",
        "",
        *table(rows, "classical"),
        "",
        "## Graph-fused TLIO (+all)",
        "",
        *table(rows, "graph-fused"),
        "",
        "See `docs/robustness.md` for what each protection does and the reading of these numbers.",
    ]
    write_report(a.out, payload, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
