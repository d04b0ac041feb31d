"""Train the shipped networks on the simulated benchmark and write mario_fg/weights/.

    python scripts/train_shipped.py [--models posenet tlio-base ...] [--cache DIR] [--runs DIR]

Order: PoseNet first (the pose sensor sets load it frozen), then every backbone for the
sensor sets base, pose, all, sec-imu, baro, mag, then the TLIO +All fusion and gravity ablations. Each model's best validation checkpoint (validation inputs use
the estimated attitude of mario_fg.orient) is stripped to config + weights + history and
recorded in mario_fg/weights/index.json with the command, seed, data and validation figures.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import torch

from mario_fg.atomic import write_text_atomic
from mario_fg.nets.config import SENSOR_SETS, ModelConfig
from mario_fg.nets.features import Augment
from mario_fg.train.config import DataConfig, TrainConfig
from mario_fg.train.dataset import load_split
from mario_fg.train.loop import run_training

REPO = Path(__file__).resolve().parent.parent
WEIGHTS = REPO / "mario_fg" / "weights"
DATA = DataConfig(sim_subjects=10, sim_recordings_per_subject=2, sim_duration=150.0, sim_seed=0, augment=Augment(yaw_range=0.0))
"""Yaw augmentation off: inputs stay in the device's heading frame (x = forward). With TLIO's full
+-pi yaw augmentation TLIO-base did not learn in this budget (validation error 0.90 m against a
mean displacement of 0.93 m after 2 epochs); without it, 200 steps reach 0.12 m RMS on training data."""
SEED = 0


class Plan(NamedTuple):
    """One shipped model: architecture, sensor set, epochs, training windows per epoch, fusion
    strategy, and whether gravity is removed from the accelerometer input (the gravity ablation)."""

    arch: str
    sensors: str
    epochs: int
    windows: int
    fusion: str = "mid"
    remove_gravity: bool = True


# Epochs and windows per epoch are those of the backbone's pose / all models for every
# auxiliary sensor set, so the ablation tables compare like with like.
_AUX = {"tlio": (8, 8000), "airio": (5, 800), "ronin": (4, 2000), "eqnio": (8, 6000)}
PLAN: dict[str, Plan] = {
    "posenet": Plan("posenet", "base", 8, 3000),
    "tlio-base": Plan("tlio", "base", 8, 8000),
    "airio-base": Plan("airio", "base", 8, 3000),
    "ronin-base": Plan("ronin", "base", 6, 4000),
    "eqnio-base": Plan("eqnio", "base", 8, 6000),
    **{f"{arch}-{sensors}": Plan(arch, sensors, *_AUX[arch]) for arch in _AUX for sensors in ("pose", "all")},
    **{f"{arch}-{sensors}": Plan(arch, sensors, *_AUX[arch]) for arch in _AUX for sensors in ("sec-imu", "baro", "mag")},
    "tlio-all-early": Plan("tlio", "all", *_AUX["tlio"], fusion="early"),
    "tlio-all-xattn": Plan("tlio", "all", *_AUX["tlio"], fusion="xattn"),
    "tlio-all-gravity": Plan("tlio", "all", *_AUX["tlio"], remove_gravity=False),
}
"""Shipped models by name. ``tlio-all-early`` / ``-xattn``: the fusion-strategy ablation;
``tlio-all-gravity``: the accelerometer input keeps gravity (the gravity ablation)."""


def ship(name: str, run_dir: Path, cfg: TrainConfig, command: str) -> dict:
    """Strip the run's best checkpoint into WEIGHTS; train_seconds sums the epochs' seconds (a resumed run included)."""
    ck = torch.load(run_dir / "best.pt", map_location="cpu", weights_only=False)
    WEIGHTS.mkdir(parents=True, exist_ok=True)
    torch.save({"config": ck["config"], "model": ck["model"], "history": ck["history"]}, WEIGHTS / f"{name}.pt")
    best = ck["history"][ck["epoch"] - 1]
    data = cfg.data
    seconds = sum(h.get("seconds", 0.0) for h in ck["history"])
    params = sum(v.numel() for k, v in ck["model"].items() if not k.startswith(("posenet.", "inner.posenet.")))
    return {
        "file": f"{name}.pt", "arch": cfg.model.arch, "sensors": cfg.model.sensors, "fusion": cfg.model.fusion,
        "params": int(params), "command": command, "seed": cfg.seed, "epochs_trained": cfg.epochs,
        "best_epoch": ck["epoch"], "train_seconds": round(seconds, 1), "max_train_windows": cfg.max_train_windows,
        "data": {"sim_subjects": data.sim_subjects, "sim_recordings_per_subject": data.sim_recordings_per_subject,
                 "sim_duration_s": data.sim_duration, "sim_seed": data.sim_seed, "train_orientation": data.train_orientation,
                 "val_orientation": data.eval_orientation, "remove_gravity": data.remove_gravity,
                 "augment": data.augment.__dict__},
        "validation": {k: v for k, v in best.items() if k not in ("epoch", "seconds")},
    }


def write_readme(index: dict) -> None:
    """mario_fg/weights/README.md: one table row per shipped model, from index.json
    (``python -c "import json, train_shipped as t; t.write_readme(json.load(open(t.WEIGHTS / 'index.json')))"`` from scripts/)."""
    lines = [
        "# Shipped weights",
        "",
        "Trained by `scripts/train_shipped.py` on the simulated benchmark (10 subjects x 2 recordings x 150 s,",
        "subject-disjoint splits 6/2/2, benchmark seed 0), training seed 0, CPU, 1 thread. Validation inputs use",
        "the estimated attitude (mario_fg.orient). Full records (command, data, augmentation, history): index.json.",
        "",
        "Sensor sets other than base use the paper's mid fusion and remove gravity from the accelerometer input,",
        "except the TLIO +All ablations (fusion `early` / `xattn`, gravity kept: `tlio-all-gravity`). \"train s\" is wall",
        "time, on a shared machine for the sec-imu / baro / mag models and the ablations (several jobs per core).",
        "",
        "| name | fusion | gravity removed | params (trainable) | epochs (best) | train s | validation at the best epoch |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in sorted(index["models"].items()):
        keys = ("mpjpe_mm", "pa_mpjpe_mm", "angle_deg") if r["arch"] == "posenet" else [k for k in r["validation"] if k.startswith(("err_norm", "target_norm"))]
        val = ", ".join(f"{k}={r['validation'][k]:.3g}" for k in keys)
        fusion = r["fusion"] if r["sensors"] != "base" else "-"
        lines.append(f"| {name} | {fusion} | {'yes' if r['data']['remove_gravity'] else 'no'} | {r['params']} | "
                     f"{r['epochs_trained']} ({r['best_epoch']}) | {r['train_seconds']:.0f} | {val} |")
    write_text_atomic(WEIGHTS / "README.md", "\n".join(lines) + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="*", default=list(PLAN), choices=list(PLAN))
    ap.add_argument("--cache", default="")
    ap.add_argument("--runs", default=str(Path.home() / ".cache" / "mario-fg" / "runs"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--quiet", action="store_true", help="no progress bars (epoch lines only)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    data = DataConfig(**{**DATA.__dict__, "cache_dir": args.cache})
    train = load_split(data, "train", data.train_orientation)
    val = load_split(data, "val", data.eval_orientation)
    index_file = WEIGHTS / "index.json"
    command = "python scripts/train_shipped.py " + " ".join(sys.argv[1:])
    for name in args.models:
        plan = PLAN[name]
        run_dir = Path(args.runs) / name
        posenet = str(WEIGHTS / "posenet.pt") if "pose" in SENSOR_SETS[plan.sensors] else ""
        model = ModelConfig(arch=plan.arch, sensors=plan.sensors, fusion=plan.fusion)
        cfg = TrainConfig(model=model, data=replace(data, remove_gravity=plan.remove_gravity), out=str(run_dir),
                          epochs=plan.epochs, batch_size=64, lr=1e-3, nll_from_epoch=2, seed=SEED, device="cpu",
                          posenet=posenet, threads=args.threads, max_train_windows=plan.windows, progress=not args.quiet)
        run_training(cfg, train, val)
        record = ship(name, run_dir, cfg, command)
        with open(Path(args.runs) / "index.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            index = json.loads(index_file.read_text()) if index_file.exists() else {"models": {}}
            index["models"][name] = record
            write_text_atomic(index_file, json.dumps(index, indent=2) + "\n")
            write_readme(index)
        print(f"shipped {name}: {record['validation']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
