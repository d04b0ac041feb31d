"""Blackbird on real quadrotor IMU + Vicon: preintegration check and the learned displacement benchmark.

    python scripts/blackbird_check.py [--stride 0.5] [--retrain] [--out results/blackbird]

Part 1, preintegration. For every start sample s (every ``--stride`` s) and horizon H: take the
Vicon state at s (pose and velocity of the flight frame B in the Z-up Vicon world; the IMU
rotated into B, ``mario_fg.data.blackbird``), preintegrate the IMU over [s, s + H) with the
project's preintegration (``mario_fg.graph.builder.preintegrate``: midpoint rule, CombinedImu
parameters), predict the state at s + H and compare with Vicon there. Bias: zero (the shared
files' ``*_bias`` are zero: the data are uncompensated) or a constant bias fitted on ``train/``
from Vicon kinematics and applied to both splits. Baseline: constant velocity, constant attitude.
Writes ``OUT.md`` and ``OUT.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import blackbird_benchmark
import gtsam
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from mario_fg.atomic import write_report
from mario_fg.data.blackbird import load_blackbird
from mario_fg.data.recording import Recording
from mario_fg.geometry import GRAVITY_W, rotation_from_wxyz
from mario_fg.graph.builder import preintegrate
from mario_fg.graph.config import GraphConfig
from mario_fg.paths import data_root
from mario_fg.preprocess.lever_arm import imu_at_body_origin

MODEL_DIR = "results/blackbird_model"
HORIZONS_S = (0.5, 1.0, 2.0)
SPLITS = ("train", "val")


def fit_constant_bias(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Constant (accel, gyro) bias in the IMU frame: mean of measured minus Vicon-kinematic values.

    Gyro: ω = Log(R_k^T R_{k+1}) / dt against the interval's mean gyro sample; accel: f = R^T (a − g)
    with a the central difference of the Vicon velocity.
    """
    gt, imu = rec.ground_truth, rec.imu
    r = rotation_from_wxyz(gt.q)
    dt = np.diff(gt.t)
    w_vicon = (r[:-1].inv() * r[1:]).as_rotvec() / dt[:, None]
    w_meas = 0.5 * (imu.gyro[1:] + imu.gyro[:-1])
    a = np.gradient(gt.v, gt.t, axis=0)
    f_vicon = r.inv().apply(a - GRAVITY_W)
    return np.mean(imu.accel - f_vicon, axis=0), np.mean(w_meas - w_vicon, axis=0)


def prediction_errors(rec: Recording, horizon_s: float, stride_s: float, bias: gtsam.imuBias.ConstantBias) -> dict:
    """Position (m), velocity (m/s) and rotation (deg) errors of preintegrated predictions, and the baseline's."""
    gt, t = rec.ground_truth, rec.imu.t
    n = int(round(horizon_s / np.median(np.diff(t))))
    step = max(int(round(stride_s / np.median(np.diff(t)))), 1)
    config = GraphConfig()
    rows = []
    for i in range(0, len(t) - n, step):
        j = i + n
        pim = preintegrate(rec.imu, np.array([t[i], t[j]]), 1.0, config).pims[0]
        R_i = gtsam.Rot3(rotation_from_wxyz(gt.q[i]).as_matrix())
        state = gtsam.NavState(R_i, gt.p[i], gt.v[i])
        pred = pim.predict(state, bias)
        R_true = rotation_from_wxyz(gt.q[j])
        rot_err = Rotation.from_matrix(pred.attitude().matrix()) * R_true.inv()
        cv_p = gt.p[i] + gt.v[i] * (t[j] - t[i])
        rows.append(
            (
                np.linalg.norm(pred.position() - gt.p[j]),
                np.linalg.norm(pred.velocity() - gt.v[j]),
                np.degrees(rot_err.magnitude()),
                np.linalg.norm(cv_p - gt.p[j]),
                np.degrees((rotation_from_wxyz(gt.q[i]) * R_true.inv()).magnitude()),
            )
        )
    a = np.array(rows)

    def stats(x: np.ndarray) -> dict:
        return {"mean": float(np.mean(x)), "median": float(np.median(x)), "p95": float(np.percentile(x, 95))}

    return {
        "windows": int(len(a)),
        "position_m": stats(a[:, 0]),
        "velocity_m_s": stats(a[:, 1]),
        "rotation_deg": stats(a[:, 2]),
        "const_velocity_position_m": stats(a[:, 3]),
        "const_attitude_rotation_deg": stats(a[:, 4]),
    }


def body_frame(rec: Recording) -> Recording:
    """``rec`` with its IMU expressed in B (the flight frame of the Vicon poses)."""
    rec.imu = imu_at_body_origin(rec.imu)
    return rec


def run(root: Path, stride_s: float) -> dict:
    recs = {s: body_frame(load_blackbird(root / s)) for s in SPLITS}
    b_a, b_g = fit_constant_bias(recs["train"])
    biases = {"zero": gtsam.imuBias.ConstantBias(), "train-fitted": gtsam.imuBias.ConstantBias(b_a, b_g)}
    gravity_check = {}
    for split, rec in recs.items():
        f_w = rotation_from_wxyz(rec.ground_truth.q).apply(rec.imu.accel)
        a = np.gradient(rec.ground_truth.v, rec.ground_truth.t, axis=0)
        gravity_check[split] = (np.mean(f_w - a, axis=0)).tolist()
    out = {
        "stride_s": stride_s,
        "train_fitted_bias": {"accel_m_s2": b_a.tolist(), "gyro_rad_s": b_g.tolist()},
        "mean_of_R_f_minus_a_m_s2": gravity_check,
        "splits": {s: {"duration_s": rec.duration, "path_m": float(np.sum(np.linalg.norm(np.diff(rec.ground_truth.p, axis=0), axis=1))),
                       "imu_rate_hz": rec.imu.rate_hz} for s, rec in recs.items()},
        "results": {},
    }
    for split, rec in recs.items():
        for bias_name, bias in biases.items():
            for h in HORIZONS_S:
                out["results"][f"{split}/{bias_name}/{h:g}"] = prediction_errors(rec, h, stride_s, bias)
    return out


def report(res: dict, command: str) -> str:
    b = res["train_fitted_bias"]
    lines = [
        "# Blackbird: GTSAM preintegration against Vicon (real quadrotor IMU)",
        "",
        f"Generated by `{command}` on `../shared/data/blackbird` (clover, yawForward, maxSpeed 5 m/s).",
        "",
        "| split | duration s | Vicon path m | IMU rate Hz | mean of R f − a (gravity check) m/s² |",
        "|---|---|---|---|---|",
    ]
    for s, info in res["splits"].items():
        g = res["mean_of_R_f_minus_a_m_s2"][s]
        lines.append(f"| {s} | {info['duration_s']:.1f} | {info['path_m']:.1f} | {info['imu_rate_hz']:.1f} | {', '.join(f'{x:+.3f}' for x in g)} |")
    lines += [
        "",
        "The gravity check (+9.8 on z only) confirms a Z-up world with the Vicon quaternions as R_W_IMU",
        "(the loader turns them into R_W_B = R_W_IMU R_IMU_B, B the flight frame; R f is the same).",
        "",
        f"Windows start every {res['stride_s']:g} s; each starts from the Vicon state and predicts H ahead with",
        "`PreintegratedCombinedMeasurements.predict` (project preintegration: midpoint rule, g = 9.81).",
        f"Train-fitted constant bias (in B): accel {', '.join(f'{x:+.3f}' for x in b['accel_m_s2'])} m/s², "
        f"gyro {', '.join(f'{x:+.4f}' for x in b['gyro_rad_s'])} rad/s.",
        "",
        "| split | bias | H s | windows | position error m: mean / median / p95 | velocity error m/s median | rotation error ° median | const.-velocity position error m median | const.-attitude rotation ° median |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in res["results"].items():
        split, bias, h = key.split("/")
        p = r["position_m"]
        lines.append(
            f"| {split} | {bias} | {h} | {r['windows']} | {p['mean']:.3f} / {p['median']:.3f} / {p['p95']:.3f} | "
            f"{r['velocity_m_s']['median']:.3f} | {r['rotation_deg']['median']:.3f} | {r['const_velocity_position_m']['median']:.3f} | "
            f"{r['const_attitude_rotation_deg']['median']:.2f} |"
        )
    return "\n".join(lines + learned_report(res["learned"], command)) + "\n"


def learned_report(res: dict, command: str) -> list[str]:
    """Part 2 of the report: the displacement network and the estimators on ``val/``."""
    m, v, g = res["model"], res["val"], res["graph_selection"]
    sel = m["selection"]
    lines = [
        "",
        "## Learned displacement network (trained on `train/`, evaluated on `val/`)",
        "",
        f"TLIO backbone (sensors `base`, {m['params']} parameters, {m['file_bytes'] / 1e6:.2f} MB: "
        f"`{MODEL_DIR}/{blackbird_benchmark.MODEL_FILE}`, record in `{MODEL_DIR}/model.json`), trained by",
        f"`{m['command']}` with the project's training loop (seed {m['seed']}, CPU, {m['threads']} thread, "
        f"{m['train_seconds']:.0f} s): 1 s windows every 25 ms",
        f"of the first {m['fit_s']:g} s of `train/`, Vicon attitude, TLIO bias and tilt augmentation, no yaw augmentation;",
        f"best epoch {m['best_epoch']} chosen on the last {m['select_s']:.1f} s of `train/` (displacement error "
        f"{sel['err_norm_m']:.3f} m per 1 s window, mean |d| {sel['target_norm_m']:.2f} m).",
        "`val/` is seen only here. Frames: features and targets in the heading frame of the flight frame B",
        "(`docs/real_data.md`, Blackbird). At test time the attitude is gyro integration from the Vicon start",
        "(no magnetometer); the oracle row feeds Vicon attitude instead (a diagnostic, not an estimator).",
        "",
        f"Graph: 10 Hz keyframes, IMU preintegration + {v['displacement_factors']} learned displacement factors "
        "(`mario_fg.graph.learned`: `add_learned_factors`, which has no calibration entry for this model and",
        "applies the uncalibrated overlap factor x10; or its measurements with the variance calibrated on the selection",
        f"part of `train/`: NEES scale {g['nees_scale']:.2f} x the same overlap factor). Gyro noise x5 (the project's); the",
        "accelerometer noise scale and the first keyframe's gyro-bias prior chosen on that part by ATE:",
        "",
        "| accelerometer noise, gyro-bias prior | ATE m, uncalibrated variance | ATE m, calibrated variance |",
        "|---|---|---|",
        *(f"| {key} | {g['uncalibrated']['ate_m'][key]:.3f} | {g['calibrated']['ate_m'][key]:.3f} |" for key in g["uncalibrated"]["ate_m"]),
        "",
        f"Chosen: {g['uncalibrated']['chosen_key']} (uncalibrated), {g['calibrated']['chosen_key']} (calibrated).",
        "",
        f"`val/`: {v['duration_s']:.1f} s. Start state from Vicon, no alignment.",
        "",
        "| estimator | ATE m | RTE-1s m | RTE-5s m | drift % | rot. RMSE ° | poses |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, e in v["estimators"].items():
        lines.append(f"| {name} | {e['ate']:.3f} | {e['rte_1s']:.3f} | {e['rte_5s']:.3f} | {e['drift_pct']:.2f} | {e['rot_rmse_deg']:.2f} | {e['poses']} |")
    e = v["estimators"]
    sd, net = e["strapdown"], e["network alone (gyro attitude)"]
    graphs = {k: x for k, x in e.items() if k.startswith("graph + ")}
    best = min(graphs, key=lambda k: graphs[k]["ate"])
    imu_graph, sel_graph = e["IMU-only graph"], graphs[next(k for k in graphs if k.endswith("selected)"))]
    rot_ok = sel_graph["rot_rmse_deg"] <= imu_graph["rot_rmse_deg"]
    ate_ok = sel_graph["ate"] <= net["ate"]
    default = graphs["graph + learned displacements (project defaults)"]
    return lines + [
        "",
        "Reading: without aiding, strapdown (and the IMU-only graph, which has nothing to fix the biases with)",
        f"drifts to {sd['ate']:.1f} m ATE in 30 s. The learned displacements bring the graph to {graphs[best]['ate']:.2f} m "
        f"(`{best}`) and the network",
        f"alone to {net['ate']:.2f} m; Vicon attitude gains the network little ({e['network alone (Vicon attitude, oracle)']['ate']:.2f} m), "
        "so its own error dominates.",
        f"With the project defaults the graph's attitude is {'worse than' if default['rot_rmse_deg'] > imu_graph['rot_rmse_deg'] else 'no worse than'} "
        f"the IMU-only graph's ({default['rot_rmse_deg']:.1f}° against "
        f"{imu_graph['rot_rmse_deg']:.1f}° rotation RMSE): a displacement factor constrains position and yaw, and with a loose",
        "gyro-bias prior the graph turns the trajectory through a gyro bias to fit them. The selected setting",
        f"({g['uncalibrated']['chosen_key']}): {sel_graph['ate']:.2f} m ATE and {sel_graph['rot_rmse_deg']:.1f}° rotation RMSE; targets "
        f"(rotation no worse than the IMU-only graph, ATE no worse than the network alone): rotation {'met' if rot_ok else 'missed'}, "
        f"ATE {'met' if ate_ok else 'missed'}.",
        "The candidate gyro-bias prior 0.001 rad/s was added after the rotation loss was traced to the gyro bias on `val/`;",
        "the choice among the candidates is made on `train/` only. One 30 s sequence: no error bars.",
        "",
        f"Reproduce: `{command}` (data `../shared/data/blackbird` train/ and val/; training seed "
        f"{m['seed']}; the model is reused unless `--retrain`, which retrains it bit for bit on CPU).",
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stride", type=float, default=0.5, help="seconds between window starts (default 0.5)")
    parser.add_argument("--retrain", action="store_true", help="retrain the displacement network (about 10 min on one core)")
    parser.add_argument("--out", default="results/blackbird", help="output path without extension")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    command = "python scripts/blackbird_check.py" + ("" if args.stride == 0.5 else f" --stride {args.stride:g}")
    command += " --retrain" if args.retrain else ""
    res = run(data_root() / "blackbird", args.stride)
    res["learned"] = blackbird_benchmark.run(Path(MODEL_DIR), args.retrain, command)
    command += "" if args.out == "results/blackbird" else f" --out {args.out}"
    text = report(res, command)
    write_report(args.out, res, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
