"""Injected sensor faults with and without the graph's protections -> results/robustness.{md,json}.

Two parts, both on fresh simulated ``mixed`` recordings (seeds never tuned on):

1. **False alarms**: the fault detectors (two-IMU bias-jump test, baro step test, baro drift test
   against the pedestrian model's quiet windows, magnetometer field gate) on ``--fa-seeds`` fault-free recordings of ``--fa-duration`` s, and the same
   recordings with each detectable fault injected at the middle: what fires where.
2. **Estimates**: for each fault (``mario_fg.sim.faults``, at the middle of the recording), the
   classical graph (+all, ``CLASSICAL``) and graph-fused TLIO (+all) through
   ``mario_fg.pipeline.estimate`` (benchmark protocol: start state from the truth, no alignment)
   on the clean recording (the method's defaults), and on the faulty one three times: with the
   protection aimed at the fault off (``GraphConfig.without_protection(name)``, the rest on), with
   the method's defaults (what a user gets), and with every protection on.

    python scripts/robustness.py --seeds 9402 9403 --duration 300 --fa-seeds 9411 9412 9413 9414 --fa-duration 300 --jobs 2

(about 45 min on 2 cores; `--resume` keeps the runs of an earlier OUT.json)
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import numpy as np
from _common import provenance, score, single_thread

import factors
from mario_fg.atomic import write_report
from mario_fg.graph import gating
from mario_fg.graph.builder import _keyframe_pressure, baro_without_drift, keyframe_times
from mario_fg.graph.config import CLASSICAL, PROTECTIONS, GraphConfig
from mario_fg.graph.pedestrian import pedestrian_windows
from mario_fg.nets.registry import base_model
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.preprocess.time_offset import estimate_time_offset, shifted
from mario_fg.sim import simulate_recording
from mario_fg.sim.config import SimConfig
from mario_fg.sim.faults import Dropout, ImuBiasJump, MagDisturbance, PressureStep, TimeOffset, WeatherFront, fault_to_dict

SCENARIO = "mixed"


def faults_at(t: float) -> dict:
    """Fault name -> (fault at time ``t`` s, the protection (``graph.config.PROTECTIONS``) aimed at it)."""
    return {
        "mag-steel": (MagDisturbance(t_start_s=t, duration_s=8.0, field_w_ut=(40.0, -30.0, 20.0)), "mag"),
        "weather-front": (WeatherFront(t_start_s=10.0, duration_s=180.0, delta_pa=-300.0), "baro_drift"),
        "pressure-step": (PressureStep(t_s=t, step_pa=12.0), "baro_step"),
        "imu-bias-jump": (ImuBiasJump(stream="imu", t_s=t, accel_mps2=(0.3, 0.0, 0.0), gyro_rads=(0.0, 0.02, 0.0)), "bias_jump"),
        "imu2 gyro jump": (ImuBiasJump(stream="imu2", t_s=t, accel_mps2=(0.0, 0.0, 0.0), gyro_rads=(0.0, 0.0, 0.02)), "bias_jump"),
        "dropout imu": (Dropout(stream="imu", t_s=t, duration_s=2.0), "gaps"),
        "time-offset imu2": (TimeOffset(stream="imu2", offset_s=0.03), "clock"),
    }


DETECTABLE = ("mag-steel", "weather-front", "pressure-step", "imu-bias-jump", "imu2 gyro jump")
METHODS = ("classical", "graph-fused")
METRICS = ("ate", "ate_v", "heading_rmse_deg", "rot_rmse_deg")


PROTECTIONS_ON = {
    "mag_robust": "cauchy", "mag_max_norm_dev_frac": 0.5, "mag_gate_field": True, "baro_step_test": True, "baro_drift_test": True,
    "bias_jump_test": True, "bridge_gaps": True, "align_imu2_clock": True,
}
"""Every protection on (whatever the defaults are), so that the table compares on with off."""


def config_for(method: str, fault: str, label: str, duration: float) -> GraphConfig:
    """``default``: the method's defaults; ``on``: every protection on; ``off``: the fault's protection off (all of them for ``clean``)."""
    default = CLASSICAL if method == "classical" else GraphConfig()
    if label == "default":
        return default
    on = replace(default, **PROTECTIONS_ON)
    if label == "on":
        return on
    return on.without_protection() if fault == "clean" else on.without_protection(faults_at(duration / 2)[fault][1])


def recording(seed: int, duration: float, fault: str):
    faults = [] if fault == "clean" else [faults_at(duration / 2)[fault][0]]
    return simulate_recording(SimConfig(duration=duration, seed=seed, scenario=SCENARIO, faults=faults))


def detect(job: tuple[int, float, str]) -> dict:
    """The detectors alone on one recording: (seed, duration, fault) -> flagged times (s) and counts."""
    seed, duration, fault = job
    rec = recording(seed, duration, fault)
    c = GraphConfig()
    kf = keyframe_times(rec, c.keyframe_hz)
    imu2 = shifted(rec.imu2, estimate_time_offset(rec.imu, rec.imu2, c.imu2_max_offset_s))
    jumps = gating.bias_jump_intervals(rec.imu, imu2, kf, c.bias_jump_k_sigma, c.bias_jump_min_gyro_rads, c.bias_jump_min_accel_mps2)
    alt = factors.isa_altitude_from_pressure(_keyframe_pressure(rec.baro, kf, c.keyframe_hz)[0])
    steps = gating.baro_step_intervals(kf, alt, rec.imu, c.baro_step_k_sigma, c.baro_step_min_m)
    drift = baro_without_drift(rec.baro, kf, pedestrian_windows(rec.imu, kf, c), c)[2]
    gate = gating.mag_field_gate(rec.mag.field, rec.mag.T_B_S[:3, :3], gating.up_in_body(rec.imu, rec.mag.t), c.mag_gate_norm_tol_frac, c.mag_gate_dip_tol_deg)
    t_int = kf[:-1]
    return {
        "seed": seed, "duration_s": duration, "fault": fault,
        "gyro_jump_s": t_int[jumps.gyro].round(1).tolist(), "accel_jump_s": t_int[jumps.accel].round(1).tolist(),
        "baro_step_s": t_int[steps].round(1).tolist(),
        "baro_drift_span_s": _span(kf, drift),
        "mag_rejected": int((~gate.keep).sum()), "mag_samples": int(len(gate.keep)),
        "mag_rejected_in_fault": int((~gate.keep[(rec.mag.t >= duration / 2) & (rec.mag.t < duration / 2 + 8.0)]).sum()) if fault == "mag-steel" else None,
        "peak_gyro_rads": jumps.peak_gyro_rads, "peak_accel_mps2": jumps.peak_accel_mps2,
    }


def _span(kf: np.ndarray, flags: np.ndarray) -> list[float]:
    """[first, last] time (s) of the flagged keyframe intervals, [] if none."""
    return [round(float(kf[:-1][flags].min()), 1), round(float(kf[1:][flags].max()), 1)] if flags.any() else []


def run_one(job: tuple[int, float, str, str, str]) -> dict:
    """One estimate: (seed, duration, fault name or 'clean', config label, method) -> metrics and detections."""
    seed, duration, fault, label, method = job
    rec = recording(seed, duration, fault)
    config = config_for(method, fault, label, duration)
    t0 = time.perf_counter()
    est = estimate(rec, EstimatorSpec(method=method, sensors="all", backbone="tlio", graph=config, init_from_truth=True))
    wall = time.perf_counter() - t0
    m = score(est.trajectory, rec)
    return {"seed": seed, "fault": fault, "config": label, "method": method, "wall_s": wall, "detections": est.detections,
            "solver": getattr(est.solution, "solver", {}), **{k: float(m[k]) for k in METRICS}}


def _mean(rows: list[dict], fault: str, label: str, method: str, key: str) -> float:
    vals = [r[key] for r in rows if r["fault"] == fault and r["config"] == label and r["method"] == method]
    return float(np.mean(vals)) if vals else float("nan")


def _fired(rows: list[dict], fault: str, method: str) -> str:
    found: dict[str, list[int]] = {}
    for r in rows:
        if r["fault"] == fault and r["config"] == "default" and r["method"] == method:
            for k, v in r["detections"].items():
                if k.startswith(("imu_gyro", "imu_accel", "baro_step", "baro_drift", "mag_rejected", "imu_gap")):
                    found.setdefault(k, []).append(v)
    return ", ".join(f"{k} {'/'.join(map(str, v))}" for k, v in found.items() if any(v)) or "none"


def table(rows: list[dict], method: str, duration: float) -> list[str]:
    """One row per fault: clean, off, default and all-on columns for ATE, ATE-V and heading, and default ATE / clean ATE."""
    head = "| fault (protection) | " + " | ".join(f"{n} clean | {n} off | {n} default | {n} all on" for n in ("ATE m", "ATE-V m", "heading °"))
    lines = [head + " | default / clean ATE | fired (default) |", "|" + "---|" * 15]
    for fault in ("clean", *faults_at(duration / 2)):
        name = "clean (all off)" if fault == "clean" else f"{fault} ({faults_at(duration / 2)[fault][1]})"
        cells = []
        for key in METRICS[:3]:
            clean = _mean(rows, "clean", "default", method, key)
            off = _mean(rows, fault, "off", method, key)
            default = clean if fault == "clean" else _mean(rows, fault, "default", method, key)
            on = clean if fault == "clean" else _mean(rows, fault, "on", method, key)
            cells += [f"{clean:.2f}", f"{off:.2f}", f"**{default:.2f}**" if default < off else f"{default:.2f}", f"{on:.2f}"]
        ratio = _mean(rows, fault, "default", method, "ate") / _mean(rows, "clean", "default", method, "ate")
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {ratio:.2f} | {_fired(rows, fault, method)} |")
    return lines


def fa_table(det: list[dict]) -> list[str]:
    lines = ["| recording | gyro jump at (s) | accel jump at (s) | baro step at (s) | baro drift span (s) | mag rejected | peak gyro / accel jump statistic |",
             "|---|---|---|---|---|---|---|"]
    for d in sorted(det, key=lambda d: (d["fault"] != "clean", d["fault"], d["seed"])):
        fmt = lambda v: ", ".join(f"{x:g}" for x in v) or "none"  # noqa: E731
        mag = f"{d['mag_rejected']} / {d['mag_samples']}" + (f" ({d['mag_rejected_in_fault']} in the 8 s fault)" if d["mag_rejected_in_fault"] is not None else "")
        drift = "-".join(f"{x:g}" for x in d["baro_drift_span_s"]) or "none"
        lines.append(f"| {d['fault']} seed {d['seed']} | {fmt(d['gyro_jump_s'])} | {fmt(d['accel_jump_s'])} | {fmt(d['baro_step_s'])} | {drift} | {mag} | "
                     f"{d['peak_gyro_rads']:.4f} rad/s / {d['peak_accel_mps2']:.3f} m/s² |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[9402, 9403])
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--fa-seeds", type=int, nargs="+", default=[9411, 9412, 9413, 9414])
    parser.add_argument("--fa-duration", type=float, default=300.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--out", default="results/robustness")
    parser.add_argument("--resume", action="store_true", help="keep the runs of OUT.json made with the same durations and seeds; run the rest")
    a = parser.parse_args()
    det_jobs = [(s, a.fa_duration, f) for s in a.fa_seeds for f in ("clean",)] + [(a.fa_seeds[0], a.fa_duration, f) for f in DETECTABLE]
    faults = list(faults_at(a.duration / 2))
    runs = [("clean", "default"), ("clean", "off")] + [(f, c) for f in faults for c in ("off", "default", "on")]
    jobs = [(s, a.duration, f, c, m) for s in a.seeds for f, c in runs for m in a.methods]
    t0 = time.perf_counter()
    det, rows = previous(a) if a.resume else ([], [])
    det_jobs = [j for j in det_jobs if not any((d["seed"], d["duration_s"], d["fault"]) == j for d in det)]
    jobs = [j for j in jobs if not any((r["seed"], a.duration, r["fault"], r["config"], r["method"]) == j for r in rows)]
    n_jobs = len(jobs) + len(rows)
    with Pool(a.jobs, initializer=single_thread) as pool:
        for d in pool.imap_unordered(detect, det_jobs):
            det.append(d)
            print(f"detect {d['fault']:>16} seed {d['seed']}: gyro {d['gyro_jump_s']} accel {d['accel_jump_s']} baro {d['baro_step_s']} "
                  f"drift {d['baro_drift_span_s']} mag {d['mag_rejected']}", flush=True)
        for r in pool.imap_unordered(run_one, jobs):
            rows.append(r)
            print(f"{r['seed']} {r['fault']:>16} {r['config']:>3} {r['method']:>11} ATE {r['ate']:8.2f} ATE-V {r['ate_v']:6.2f} "
                  f"heading {r['heading_rmse_deg']:6.2f} ({r['wall_s']:.0f} s, LM {r['solver']})", flush=True)
            report(a, det, rows, n_jobs, time.perf_counter() - t0)
    report(a, det, rows, n_jobs, time.perf_counter() - t0)
    print(f"wrote {a.out}.md/.json in {time.perf_counter() - t0:.0f} s")


def previous(a: argparse.Namespace) -> tuple[list[dict], list[dict]]:
    """The detector results and runs of an earlier ``OUT.json`` with the same durations and seeds (``--resume``)."""
    path = Path(f"{a.out}.json")
    if not path.exists():
        return [], []
    old = json.loads(path.read_text())
    det = [d for d in old.get("detectors", []) if d["duration_s"] == a.fa_duration and d["seed"] in a.fa_seeds]
    rows = [r for r in old.get("runs", []) if old.get("duration_s") == a.duration and r["seed"] in a.seeds]
    return det, rows


def report(a: argparse.Namespace, det: list[dict], rows: list[dict], n_jobs: int, total: float) -> None:
    """Write the JSON and Markdown reports of the runs done so far (rewritten after every run)."""
    data = (f"simulated '{SCENARIO}' recordings (mario_fg.sim defaults): estimates on {a.duration:g} s, seeds {a.seeds}, faults at "
            f"{a.duration / 2:g} s; detectors on {a.fa_duration:g} s, seeds {a.fa_seeds}; shipped weights ({base_model('tlio')})")
    done = "complete" if len(rows) == n_jobs else f"PARTIAL: {len(rows)} of {n_jobs} runs done; missing cells are nan"
    src = provenance(data=data)
    payload = {
        "_source": src,
        "status": done,
        "duration_s": a.duration,
        "total_wall_s": total,
        "faults": {n: {"fault": fault_to_dict(f), "protection": p, "off": {k: str(v) for k, v in PROTECTIONS[p].items()}}
                   for n, (f, p) in faults_at(a.duration / 2).items()},
        "detectors": det,
        "runs": sorted(rows, key=lambda r: (r["fault"], r["config"], r["method"], r["seed"])),
    }
    lines = [
        "# Sensor faults: false alarms, detections, and estimates with and without the protections",
        "",
        f"Generated by `{src['command']}` ({total / 60:.1f} min wall, {done}), commit {src['commit']}. Data: {data}.",
        "",
        "## Detectors on fault-free and faulty recordings",
        "",
        "Fault-free rows are false alarms (the magnetometer gate also rejects the simulator's own indoor disturbances,",
        "which are real field disturbances). Faulty rows: the same first seed with one fault at the middle.",
        "",
        *fa_table(det),
        "",
        "## Estimates (benchmark protocol: start from the truth, no alignment)",
        "",
        "Columns: **clean** = clean recording, the method's defaults; **off** = faulty, the protection named in brackets",
        "off, the others on (the *clean* row: all protections off on the clean recording); **default** = faulty, the",
        "method's defaults (what `mario-fg estimate` does); **all on** = faulty, every protection on (also those off by",
        "default). Defaults (`GraphConfig`) are stated in docs/robustness.md. The target of issue 16 is default / clean",
        "ATE <= 1.2. Means over seeds; bold where *default* beats *off*. `fired`: detections of the *default* run.",
        "",
        "### Classical graph (+all: second IMU, barometer, magnetometer, pedestrian model)",
        "",
        *table(rows, "classical", a.duration),
        "",
        "### Graph-fused TLIO (+all)",
        "",
        *table(rows, "graph-fused", a.duration),
        "",
        "See `docs/robustness.md` for what each protection does and the reading of these numbers.",
    ]
    write_report(a.out, payload, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
