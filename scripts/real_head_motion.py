"""Real head-motion benchmark: virtual sensors on the real MPS head trajectory with the real
online-calibration IMU biases, and every estimator that exists on it.

    python scripts/real_head_motion.py [--seeds 0 1 2] [--out results/real_head_motion]

Trajectory: ``aria/gen1_mps_sample/closed_loop_trajectory.csv`` (11.4 s, 7.7 m walk), read with
``mario_fg.data.mps``, moved to the CPF with the factory T_Device_CPF of ``mario_fg.sim.device``,
smoothed and splined by ``mario_fg.sim.virtual``. Sensors: the simulator's models (noise, scale,
misalignment, time offsets, mag/baro errors) with the random turn-on biases switched off and
replaced by the per-frame biases of ``online_calibration.jsonl`` of the same recording
(interpolated in time, raw sensor axes). Estimators: strapdown, the classical graph per sensor
set, and with the shipped networks (``mario_fg/weights``, trained on the simulated benchmark
only): each backbone alone (base, all) and in the three learned graphs (``all``); a variant
that raises :class:`InputError` (e.g. a backbone a graph does not accept) is listed as n/a.
Writes ``OUT.md`` and ``OUT.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from _common import command_line, single_thread

from mario_fg.atomic import write_report
from mario_fg.data.mps import ground_truth_from_mps, read_mps_trajectory, read_online_calibration
from mario_fg.data.recording import ImuStream, Recording
from mario_fg.data.resample import interp_columns
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.eval.metrics import aggregate, evaluate_trajectories
from mario_fg.geometry import rotation_from_wxyz
from mario_fg.paths import data_root
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sim.config import SimConfig
from mario_fg.sim.device import T_DEVICE_CPF
from mario_fg.sim.virtual import trajectory_from_poses, virtual_recording

MPS_SAMPLE = "aria/gen1_mps_sample"
BACKBONES = ("tlio", "eqnio", "airio", "ronin")
CLASSICAL: tuple[tuple[str, str, str], ...] = (
    ("strapdown", "base", ""),
    ("classical", "base", ""),
    ("classical", "sec-imu", ""),
    ("classical", "baro", ""),
    ("classical", "mag", ""),
    ("classical", "all", ""),
)
LEARNED: tuple[tuple[str, str, str], ...] = (
    *(("network", s, b) for b in BACKBONES for s in ("base", "all")),
    *((m, "all", b) for m in ("network-fused", "graph-fused", "hybrid") for b in BACKBONES),
    ("graph-fused", "baro", "tlio"),
)
"""(method, sensors, backbone) of the shipped networks: alone, and in the three learned graphs
(``all``; and graph-fused TLIO with ``baro``: the analytic factors without the magnetometer)."""
VARIANTS = CLASSICAL + LEARNED
CONTROLS: tuple[tuple[str, str, str], ...] = (("strapdown", "base", ""), ("classical", "base", ""), ("classical", "baro", ""))
"""Rerun without any turn-on bias: how much of the error the real biases cause."""
ROWS = [(v, False) for v in VARIANTS] + [(v, True) for v in CONTROLS]
"""Every (variant, is-control) run, in table order."""
TABLE_KEYS = ("ate", "ate_h", "ate_v", "rte_1s", "rte_5s", "drift_pct", "rot_rmse_deg")


def add_online_biases(imu: ImuStream, cal, t0_ns: int) -> dict:
    """Add the online-calibration biases of ``imu`` (interpolated on its times) to its samples in place."""
    t_cal = (cal.t_ns - t0_ns) * 1e-9
    b_g = interp_columns(imu.t, t_cal, cal.gyro_bias)
    b_a = interp_columns(imu.t, t_cal, cal.accel_bias)
    imu.gyro = imu.gyro + b_g
    imu.accel = imu.accel + b_a
    return {"gyro_bias_start": b_g[0].tolist(), "gyro_bias_end": b_g[-1].tolist(),
            "accel_bias_start": b_a[0].tolist(), "accel_bias_end": b_a[-1].tolist()}


def real_head_recording(folder: Path, seed: int, biases: bool = True) -> tuple[Recording, int]:
    """Virtual sensors on the MPS head trajectory with (or, as a control, without) the online-calibration
    biases; and t0 (device ns)."""
    traj = read_mps_trajectory(folder / "closed_loop_trajectory.csv")
    t0_ns = int(traj.t_ns[0])
    gt, _ = ground_truth_from_mps(traj, T_DEVICE_CPF, t0_ns)
    spline = trajectory_from_poses(gt.t, gt.p, rotation_from_wxyz(gt.q).as_matrix())
    cfg = SimConfig(seed=seed, duration=float(gt.t[-1]))
    cfg.imu = replace(cfg.imu, gyro_turn_on_bias_std=0.0, accel_turn_on_bias_std=0.0)
    cfg.imu2 = replace(cfg.imu2, gyro_turn_on_bias_std=0.0, accel_turn_on_bias_std=0.0)
    rec = virtual_recording(spline, cfg, source=str(folder / "closed_loop_trajectory.csv"))
    if biases:
        cal = read_online_calibration(folder / "online_calibration.jsonl")
        t_spline0_ns = t0_ns + int(round(spline.t0 * 1e9))
        rec.metadata["online_biases"] = {s.name: add_online_biases(s, cal[s.name], t_spline0_ns) for s in (rec.imu, rec.imu2)}
    validate_recording(rec, "real head motion")
    return rec, t0_ns


def open_loop_reference(folder: Path) -> dict:
    """MPS open-loop VIO against the closed loop (SE(3)-aligned: the odometry frame is arbitrary)."""
    closed = read_mps_trajectory(folder / "closed_loop_trajectory.csv")
    opened = read_mps_trajectory(folder / "open_loop_trajectory.csv")
    t0 = int(closed.t_ns[0])
    gt_c, _ = ground_truth_from_mps(closed, T_DEVICE_CPF, t0)
    gt_o, _ = ground_truth_from_mps(opened, T_DEVICE_CPF, t0)
    ev = evaluate_trajectories(ground_truth_trajectory(gt_o), ground_truth_trajectory(gt_c), align="se3")
    return ev.metrics


def variant_key(method: str, sensors: str, backbone: str, control: bool = False) -> str:
    """``method/sensors[/backbone][/no-bias]``."""
    return "/".join([method, sensors] + ([backbone] if backbone else []) + (["no-bias"] if control else []))


def run(seeds: list[int], folder: Path) -> dict:
    keys = [variant_key(*v, control=c) for v, c in ROWS]
    per_variant: dict[str, list] = {k: [] for k in keys}
    walls: dict[str, list[float]] = {k: [] for k in keys}
    unavailable: dict[str, str] = {}
    info = {}
    for seed in seeds:
        rec, t0_ns = real_head_recording(folder, seed)
        control, _ = real_head_recording(folder, seed, biases=False)
        info = {"duration_s": rec.duration, "path_m": float(np.sum(np.linalg.norm(np.diff(rec.ground_truth.p, axis=0), axis=1))),
                "online_biases": rec.metadata["online_biases"], "mps_t0_ns": t0_ns}
        gt = ground_truth_trajectory(rec.ground_truth)
        for (method, sensors, backbone), is_control in ROWS:
            key = variant_key(method, sensors, backbone, is_control)
            rec_k = control if is_control else rec
            if key in unavailable:
                continue
            start = time.perf_counter()
            try:
                est: Trajectory = estimate(rec_k, EstimatorSpec(method, sensors, backbone or "tlio", init_from_truth=True)).trajectory
            except InputError as exc:
                unavailable[key] = str(exc)
                print(f"seed {seed} {key}: n/a ({exc})", flush=True)
                continue
            walls[key].append(time.perf_counter() - start)
            per_variant[key].append(evaluate_trajectories(est, gt))
            print(f"seed {seed} {key}: ATE {per_variant[key][-1].metrics['ate']:.3f} m", flush=True)
    return {
        "seeds": seeds,
        "recording": info,
        "variants": {k: {"aggregate": aggregate(v), "per_seed": [e.metrics for e in v], "wall_s_mean": float(np.mean(walls[k]))}
                     for k, v in per_variant.items() if k not in unavailable and v},
        "unavailable": unavailable,
        "mps_open_loop_vs_closed_loop_se3": open_loop_reference(folder),
    }


def _cell(agg: dict, key: str) -> str:
    m, s = agg[key]["mean"], agg[key]["std"]
    return "n/a" if m is None else f"{m:.3f} ± {s:.3f}"


def summary(res: dict) -> list[str]:
    """Plain reading of the table: best of each family by mean ATE, against strapdown."""
    v = res["variants"]
    ate = {k: x["aggregate"]["ate"]["mean"] for k, x in v.items() if not k.endswith("no-bias")}
    families = {"classical": "classical/", "network alone": "network/", "network-fused": "network-fused/",
                "graph-fused": "graph-fused/", "hybrid": "hybrid/"}
    ref = ate["strapdown/base"]
    lines = ["## Reading", "", f"Mean ATE of strapdown: {ref:.3f} m. Best of each family (mean ATE over the seeds):", ""]
    for name, prefix in families.items():
        keys = [k for k in ate if k.startswith(prefix)]
        if keys:
            best = min(keys, key=ate.get)
            lines.append(f"- {name}: `{best}` {ate[best]:.3f} m ({100.0 * (ate[best] / ref - 1.0):+.0f} % vs strapdown)")
    mag_cost = {k: ate[k.replace("/all", "/baro")] for k in ("classical/all", "graph-fused/all/tlio")
                if k.replace("/all", "/baro") in ate and k in ate}
    if mag_cost:
        lines += ["", "Magnetometer factors, `all` against `baro` (mean ATE m): " + ", ".join(
            f"`{k}` {ate[k]:.3f} vs {b:.3f}" for k, b in mag_cost.items()) + "."]
    lines += ["", "One 11.4 s walk: differences within a seed-to-seed std are not significant."]
    return lines


def report(res: dict, command: str) -> str:
    rec = res["recording"]
    ob = rec["online_biases"]
    lines = [
        "# Real head motion: virtual sensors on a real MPS head trajectory",
        "",
        f"Generated by `{command}`.",
        "",
        f"Trajectory: the real Aria MPS closed-loop head trajectory `../shared/data/{MPS_SAMPLE}` "
        f"({rec['duration_s']:.1f} s, {rec['path_m']:.2f} m of CPF path), in a Z-up world (MPS gravity (0, 0, −9.81)).",
        "Sensors: the simulator's IMU/mag/baro models on that motion (`mario_fg.sim.virtual`), random turn-on",
        "biases off, the real per-frame online-calibration biases of the same recording added instead:",
        "",
        "| IMU | gyro bias at start rad/s | accel bias at start m/s² | accel bias change over the walk m/s² |",
        "|---|---|---|---|",
    ]
    for name, b in ob.items():
        change = np.array(b["accel_bias_end"]) - np.array(b["accel_bias_start"])
        lines.append(
            f"| {name} | {', '.join(f'{x:+.4f}' for x in b['gyro_bias_start'])} | {', '.join(f'{x:+.3f}' for x in b['accel_bias_start'])} | "
            f"{', '.join(f'{x:+.4f}' for x in change)} |"
        )
    lines += [
        "",
        "Estimators (`mario_fg.pipeline.estimate`, benchmark protocol `init_from_truth`), start state from the ground truth, no alignment;",
        f"mean ± std over noise seeds {res['seeds']} (same trajectory and biases, new sensor noise). RTE: mean over",
        "windows. The classical graph: 10 Hz keyframes, `CombinedImuFactor` on the primary IMU plus the factors of",
        "the sensor set (docs/factors.md). Learned rows use the shipped networks (`mario_fg/weights/`, trained on the",
        "simulated benchmark only, never on this walk): `network` integrates the backbone alone (attitude from the",
        "orientation smoother), `network-fused` = the fused network's factors + IMU preintegration, `graph-fused` =",
        "the IMU-only network + the analytic factors of the sensor set (+ PoseNet gait cues), `hybrid` = both.",
        "",
        "| method | backbone | sensors | ATE m | ATE horiz. m | ATE vert. m | RTE-1s m | RTE-5s m | drift % | rot. RMSE ° | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (method, sensors, backbone), control in ROWS:
        key = variant_key(method, sensors, backbone, control)
        label = f"{method} (control: no bias)" if control else method
        if key in res["unavailable"]:
            lines.append(f"| {label} | {backbone or '–'} | {sensors} | " + " | ".join("n/a" for _ in TABLE_KEYS) + " | – |")
            continue
        v = res["variants"][key]
        cells = " | ".join(_cell(v["aggregate"], k) for k in TABLE_KEYS)
        lines.append(f"| {label} | {backbone or '–'} | {sensors} | {cells} | {v['wall_s_mean']:.2f} |")
    ol = res["mps_open_loop_vs_closed_loop_se3"]
    lines += [
        "",
        "Control rows: the same seeds and sensor models with no turn-on bias at all (neither random nor online).",
        "",
        f"Reference: MPS open-loop VIO (cameras + IMU) against the closed loop, SE(3)-aligned: ATE {ol['ate']:.3f} m,",
        f"RTE-1s {ol['rte_1s']:.3f} m, rotation RMSE {ol['rot_rmse_deg']:.2f}°.",
    ]
    if res["unavailable"]:
        lines += ["", "Not available (InputError when run):", ""]
        lines += [f"- `{k}`: {msg}" for k, msg in res["unavailable"].items()]
    lines += ["", *summary(res), "", f"Reproduce: `{command}` (noise seeds {res['seeds']}; data `../shared/data/{MPS_SAMPLE}`:",
              "closed-loop trajectory and online calibration; networks: the shipped `mario_fg/weights/`, see its `index.json`)."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", default="results/real_head_motion", help="output path without extension")
    args = parser.parse_args(argv)
    single_thread()
    res = run(args.seeds, data_root() / MPS_SAMPLE)
    command = command_line(argv)
    text = report(res, command)
    write_report(args.out, res, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
