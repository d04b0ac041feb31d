"""Calibrate the learned factors and PoseNet gait cues on the simulated validation split.

    python scripts/calibrate_learned.py [--recordings 2] [--compare 2] [--compare-seconds 60]

Data: the shipped models' benchmark (``scripts/train_shipped.py`` DATA: 10 subjects x 2 x 150 s,
benchmark seed 0); every second validation recording (``--recordings`` of them, two subjects),
network inputs with the estimated attitude (mario_fg.orient), keyframes at 10 Hz.

Per shipped backbone model (``list_models()``): the measurement at every keyframe
(``mario_fg.graph.learned.learned_measurements``) against ground truth; NEES per measurement
(vs its dimension 3) and 1/2/3-sigma coverage (chi-square ellipsoids) with the raw network
covariance ("before"), the fitted NEES scale and NEES/coverage with the scaled covariance
("after"). Overlap handling: the integrated autocorrelation time tau of the whitened errors of
consecutive keyframes, summed over the lags of one input window (``window``) or up to
``MAX_LAG_S`` (``full``), or none; per backbone the candidate with the lowest graph-fused ATE of
its base model on one validation-subject recording (``VAL_SELECTION_RECORDING``) is kept.
Gait cues (``mario_fg.graph.gait``, PoseNet on the estimated attitude): the largest stillness
threshold whose detections are at least ``MIN_PRECISION`` truly still (head speed below
``STILL_SPEED`` over the window), the
zero-velocity sigma (RMS true velocity where detected), per-axis gain and sigma of the
stance-kinematics velocity (least squares, gain clipped to [0, 1.5]); the velocity cue is kept
only with skill (1 - residual / truth variance) >= ``MIN_SKILL``.
Writes mario_fg/weights/calibration.json, then (``--compare``) runs graph-fused per backbone
with base / pose / all on held-out test-subject recordings simulated for ``--compare-seconds``
and writes results/learned_calibration.md (+ .json).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_shipped import DATA

from mario_fg.atomic import write_report, write_text_atomic
from mario_fg.data.h5format import load_recording
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.eval import evaluate_trajectories
from mario_fg.geometry import heading, rot_z
from mario_fg.graph.builder import build_graph, keyframe_times
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.gait import CALIBRATION_NAME, GaitConfig, posenet_cues, window_max
from mario_fg.graph.learned import (
    CALIBRATION_FILE,
    MEASUREMENT_KIND,
    WINDOW,
    Calibration,
    add_measurements,
    coverage,
    fit_calibration,
    keyframe_samples,
    learned_measurements,
    model_arch,
    nees,
    network_streams,
)
from mario_fg.graph.smoother import solve_graph
from mario_fg.nets.features import RATE_HZ
from mario_fg.nets.registry import list_models
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sim import SimConfig, simulate_recording
from mario_fg.train.dataset import benchmark_root, cached_streams, split_files

KEYFRAME_HZ = 10.0
STILL_SPEED = 0.2
"""True stillness: head speed below this (m/s) over the whole still window (standing sway passes)."""
MIN_SKILL = 0.1
MIN_PRECISION = 0.98
"""A false stillness (zero velocity while walking) costs far more than a missed one."""
MAX_LAG_S = 5.0
VAL_SELECTION_RECORDING = ("mixed", 402, 4)
"""Validation subject 4 of the benchmark, a seed of its own, for choosing the overlap handling."""
COMPARE_RECORDINGS = [("mixed", 800, 8), ("walk", 901, 9), ("stairs", 801, 8)]
"""Held-out test subjects (8, 9 of the benchmark) and seeds, simulated at --compare-seconds."""


def _stats(n: np.ndarray) -> dict:
    return {"nees_per_dim": float(np.mean(n) / 3.0), **coverage(n, 3)}


def calibrate_model(name: str, recs: list[tuple]) -> dict:
    """Figures before/after and the overlap candidates of one backbone model."""
    errs, covs = [], []
    for st, ends in recs:
        m = learned_measurements(st, ends, name, KEYFRAME_HZ)
        errs.append(m.mean - m.truth)
        covs.append(m.cov)
    arch = model_arch(name)[0]
    window_lag = int(round(WINDOW[arch] / RATE_HZ * KEYFRAME_HZ))
    full = fit_calibration(errs, covs, KEYFRAME_HZ, int(MAX_LAG_S * KEYFRAME_HZ))
    n_raw = np.concatenate([nees(e, c) for e, c in zip(errs, covs)])
    return {
        "kind": MEASUREMENT_KIND[arch],
        "measurements": int(len(n_raw)),
        "rmse": [float(x) for x in np.sqrt(np.mean(np.concatenate(errs) ** 2, axis=0))],
        "nees_scale": full.nees_scale,
        "overlap_candidates_s": {
            "none": 0.0,
            "window": fit_calibration(errs, covs, KEYFRAME_HZ, window_lag).correlation_s,
            "full": full.correlation_s,
        },
        "before": _stats(n_raw),
        "after": _stats(n_raw / full.nees_scale),
    }


def choose_overlap(models: dict, seconds: float) -> dict[str, dict]:
    """Per backbone: graph-fused ATE of its base model with each overlap candidate on one
    validation-subject recording simulated for ``seconds``; the best candidate is used for all
    of the backbone's models."""
    scenario, seed, subject = VAL_SELECTION_RECORDING
    rec = simulate_recording(SimConfig(scenario=scenario, duration=seconds, seed=seed, subject_id=subject))
    gt = ground_truth_trajectory(rec.ground_truth)
    config = GraphConfig(keyframe_hz=KEYFRAME_HZ, sensors=SENSOR_SETS["base"])
    start = initial_state(rec)
    st = network_streams(rec, start)
    choice = {}
    for backbone in WINDOW:
        entry = models[f"{backbone}-base"]
        ates = {}
        for label, tau in entry["overlap_candidates_s"].items():
            cg = build_graph(rec, start, config)
            meas = learned_measurements(st, keyframe_samples(cg.kf_t, rec), f"{backbone}-base", KEYFRAME_HZ)
            add_measurements(cg, meas, Calibration(entry["nees_scale"], tau).variance_scale(KEYFRAME_HZ))
            ates[label] = float(evaluate_trajectories(solve_graph(rec, cg, start, config).trajectory, gt).metrics["ate"])
            print(backbone, label, ates[label], flush=True)
        choice[backbone] = {"ate": ates, "chosen": min(ates, key=ates.get)}
    return choice


def calibrate_gait(recs: list[tuple]) -> dict:
    """Stillness threshold, zero-velocity sigma and the stance-kinematics velocity's gain / sigma."""
    base = GaitConfig(still_speed_max=np.inf)
    fastest, still, v_hat, v = [], [], [], []
    for st, ends in recs:
        ends = ends[(ends >= 0) & (ends < len(st))]
        cues = posenet_cues(st, base)
        fastest.append(cues.fastest[ends])
        still.append(window_max(np.linalg.norm(st.v, axis=1), base.still_window_s)[ends] < STILL_SPEED)
        v_hat.append(cues.velocity_H[ends])
        v.append(np.einsum("kji,kj->ki", rot_z(heading(st.R_gt[ends])), st.v[ends]))
    f_all, s_all = np.concatenate(fastest), np.concatenate(still)
    precise = [float(t) for t in np.quantile(f_all, np.linspace(0.002, 0.5, 250)) if np.mean(s_all[f_all < t]) >= MIN_PRECISION]
    thr = max(precise, default=0.0)
    det = f_all < thr
    precision = float(np.mean(s_all[det])) if det.any() else float("nan")
    recall = float(np.mean(det[s_all])) if s_all.any() else float("nan")
    v_all, h_all = np.concatenate(v), np.concatenate(v_hat)
    zero_sigma = float(np.sqrt(np.mean(v_all[det] ** 2))) if det.any() else GaitConfig.zero_sigma
    gain = np.clip(np.sum(h_all[~det] * v_all[~det], axis=0) / np.maximum(np.sum(h_all[~det] ** 2, axis=0), 1e-12), 0.0, 1.5)
    resid = v_all[~det] - gain * h_all[~det]
    sigma = np.sqrt(np.mean(resid**2, axis=0))
    skill = float(1.0 - np.sum(resid**2) / np.sum(v_all[~det] ** 2))
    errs = [a - gain * b for a, b in zip(v, v_hat)]
    cal = fit_calibration(errs, [np.tile(np.diag(sigma**2), (len(e), 1, 1)) for e in errs], KEYFRAME_HZ, int(MAX_LAG_S * KEYFRAME_HZ))
    return {
        "still_speed_max": thr,
        "still_precision": precision,
        "still_recall": recall,
        "still_true_fraction": float(s_all.mean()),
        "still_detected_fraction": float(det.mean()),
        "zero_sigma": max(zero_sigma, 0.02),
        "gain": [float(g) for g in gain],
        "sigma": [float(x) for x in sigma * np.sqrt(cal.nees_scale)],
        "correlation_s": cal.correlation_s,
        "velocity_skill": skill,
        "velocity_cue": skill >= MIN_SKILL,
    }


def compare(seconds: float, n: int) -> list[dict]:
    """ATE of graph-fused per backbone with base / pose / all on held-out simulated recordings."""
    rows = []
    for scenario, seed, subject in COMPARE_RECORDINGS[:n]:
        rec = simulate_recording(SimConfig(scenario=scenario, duration=seconds, seed=seed, subject_id=subject))
        gt = ground_truth_trajectory(rec.ground_truth)
        for backbone in WINDOW:
            for sensors in ("base", "pose", "all"):
                t0 = time.perf_counter()
                traj = estimate(rec, EstimatorSpec("graph-fused", sensors, backbone, keyframe_hz=KEYFRAME_HZ, init_from_truth=True)).trajectory
                m = evaluate_trajectories(traj, gt).metrics
                rows.append({"recording": f"{scenario}-seed{seed}-subj{subject}", "backbone": backbone, "sensors": sensors,
                             "ate": float(m["ate"]), "seconds": time.perf_counter() - t0})
                print(rows[-1], flush=True)
    return rows


def _report(models: dict, gait: dict, selection: dict, rows: list[dict], meta: dict) -> str:
    lines = [
        "# Learned-factor calibration and gait cues (simulated validation / test)",
        "",
        f"Generated by `{meta['command']}`. Data: {meta['data']}; validation recordings: {', '.join(meta['recordings'])}.",
        "Network inputs use the estimated attitude (mario_fg.orient). NEES per measurement divided by its dimension 3",
        "(consistent: 1); coverage: fraction inside the 1/2/3-sigma chi-square(3) ellipsoids (consistent: 0.683 / 0.954 / 0.997).",
        "\"after\" uses the fitted NEES scale; the graph's variance scale also multiplies by the overlap factor",
        "max(1, tau x keyframe_hz), tau the integrated autocorrelation time of the whitened errors: `none` (tau = 0),",
        "`window` (autocorrelation summed over the lags within one input window) or `full` (up to "
        f"{MAX_LAG_S:g} s), chosen per backbone by graph ATE (below).",
        "",
        "| model | factor | n | rmse x/y/z | NEES/d before | 1/2/3-sigma before | NEES scale | tau window / full (s) | overlap | var. scale @10 Hz | NEES/d after | 1/2/3-sigma after |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in models.items():
        b, a = r["before"], r["after"]
        cov = lambda s: "/".join(f"{s[k]:.2f}" for k in ("1sigma", "2sigma", "3sigma"))  # noqa: E731
        lines.append(
            f"| {name} | {r['kind']} | {r['measurements']} | {'/'.join(f'{x:.3f}' for x in r['rmse'])} | {b['nees_per_dim']:.2f} | {cov(b)} | "
            f"{r['nees_scale']:.2f} | {r['overlap_candidates_s']['window']:.2f} / {r['overlap_candidates_s']['full']:.2f} | {r['overlap']} | "
            f"{r['variance_scale_10hz']:.1f} | {a['nees_per_dim']:.2f} | {cov(a)} |"
        )
    scenario, seed, subject = VAL_SELECTION_RECORDING
    lines += ["", f"Overlap selection: graph-fused (`<backbone>-base`, base sensors) ATE (m) on a {meta['compare_seconds']:.0f} s "
              f"`{scenario}` recording of validation subject {subject} (seed {seed}):", "",
              "| backbone | none | window | full | chosen |", "|---|---|---|---|---|"]
    for backbone, sel in selection.items():
        lines.append(f"| {backbone} | " + " | ".join(f"{sel['ate'][k]:.2f}" for k in ("none", "window", "full")) + f" | {sel['chosen']} |")
    lines += [
        "",
        "## PoseNet gait cues (entry `posenet-gait`)",
        "",
        f"- Stillness: threshold {gait['still_speed_max']:.3f} m/s on the fastest predicted foot (relative to the head), the largest with "
        f"precision >= {MIN_PRECISION} against true stillness (head speed < {STILL_SPEED} m/s over the window; {gait['still_true_fraction']:.1%} of keyframes): "
        f"precision {gait['still_precision']:.3f}, recall {gait['still_recall']:.3f}, detected at {gait['still_detected_fraction']:.1%} of keyframes; "
        f"zero-velocity sigma {gait['zero_sigma']:.3f} m/s (Cauchy kernel). {'Used' if gait['still_speed_max'] > 0 else 'Not used (no threshold this precise)'}.",
        f"- Stance-kinematics velocity: gain {', '.join(f'{g:.2f}' for g in gait['gain'])}, sigma {', '.join(f'{s:.2f}' for s in gait['sigma'])} m/s "
        f"(x/y/z in H), tau {gait['correlation_s']:.2f} s, skill {gait['velocity_skill']:.3f} -> "
        f"{'used' if gait['velocity_cue'] else f'not used (skill < {MIN_SKILL})'}.",
    ]
    if rows:
        lines += ["", "## graph-fused ATE (m) on held-out simulated recordings", "",
                  f"Test subjects, simulated by this script ({meta['compare_seconds']:.0f} s each); graph-fused = the `<backbone>-base` network's "
                  "factors + IMU preintegration; pose = + gait cues; all = + secondary IMU, barometer, magnetometer factors + gait cues.", "",
                  "| recording | backbone | base | pose | all |", "|---|---|---|---|---|"]
        keyed = {(r["recording"], r["backbone"], r["sensors"]): r["ate"] for r in rows}
        for rec_name in dict.fromkeys(r["recording"] for r in rows):
            for backbone in WINDOW:
                lines.append(f"| {rec_name} | {backbone} | " + " | ".join(f"{keyed[(rec_name, backbone, s)]:.2f}" for s in ("base", "pose", "all")) + " |")
        lines += ["", "| backbone | mean base | mean pose | mean all | all vs base |", "|---|---|---|---|---|"]
        for backbone in WINDOW:
            mean = {s: float(np.mean([r["ate"] for r in rows if r["backbone"] == backbone and r["sensors"] == s])) for s in ("base", "pose", "all")}
            lines.append(f"| {backbone} | {mean['base']:.2f} | {mean['pose']:.2f} | {mean['all']:.2f} | {100 * (mean['all'] / mean['base'] - 1):+.0f}% |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--recordings", type=int, default=2, help="validation recordings (every second one of the split)")
    ap.add_argument("--compare", type=int, default=2, help="held-out recordings for the ATE comparison (0: none)")
    ap.add_argument("--compare-seconds", type=float, default=60.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    files = split_files(benchmark_root(DATA), "val")[::2][: args.recordings]
    recs = []
    for f in files:
        st = cached_streams(f, "orient", DATA.resolved_cache())
        rec = load_recording(f)
        recs.append((st, keyframe_samples(keyframe_times(rec, KEYFRAME_HZ), rec)))
    names = [m for m in list_models() if model_arch(m)[0] in MEASUREMENT_KIND]
    models = {}
    for name in names:
        models[name] = calibrate_model(name, recs)
        print(name, models[name]["before"], models[name]["after"], flush=True)
    selection = choose_overlap(models, args.compare_seconds)
    for name, entry in models.items():
        chosen = selection[model_arch(name)[0]]["chosen"]
        entry["overlap"] = chosen
        entry["correlation_s"] = entry["overlap_candidates_s"][chosen]
        entry["variance_scale_10hz"] = Calibration(entry["nees_scale"], entry["correlation_s"]).variance_scale(KEYFRAME_HZ)
    gait = calibrate_gait(recs)
    print("gait", gait, flush=True)
    command = "python scripts/calibrate_learned.py " + " ".join(sys.argv[1:])
    data = (f"simulated benchmark sim_subjects={DATA.sim_subjects}, recordings_per_subject={DATA.sim_recordings_per_subject}, "
            f"duration={DATA.sim_duration:g} s, benchmark seed={DATA.sim_seed}, split val, keyframes {KEYFRAME_HZ:g} Hz")
    meta = {"command": command.strip(), "data": data, "recordings": [f.name for f in files], "seed": DATA.sim_seed,
            "compare_seconds": args.compare_seconds}
    entries = {**models, CALIBRATION_NAME: gait}
    write_text_atomic(CALIBRATION_FILE, json.dumps({**meta, "models": entries}, indent=2) + "\n")
    rows = compare(args.compare_seconds, args.compare) if args.compare else []
    out = Path(__file__).resolve().parent.parent / "results" / "learned_calibration"
    write_report(out, {**meta, "models": entries, "overlap_selection": selection, "compare": rows}, _report(models, gait, selection, rows, meta))
    print(f"wrote {CALIBRATION_FILE} and {out}.md", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
