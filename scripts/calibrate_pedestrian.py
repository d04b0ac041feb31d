"""Fit the pedestrian model's step length, stair tread and sigmas, and check its walking direction and stillness -> results/pedestrian_calibration.{md,json}.

On the benchmark protocol's ``train`` split (never used for testing; ``--split val`` checks a
fit on other people), every non-overlapping 1 s window of ``graph.pedestrian`` (primary IMU +
barometer, as the classical ``+baro`` / ``+all`` graphs see it) is compared with the true
horizontal displacement in the heading frame of its first keyframe.

    python scripts/calibrate_pedestrian.py --split train
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
from _common import provenance

from mario_fg.atomic import write_report
from mario_fg.data.h5format import load_recording
from mario_fg.geometry import heading, rot_z, rotation_from_wxyz
from mario_fg.graph import pedestrian as P
from mario_fg.graph.builder import keyframe_times
from mario_fg.graph.config import CLASSICAL
from mario_fg.train.dataset import DataConfig, benchmark_root, split_files

FIELDS = ("steps", "frequency", "still", "stairs", "direction", "forward_m")
FALSE_STEP_M = 0.15
"""A window with steps whose true horizontal motion is below this (m) counts as a phantom step."""


def windows(path, configs) -> list[dict[str, np.ndarray]]:
    """Per config of ``configs``: the pedestrian windows of one recording (loaded once) and their true
    displacements ``d`` (K,3) in H_i (m)."""
    rec = load_recording(path)
    return [_windows(rec, path.stem, config) for config in configs]


def _windows(rec, name: str, config) -> dict[str, np.ndarray]:
    kf = keyframe_times(rec, config.keyframe_hz)
    win = P.pedestrian_windows(rec.imu, kf, config, rec.baro)
    gt = rec.ground_truth
    i = np.array([a for a, _ in win.pairs])
    j = np.array([b for _, b in win.pairs])
    p = lambda t: np.column_stack([np.interp(t, gt.t, gt.p[:, k]) for k in range(3)])  # noqa: E731
    R_i = rotation_from_wxyz(gt.q[np.clip(np.searchsorted(gt.t, kf[i]), 0, len(gt.t) - 1)]).as_matrix()
    d = np.einsum("kji,kj->ki", rot_z(heading(R_i)), p(kf[j]) - p(kf[i]))
    return {**{k: getattr(win, k) for k in FIELDS}, "d": d, "rec": np.full(len(i), name)}


def false_steps(W: dict[str, np.ndarray]) -> dict:
    """Phantom and missed steps of the windows ``W`` (steps, true displacement d, model distance forward_m)."""
    dist = np.linalg.norm(W["d"][:, :2], axis=1)
    false, walking = (W["steps"] > 0) & (dist < FALSE_STEP_M), dist > 0.5
    return {"false_step_windows": int(false.sum()), "false_step_model_m": float(W["forward_m"][false].sum()),
            "walking_windows": int(walking.sum()), "walking_windows_without_steps": int((walking & (W["steps"] == 0)).sum()),
            "walking_model_m": float(W["forward_m"][walking].sum()), "walking_true_m": float(dist[walking].sum())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="train", choices=("train", "val"))
    parser.add_argument("--limit", type=int, default=0, help="first N recordings of the split (0: all)")
    parser.add_argument("--check", action="store_true", help="score GraphConfig's step length and tread instead of fitting them")
    parser.add_argument("--out", default="results/pedestrian_calibration")
    a = parser.parse_args()
    root = benchmark_root(DataConfig(root="protocol"))
    files = split_files(root, a.split)[: a.limit or None]
    parts, unfiltered = zip(*(windows(f, (CLASSICAL, replace(CLASSICAL, ped_min_run_steps=1))) for f in files))
    W = {k: np.concatenate([w[k] for w in parts]) for k in parts[0]}
    N, F, d = W["steps"], W["frequency"], W["d"]
    dist = np.linalg.norm(d[:, :2], axis=1)
    walk = N >= CLASSICAL.ped_min_steps
    level, stair = walk & (W["stairs"] == 0.0), walk & (W["stairs"] >= 1.0)
    if a.check:
        coef, tread = CLASSICAL.ped_step_length, CLASSICAL.ped_stair_tread_m
    else:
        coef = P.fit_step_length(N[level], F[level], dist[level])
        tread = float(dist[stair].sum() / N[stair].sum())
    fitted = replace(CLASSICAL, ped_step_length=coef, ped_stair_tread_m=tread)
    L = np.clip(P.step_length(F, coef), 0.0, fitted.ped_max_step_length_m)
    L = (1.0 - W["stairs"]) * L + W["stairs"] * tread
    pred = N * L
    c, s = np.cos(W["direction"]), np.sin(W["direction"])
    along, across = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    big = walk & (dist > 0.5)
    true_dir = np.arctan2(d[:, 1], d[:, 0])
    dir_err = np.angle(np.exp(1j * (W["direction"] - true_dir)))[big]
    per_rec = []
    for r in np.unique(W["rec"][walk]):
        sel = walk & (W["rec"] == r)
        if dist[sel].sum() < 50.0:
            continue
        per_rec.append(pred[sel].sum() / max(dist[sel].sum(), 1e-6))
    per_rec = np.array(per_rec)
    S = W["still"]
    fig = {
        "step_length_L0_alpha": coef,
        "stair_tread_m": tread,
        "windows": int(len(N)),
        "walking_windows": int(walk.sum()),
        "level_walking_windows": int(level.sum()),
        "stair_windows": int(stair.sum()),
        "walking_distance_rel_error_median": float(np.median(np.abs(dist[walk] - pred[walk]) / np.maximum(dist[walk], 0.1))),
        "per_recording_distance_ratio_mean_std_min_max": [float(per_rec.mean()), float(per_rec.std()), float(per_rec.min()), float(per_rec.max())],
        "along_rel_rms": float(np.sqrt(np.mean(((along[big] - pred[big]) / dist[big]) ** 2))),
        "across_rel_rms": float(np.sqrt(np.mean((across[big] / dist[big]) ** 2))),
        "head_forward_across_rel_rms": float(np.sqrt(np.mean((d[big, 1] / dist[big]) ** 2))),
        "direction_error_rms_deg": float(np.degrees(np.sqrt(np.mean(dir_err**2)))),
        "head_forward_direction_error_rms_deg": float(np.degrees(np.sqrt(np.mean(np.angle(np.exp(1j * true_dir[big])) ** 2)))),
        "distance_weighted_cos_direction_error": float(np.sum(dist[big] * np.cos(dir_err)) / dist[big].sum()),
        "distance_weighted_cos_head_forward_error": float(np.sum(dist[big] * np.cos(true_dir[big])) / dist[big].sum()),
        "still_windows": int(S.sum()),
        "still_true_distance_p50_p98_max_m": [float(np.median(dist[S])), float(np.percentile(dist[S], 98)), float(dist[S].max())] if S.any() else None,
        "missed_motion_windows": int(((~walk) & (~S) & (dist > 0.3)).sum()),
        "steady_cadence_filter": {"on": false_steps(W), "off": false_steps({k: np.concatenate([w[k] for w in unfiltered]) for k in ("steps", "d", "forward_m")})},
    }
    mode = "scored with GraphConfig's step length and tread" if a.check else "fitted"
    data = f"benchmark protocol ({root.name}) '{a.split}' split, {len(files)} recordings (300 s each); primary IMU + barometer"
    payload = {"_source": provenance(data=data, seed="protocol"), **fig}
    pr = fig["per_recording_distance_ratio_mean_std_min_max"]
    lines = [
        "# Pedestrian model calibration (classical graph)",
        "",
        f"Generated by `{payload['_source']['command']}` (commit {payload['_source']['commit']}). Data: {data}; never used for testing; {mode}.",
        "",
        f"* step length L = L0 (f / {P.F_REF:g})^alpha, f the step frequency: "
        f"L0 = {coef[0]:.3f} m, alpha = {coef[1]:.3f} (`GraphConfig.ped_step_length`; "
        f"{fig['level_walking_windows']} level walking windows)",
        f"* stairs (barometer rise per step >= {CLASSICAL.ped_stair_rise_m[1]:g} m, {fig['stair_windows']} windows): "
        f"tread {tread:.3f} m per step (`ped_stair_tread_m`)",
        f"* walking windows (>= {CLASSICAL.ped_min_steps:g} step): {fig['walking_windows']} of {fig['windows']}; "
        f"distance error median {100 * fig['walking_distance_rel_error_median']:.0f} %; model / true distance per recording "
        f"{pr[0]:.3f} ± {pr[1]:.3f} (min {pr[2]:.3f}, max {pr[3]:.3f}; recordings with > 50 m of walking)",
        f"* per-window error relative to the true distance (windows > 0.5 m): along the walk RMS {fig['along_rel_rms']:.2f}, "
        f"across {fig['across_rel_rms']:.2f} (along the head's forward axis instead: across {fig['head_forward_across_rel_rms']:.2f}) "
        "(`ped_sigma_frac`, `ped_lateral_frac`)",
        f"* walking direction error RMS {fig['direction_error_rms_deg']:.1f} deg (head forward axis: "
        f"{fig['head_forward_direction_error_rms_deg']:.1f} deg); distance-weighted mean cos of the error "
        f"{fig['distance_weighted_cos_direction_error']:.3f} (head: {fig['distance_weighted_cos_head_forward_error']:.3f}: "
        "the fraction of the path the model keeps)",
        f"* still windows: {fig['still_windows']}; true distance median / 98th pct / max "
        + (" / ".join(f"{x:.3f}" for x in fig["still_true_distance_p50_p98_max_m"]) + " m" if S.any() else "none"),
        f"* windows without steps or stillness that moved > 0.3 m (no factor): {fig['missed_motion_windows']}",
        *(f"* steady-cadence step filter {k} (`ped_min_run_steps` {CLASSICAL.ped_min_run_steps if k == 'on' else 1}): windows with steps but "
          f"< {FALSE_STEP_M:g} m of true motion {v['false_step_windows']} (model distance {v['false_step_model_m']:.1f} m); walking windows "
          f"(> 0.5 m) without steps {v['walking_windows_without_steps']} of {v['walking_windows']}, model / true distance on them "
          f"{v['walking_model_m']:.0f} / {v['walking_true_m']:.0f} m" for k, v in fig["steady_cadence_filter"].items()),
    ]
    write_report(a.out, payload, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
