"""Blackbird learned displacement: a TLIO network trained on ``train/`` and evaluated on ``val/``.

    python scripts/blackbird_benchmark.py [--retrain] [--model-dir results/blackbird_model]

Training data: ``blackbird/train`` through the project's own path (``load_blackbird`` in the
CPF-like flight frame, ``nets.features.recording_streams`` with Vicon attitude, the TLIO
window dataset and ``train.loop.run_training``). The first ``FIT_S`` seconds are fitted, the
rest of ``train/`` selects the checkpoint; ``val/`` is never seen in training. The model is
saved to ``MODEL_DIR/tlio-base.pt`` with ``MODEL_DIR/model.json`` (command, seed, data, history)
and reused unless ``--retrain``.

Evaluation on ``val/`` (start state from Vicon, attitude at test time from gyro integration:
there is no magnetometer): strapdown, the IMU-only graph (``classical`` base without the pedestrian model), the graph with
the learned displacement factors (``graph.learned.add_learned_factors`` on the IMU-only
graph) at the project's defaults and at the IMU setting of ``SETTINGS`` (accelerometer noise
scale x gyro-bias prior) with the lowest ATE on the selection part of ``train/`` (never on
``val/``), the same with the learned variance calibrated on that part (NEES scale x the
library's default overlap factor),
the network integrated alone, and the network on Vicon attitude (an oracle that isolates the
network's own error). Imported by ``scripts/blackbird_check.py``, which writes
``results/blackbird.md``; run alone it prints the evaluation JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from gtsam.symbol_shorthand import X
from scipy.spatial.transform import Rotation

import factors
from mario_fg.atomic import write_text_atomic
from mario_fg.data.blackbird import load_blackbird
from mario_fg.data.recording import Recording
from mario_fg.data.resample import common_span
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.eval.metrics import evaluate_trajectories
from mario_fg.geometry import wxyz_from_rotation
from mario_fg.graph.builder import build_graph, keyframe_times
from mario_fg.graph.config import CLASSICAL, SENSOR_SETS, GraphConfig
from mario_fg.graph.learned import Calibration, add_learned_factors, keyframe_samples, learned_measurements, network_streams
from mario_fg.graph.smoother import solve_graph
from mario_fg.nets.features import RATE_HZ, Augment, Streams, recording_streams
from mario_fg.nets.inference import integrate, network_trajectory
from mario_fg.nets.models import ModelConfig
from mario_fg.nets.registry import load_checkpoint, load_model
from mario_fg.paths import data_root
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.train.config import DataConfig, TrainConfig, default_cache_dir
from mario_fg.train.loop import run_training

SEED = 0
FIT_S = 75.0
"""Seconds of ``train/`` fitted; the remaining ~16 s select the best epoch."""
EPOCHS = 40
STRIDE = 5
"""Window stride in 200 Hz samples (TLIO windows are 200 samples = 1 s)."""
KEYFRAME_HZ = 10.0
ACCEL_NOISE_SCALES = (5.0, 20.0, 50.0, 200.0)
"""Candidate accelerometer noise scales (x the datasheet; the gyro stays at the project's x5): a quadrotor's
rotors shake the accelerometer (``GraphConfig.accel_noise_factor`` = scale / 5)."""
GYRO_BIAS_PRIORS = (0.01, 0.001)
"""Candidate sigmas (rad/s) of the first keyframe's gyro-bias prior: the project default (a MEMS turn-on bias)
and a gyro calibrated at boot, as flight controllers do. A loose prior lets the learned displacements turn the
whole trajectory through a gyro bias (0.013 rad/s on ``val/``, 10.7 deg rotation RMSE)."""


class Setting(NamedTuple):
    """One IMU setting of the learned graph."""

    accel_noise_scale: float = 5.0
    gyro_bias_prior: float = 0.01

    @property
    def key(self) -> str:
        return f"accel x{self.accel_noise_scale:g}, gyro bias {self.gyro_bias_prior:g} rad/s"


SETTINGS = tuple(Setting(a, b) for b in GYRO_BIAS_PRIORS for a in ACCEL_NOISE_SCALES)
GYRO_NOISE_SCALE = 5.0
IMU_ONLY = replace(CLASSICAL, pedestrian=False)
"""The classical graph without its pedestrian model (a quadrotor takes no steps): IMU preintegration alone."""
AUGMENT = Augment(yaw_range=0.0)
"""Bias and tilt augmentation as TLIO; no yaw augmentation (inputs stay in the flight-heading frame)."""
MODEL_FILE = "tlio-base.pt"
RUN_DIR = default_cache_dir() / "runs" / "blackbird-tlio"
"""Checkpoints with optimiser state (kept out of the repository; removed before each training)."""
METRICS = ("ate", "rte_1s", "rte_5s", "drift_pct", "rot_rmse_deg")


def slice_streams(st: Streams, a: int, b: int) -> Streams:
    """Samples [a, b) of every stream."""
    return Streams(**{k: v[a:b] for k, v in st.to_arrays().items()})


def train_config(run_dir: Path, threads: int = 1) -> TrainConfig:
    """The Blackbird TLIO run: base sensors, 1 s windows every 25 ms, Vicon attitude."""
    data = DataConfig(root=str(data_root() / "blackbird"), stride=STRIDE, train_orientation="gt", eval_orientation="gt", augment=AUGMENT)
    return TrainConfig(model=ModelConfig(arch="tlio", sensors="base"), data=data, out=str(run_dir), epochs=EPOCHS,
                       batch_size=64, lr=1e-3, nll_from_epoch=6, seed=SEED, device="cpu", threads=threads, progress=False)


def train(model_dir: Path, command: str) -> Path:
    """Train on ``blackbird/train`` from scratch and write ``MODEL_FILE`` and ``model.json``; returns the model path."""
    rec = load_blackbird(data_root() / "blackbird" / "train")
    st = recording_streams(rec, "gt")
    cut = int(FIT_S * RATE_HZ)
    cfg = train_config(RUN_DIR)
    shutil.rmtree(RUN_DIR, ignore_errors=True)
    t0 = time.time()
    run_training(cfg, [slice_streams(st, 0, cut)], [slice_streams(st, cut, len(st))])
    seconds = time.time() - t0
    ck = torch.load(Path(cfg.out) / "best.pt", map_location="cpu", weights_only=False)
    ck["config"]["data"]["root"] = "$MARIO_FG_DATA/blackbird"
    ck["config"]["out"] = "(the training run folder, not shipped)"
    path = model_dir / MODEL_FILE
    torch.save({"config": ck["config"], "model": ck["model"], "history": ck["history"]}, path)
    record = {
        "command": command, "seed": SEED, "data": "blackbird/train (clover, yawForward, maxSpeed 5 m/s)",
        "fit_s": FIT_S, "select_s": round(len(st) / RATE_HZ - FIT_S, 2), "train_seconds": round(seconds, 1),
        "threads": cfg.threads, "best_epoch": ck["epoch"], "params": int(sum(v.numel() for v in ck["model"].values())),
        "file_bytes": path.stat().st_size, "config": ck["config"], "history": ck["history"],
    }
    write_text_atomic(model_dir / "model.json", json.dumps(record, indent=2) + "\n")
    return path


def crop(rec: Recording, t0: float) -> Recording:
    """The part of a Blackbird recording from ``t0`` s on (IMU and Vicon), times kept."""
    imu, gt = rec.imu, rec.ground_truth
    a, b = imu.t >= t0, gt.t >= t0
    return Recording(
        imu=replace(imu, t=imu.t[a], gyro=imu.gyro[a], accel=imu.accel[a]),
        ground_truth=replace(gt, t=gt.t[b], p=gt.p[b], q=gt.q[b], v=gt.v[b]),
        start_ns=rec.start_ns, metadata=dict(rec.metadata),
    )


def nees_scale(rec: Recording, model: str) -> float:
    """Mean normalised squared error of the network's displacements (test-time attitude) on ``rec``."""
    st = network_streams(rec, initial_state(rec))
    meas = learned_measurements(st, keyframe_samples(keyframe_times(rec, KEYFRAME_HZ), rec), model, KEYFRAME_HZ)
    var = np.einsum("kii->ki", meas.cov)
    return float(np.mean((meas.mean - meas.truth) ** 2 / var))


def learned_graph(rec: Recording, model: str, setting: Setting = Setting(), calibration: Calibration | None = None) -> tuple[Trajectory, int]:
    """IMU preintegration + learned displacement factors (batch solve); trajectory and factor count.

    Without ``calibration``: ``add_learned_factors`` (uncalibrated overlap factor: no calibration
    entry exists for this model). With it: the same measurements, variance x ``calibration``'s scale
    (the library takes calibrations from the shipped ``calibration.json`` only).
    """
    config = GraphConfig(keyframe_hz=KEYFRAME_HZ, sensors=SENSOR_SETS["base"], imu_noise_scale=GYRO_NOISE_SCALE,
                         accel_noise_factor=setting.accel_noise_scale / GYRO_NOISE_SCALE, initial_gyro_bias_sigma=setting.gyro_bias_prior)
    start = initial_state(rec)
    cg = build_graph(rec, start, config)
    if calibration is None:
        n = add_learned_factors(cg, rec, start, model, KEYFRAME_HZ)
    else:
        meas = learned_measurements(network_streams(rec, start), keyframe_samples(cg.kf_t, rec), model, KEYFRAME_HZ)
        for (i, j), z, cov in zip(meas.pairs, meas.mean, meas.cov * calibration.variance_scale(KEYFRAME_HZ)):
            cg.interval_factors[j - 1].append(cg.graph.size())
            cg.graph.add(factors.displacement_factor(X(i), X(j), z, cov))
        n = len(meas.pairs)
    return solve_graph(rec, cg, start, config).trajectory, n


def oracle_network(rec: Recording, model: str) -> Trajectory:
    """The network integrated alone with Vicon attitude as input (not an estimator: a diagnostic)."""
    st = recording_streams(rec, "gt")
    idx, p = integrate(load_model(model), st, "tlio", "base", True, initial_state(rec).p)
    t = common_span(rec)[0] + np.arange(len(st)) / RATE_HZ
    return Trajectory(t=t[idx], p=p, q=wxyz_from_rotation(Rotation.from_matrix(st.R[idx])))


def metrics(traj: Trajectory, rec: Recording) -> dict:
    ev = evaluate_trajectories(traj, ground_truth_trajectory(rec.ground_truth))
    return {k: ev.metrics[k] for k in METRICS} | {"poses": ev.n_poses, "path_m": ev.path_length_m}


def select(model: str) -> dict:
    """On the selection part of ``train/``: the NEES scale, and the learned graph's ATE per IMU setting
    without and with that calibration; the chosen setting of each (lowest ATE)."""
    rec = crop(load_blackbird(data_root() / "blackbird" / "train"), FIT_S)
    scale = nees_scale(rec, model)
    out = {"nees_scale": scale}
    for name, cal in (("uncalibrated", None), ("calibrated", Calibration(nees_scale=scale))):
        ate = {s.key: metrics(learned_graph(rec, model, s, cal)[0], rec)["ate"] for s in SETTINGS}
        chosen = min(SETTINGS, key=lambda s: ate[s.key])
        out[name] = {"ate_m": ate, "chosen": chosen._asdict(), "chosen_key": chosen.key}
    return out


def evaluate(model: str, sel: dict) -> dict:
    """Metrics of every estimator on ``blackbird/val`` (see the module docstring)."""
    rec = load_blackbird(data_root() / "blackbird" / "val")
    s_u, s_c = (Setting(**sel[name]["chosen"]) for name in ("uncalibrated", "calibrated"))
    graph, n_factors = learned_graph(rec, model, s_u)
    runs = {
        "strapdown": estimate(rec, EstimatorSpec("strapdown", "base", init_from_truth=True)).trajectory,
        "IMU-only graph": estimate(rec, EstimatorSpec("classical", "base", keyframe_hz=KEYFRAME_HZ, init_from_truth=True, graph=IMU_ONLY)).trajectory,
        "graph + learned displacements (project defaults)": learned_graph(rec, model)[0],
        f"graph + learned displacements ({s_u.key}, selected)": graph,
        f"graph + NEES-calibrated displacements ({s_c.key}, selected)": learned_graph(rec, model, s_c, Calibration(nees_scale=sel["nees_scale"]))[0],
        "network alone (gyro attitude)": network_trajectory(rec, model, "gyro"),
        "network alone (Vicon attitude, oracle)": oracle_network(rec, model),
    }
    return {"sequence": "val", "duration_s": rec.duration, "displacement_factors": n_factors,
            "estimators": {name: metrics(traj, rec) for name, traj in runs.items()}}


def run(model_dir: Path, retrain: bool, command: str) -> dict:
    """Train if needed, then evaluate; the model record and the evaluation."""
    model_dir.mkdir(parents=True, exist_ok=True)
    path = model_dir / MODEL_FILE
    if retrain or not path.exists():
        train(model_dir, command)
    record = json.loads((model_dir / "model.json").read_text())
    ck = load_checkpoint(str(path))
    best = ck["history"][record["best_epoch"] - 1]
    sel = select(str(path))
    return {"model": {k: v for k, v in record.items() if k not in ("config", "history")} | {"selection": best},
            "graph_selection": sel, "val": evaluate(str(path), sel)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--retrain", action="store_true", help="train even if the model exists")
    parser.add_argument("--model-dir", default="results/blackbird_model", help="where the model and its record live")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    command = "python scripts/blackbird_benchmark.py" + (" --retrain" if args.retrain else "")
    print(json.dumps(run(Path(args.model_dir), args.retrain, command), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
