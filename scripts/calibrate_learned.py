"""Calibrate the learned factors and PoseNet gait cues on the benchmark protocol's validation split.

    python scripts/calibrate_learned.py [--recordings 2] [--select 2] [--backbones tlio airio ronin eqnio] [--models ...] [--no-gait | --gait-only] [--posenet NAME]

Data: the shipped models' data (``mario_fg.train.config.SHIPPED_DATA``: the benchmark protocol,
``mario_fg.sim.benchmark.PROTOCOL``); validation subjects only (never the test split): every second
validation recording for the fit (``--recordings``), the other ones for the overlap selection
(``--select``). Network inputs on the attitude the pipeline gives the model's own sensor set
(``mario_fg.pipeline.attitude_source``: gyro + accelerometer ``imu``), keyframes at 10 Hz.

Per shipped backbone model (``list_models()``): the measurement at every keyframe
(``mario_fg.graph.learned.learned_measurements``) against ground truth; NEES per measurement
(vs its dimension 3) and 1/2/3-sigma coverage (chi-square ellipsoids) with the raw network
covariance ("before"), the fitted NEES scale and NEES/coverage with the scaled covariance
("after"). Overlap handling: the integrated autocorrelation time tau of the whitened errors of
consecutive keyframes, summed over the lags of one input window (``window``) or up to
``MAX_LAG_S`` (``full``), or none; per backbone, among the candidates within 5 % of the lowest mean graph-fused
Base ATE (``mario_fg.pipeline.estimate``, benchmark protocol start) on the selection recordings, the
one with the longest correlation time is kept for all the backbone's models (``pick_overlap``).
Gait cues (``mario_fg.graph.gait``, PoseNet on the ``imu`` attitude, that of +Pose): the largest
stillness threshold whose detections are at least ``MIN_PRECISION`` truly still (head speed below
``STILL_SPEED`` over the window), the zero-velocity sigma (RMS true velocity where detected),
per-axis gain and sigma of the stance-kinematics velocity (least squares, gain clipped to
[0, 1.5]); the velocity cue is kept only with skill (1 - residual / truth variance) >= ``MIN_SKILL``.
Entries of models not calibrated by this run (``--backbones``, ``--models``; the gait entry with ``--no-gait``) are kept
from the existing file. Writes mario_fg/weights/calibration.json and results/learned_calibration.md
(+ .json). Held-out comparisons of the calibrated graphs: ``mario-fg ablate``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from mario_fg.atomic import write_report, write_text_atomic
from mario_fg.data.h5format import load_recording
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.geometry import heading, rot_z
from mario_fg.graph.builder import keyframe_times
from mario_fg.graph.gait import CALIBRATION_NAME, GaitConfig, posenet_cues, window_max
from mario_fg.graph.learned import (
    CALIBRATION_FILE,
    MEASUREMENT_KIND,
    WINDOW,
    Calibration,
    coverage,
    fit_calibration,
    keyframe_samples,
    learned_measurements,
    model_arch,
    nees,
)
from mario_fg.nets.features import RATE_HZ
from mario_fg.nets.registry import base_model, list_models
from mario_fg.pipeline import EstimatorSpec, attitude_source, estimate
from mario_fg.train.config import SHIPPED_DATA as DATA
from mario_fg.train.dataset import benchmark_root, cached_streams, split_files

KEYFRAME_HZ = 10.0
STILL_SPEED = 0.2
"""True stillness: head speed below this (m/s) over the whole still window (standing sway passes)."""
MIN_SKILL = 0.1
MIN_PRECISION = 0.98
"""A false stillness (zero velocity while walking) costs far more than a missed one."""
MAX_LAG_S = 5.0
OVERLAP_ATE_TIE = 0.05
"""Overlap candidates whose mean selection ATE is within this fraction of the best count as tied."""


def model_attitude(name: str) -> str:
    """The pipeline's attitude source (``pipeline.attitude_source``) for the model's own sensor set."""
    arch, sensors, _ = model_arch(name)
    return attitude_source(EstimatorSpec("network", sensors, arch))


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


def choose_overlap(models: dict, files: list[Path]) -> dict[str, dict]:
    """Per backbone: mean graph-fused Base ATE (m) with each overlap candidate of its base model on the
    selection recordings ``files``; the best candidate is used for all of the backbone's models."""
    recs = [load_recording(f) for f in files]
    gts = [ground_truth_trajectory(r.ground_truth) for r in recs]
    choice = {}
    with tempfile.TemporaryDirectory() as tmp:
        for backbone in sorted({model_arch(n)[0] for n in models}):
            entry = models[base_model(backbone)]
            ates = {}
            for label, tau in entry["overlap_candidates_s"].items():
                path = Path(tmp) / f"{backbone}-{label}.json"
                path.write_text(json.dumps({"models": {base_model(backbone): {"nees_scale": entry["nees_scale"], "correlation_s": tau}}}))
                spec = EstimatorSpec("graph-fused", "base", backbone, keyframe_hz=KEYFRAME_HZ, init_from_truth=True, calibration=str(path))
                per = [float(evaluate_trajectories(estimate(r, spec).trajectory, gt).metrics["ate"]) for r, gt in zip(recs, gts)]
                ates[label] = float(np.mean(per))
                print(backbone, label, [round(a, 2) for a in per], flush=True)
            choice[backbone] = {"ate": ates, "chosen": pick_overlap(ates, entry["overlap_candidates_s"])}
    return choice


def pick_overlap(ates: dict[str, float], taus: dict[str, float]) -> str:
    """Among the candidates within ``OVERLAP_ATE_TIE`` of the lowest ATE, the one with the longest
    correlation time (the most conservative noise; ties: the first listed). Two selection recordings
    cannot tell candidates apart by a few per cent: RoNIN Base gave none / window / full 7.44 / 7.72 /
    7.47 m, and plain argmin would treat overlapping windows as independent on a 0.4 % difference."""
    best = min(ates.values())
    close = [k for k in ates if ates[k] <= (1.0 + OVERLAP_ATE_TIE) * best]
    return max(close, key=lambda k: (taus[k], -list(ates).index(k)))


def calibrate_gait(recs: list[tuple], posenet: str = GaitConfig.posenet) -> dict:
    """Stillness threshold, zero-velocity sigma and the stance-kinematics velocity's gain / sigma of the
    shipped PoseNet ``posenet`` (recorded in the entry, so that the graph runs the PoseNet it was fitted on)."""
    base = GaitConfig(posenet=posenet, still_speed_max=np.inf)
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
        "posenet": posenet,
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


def _report(cal: dict) -> str:
    models = {k: v for k, v in cal["models"].items() if k != CALIBRATION_NAME}
    gait = cal["models"][CALIBRATION_NAME]
    lines = [
        "# Learned-factor calibration and gait cues (benchmark protocol, validation split)",
        "",
        "Generated by `python scripts/calibrate_learned.py` (per entry: the command and the validation recordings it was",
        f"fitted on, in `weights/calibration.json`). Data: {cal['data']}. Test recordings are never used here.",
        "Network inputs on the attitude the pipeline gives the model's own sensor set (`imu`: gyro + accelerometer; `orient`:",
        "the magnetometer-aided smoother, for sets that read the magnetometer). NEES per measurement divided by its dimension 3",
        "(consistent: 1); coverage: fraction inside the 1/2/3-sigma chi-square(3) ellipsoids (consistent: 0.683 / 0.954 / 0.997).",
        "\"after\" uses the fitted NEES scale; the graph's variance scale also multiplies by the overlap factor",
        "max(1, tau x keyframe_hz), tau the integrated autocorrelation time of the whitened errors: `none` (tau = 0),",
        "`window` (autocorrelation summed over the lags within one input window) or `full` (up to "
        f"{MAX_LAG_S:g} s), chosen per backbone by graph ATE (below; within {100 * OVERLAP_ATE_TIE:g} % of the best, the longest tau).",
        "",
        "| model | attitude | factor | n | rmse x/y/z | NEES/d before | 1/2/3-sigma before | NEES scale | tau window / full (s) | overlap | var. scale @10 Hz | NEES/d after | 1/2/3-sigma after |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in sorted(models.items()):
        b, a = r["before"], r["after"]
        cov = lambda s: "/".join(f"{s[k]:.2f}" for k in ("1sigma", "2sigma", "3sigma"))  # noqa: E731
        lines.append(
            f"| {name} | {r.get('attitude', '?')} | {r['kind']} | {r['measurements']} | {'/'.join(f'{x:.3f}' for x in r['rmse'])} | {b['nees_per_dim']:.2f} | {cov(b)} | "
            f"{r['nees_scale']:.2f} | {r['overlap_candidates_s']['window']:.2f} / {r['overlap_candidates_s']['full']:.2f} | {r['overlap']} | "
            f"{r['variance_scale_10hz']:.1f} | {a['nees_per_dim']:.2f} | {cov(a)} |"
        )
    lines += ["", "Overlap selection: mean graph-fused Base ATE (m; the Base network `<backbone>-base-ft`, base sensors, benchmark protocol start,",
              "whole recordings) on validation recordings disjoint from the fit:", "",
              "| backbone | recordings | none | window | full | chosen |", "|---|---|---|---|---|---|"]
    for backbone, sel in sorted(cal["overlap_selection"].items()):
        lines.append(f"| {backbone} | {', '.join(sel.get('recordings', []))} | " + " | ".join(f"{sel['ate'][k]:.2f}" for k in ("none", "window", "full")) + f" | {sel['chosen']} |")
    lines += [
        "",
        f"## PoseNet gait cues (entry `posenet-gait`, PoseNet `{gait.get('posenet', 'posenet')}`)",
        "",
        f"- Stillness: threshold {gait['still_speed_max']:.3f} m/s on the fastest predicted foot (relative to the head), the largest with "
        f"precision >= {MIN_PRECISION} against true stillness (head speed < {STILL_SPEED} m/s over the window; {gait['still_true_fraction']:.1%} of keyframes): "
        f"precision {gait['still_precision']:.3f}, recall {gait['still_recall']:.3f}, detected at {gait['still_detected_fraction']:.1%} of keyframes; "
        f"zero-velocity sigma {gait['zero_sigma']:.3f} m/s (Cauchy kernel). {'Used' if gait['still_speed_max'] > 0 else 'Not used (no threshold this precise)'}.",
        f"- Stance-kinematics velocity: gain {', '.join(f'{g:.2f}' for g in gait['gain'])}, sigma {', '.join(f'{s:.2f}' for s in gait['sigma'])} m/s "
        f"(x/y/z in H), tau {gait['correlation_s']:.2f} s, skill {gait['velocity_skill']:.3f} -> "
        f"{'used' if gait['velocity_cue'] else f'not used (skill < {MIN_SKILL})'}.",
    ]
    return "\n".join(lines) + "\n"


def keep_unchanged(old: dict, new: dict) -> dict:
    """``new``'s entries, each replaced by ``old``'s where only the command differs: a model whose
    figures a rerun reproduced keeps the record (and command) that made them, so that results made
    with it (``mario-fg ablate``'s cells, which compare the entries they read) stay current."""
    def figures(entry: dict | None) -> dict | None:
        return None if entry is None else {k: v for k, v in entry.items() if k != "command"}

    return {name: old[name] if figures(old.get(name)) == figures(entry) else entry for name, entry in new.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--recordings", type=int, default=2, help="validation recordings for the fit (every second one of the split)")
    ap.add_argument("--select", type=int, default=2, help="validation recordings for the overlap selection (the others)")
    ap.add_argument("--backbones", nargs="+", default=list(MEASUREMENT_KIND), choices=list(MEASUREMENT_KIND))
    ap.add_argument("--models", nargs="*", default=[], help="only these shipped models (each backbone's Base, nets.registry.base_model, among them); default: all of --backbones")
    ap.add_argument("--no-gait", action="store_true", help="keep the existing gait-cue entry")
    ap.add_argument("--gait-only", action="store_true", help="fit the gait-cue entry only (every model's entry kept)")
    ap.add_argument("--posenet", default=GaitConfig.posenet, help="the shipped PoseNet of the gait cues (default %(default)s)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    val = split_files(benchmark_root(DATA), "val")
    files, select = val[::2][: args.recordings], val[1::2][: args.select]
    command = ("python scripts/calibrate_learned.py " + " ".join(sys.argv[1:])).strip()
    fit = [load_recording(f) for f in files]
    ends = [keyframe_samples(keyframe_times(rec, KEYFRAME_HZ), rec) for rec in fit]
    recs: dict[str, list[tuple]] = {}

    def fit_recordings(source: str) -> list[tuple]:
        if source not in recs:
            recs[source] = [(cached_streams(f, source, DATA.resolved_cache()), e) for f, e in zip(files, ends)]
        return recs[source]

    if args.gait_only and args.no_gait:
        ap.error("--gait-only and --no-gait leave nothing to fit")
    names = [] if args.gait_only else [m for m in list_models() if model_arch(m)[0] in args.backbones and (not args.models or m in args.models)]
    missing = sorted({base_model(model_arch(m)[0]) for m in names} - set(names))
    if missing:
        ap.error(f"--models must include {', '.join(missing)} (the overlap is chosen on each backbone's base model)")
    models = {}
    for name in names:
        source = model_attitude(name)
        models[name] = {**calibrate_model(name, fit_recordings(source)), "attitude": source, "command": command, "recordings": [f.name for f in files]}
        print(name, models[name]["before"], models[name]["after"], flush=True)
    selection = choose_overlap(models, select)
    for backbone, sel in selection.items():
        sel["recordings"] = [f.name for f in select]
    for name, entry in models.items():
        chosen = selection[model_arch(name)[0]]["chosen"]
        entry["overlap"] = chosen
        entry["correlation_s"] = entry["overlap_candidates_s"][chosen]
        entry["variance_scale_10hz"] = Calibration(entry["nees_scale"], entry["correlation_s"]).variance_scale(KEYFRAME_HZ)
    old = json.loads(CALIBRATION_FILE.read_text()) if CALIBRATION_FILE.exists() else {}
    kept = {k: v for k, v in old.get("models", {}).items() if (k == CALIBRATION_NAME and args.no_gait) or (k != CALIBRATION_NAME and k not in models and k in list_models())}
    if not args.no_gait:
        kept[CALIBRATION_NAME] = {**calibrate_gait(fit_recordings("imu"), args.posenet), "attitude": "imu", "command": command, "recordings": [f.name for f in files]}
        print("gait", kept[CALIBRATION_NAME], flush=True)
    data = f"the benchmark protocol (mario_fg.sim.benchmark.PROTOCOL), split val, keyframes {KEYFRAME_HZ:g} Hz"
    cal = {"data": data, "models": {**kept, **keep_unchanged(old.get("models", {}), models)}, "overlap_selection": {**old.get("overlap_selection", {}), **selection}}
    write_text_atomic(CALIBRATION_FILE, json.dumps(cal, indent=2) + "\n")
    out = Path(__file__).resolve().parent.parent / "results" / "learned_calibration"
    write_report(out, cal, _report(cal))
    print(f"wrote {CALIBRATION_FILE} and {out}.md", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
