"""``mario-fg train``: train PoseNet or an inertial-odometry backbone with a sensor set.

    mario-fg train --model tlio --sensors all --out runs/tlio-all --posenet posenet
    torchrun --nproc_per_node 2 -m mario_fg.cli train --model airio --sensors base --out runs/a

Re-running with the same ``--out`` resumes from ``<out>/last.pt``. Data: ``--data DIR`` (a
folder with train/val/test lists, e.g. from ``mario-fg simulate --benchmark``) or the
simulated benchmark generated into ``--cache`` (default ``$MARIO_FG_CACHE`` or ~/.cache/mario-fg).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mario_fg.errors import InputError
from mario_fg.nets.config import ARCHS, FUSIONS, SENSOR_SETS, ModelConfig
from mario_fg.nets.features import ORIENTATIONS
from mario_fg.train.config import DataConfig, TrainConfig


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("train", help="train a network (PoseNet, TLIO, AirIO, RoNIN, EqNIO)")
    p.add_argument("--model", required=True, choices=ARCHS)
    p.add_argument("--sensors", default="base", choices=tuple(SENSOR_SETS), help="sensor set (default base)")
    p.add_argument("--fusion", default="mid", choices=FUSIONS, help="fusion strategy (default mid, the paper's)")
    p.add_argument("--out", required=True, help="run folder (checkpoints, config, history)")
    p.add_argument("--data", default="", help="folder with train/val/test_list.txt (default: simulated benchmark)")
    p.add_argument("--cache", default="", help="cache folder for generated data and streams")
    p.add_argument("--sim-subjects", type=int, default=10)
    p.add_argument("--sim-per-subject", type=int, default=1)
    p.add_argument("--sim-duration", type=float, default=120.0)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--width", type=int, default=16, help="backbone base width")
    p.add_argument("--max-windows", type=int, default=0, help="training windows per epoch (0: all)")
    p.add_argument("--with-gravity", action="store_true", help="gravity ablation: keep gravity in the accelerometer input")
    p.add_argument("--train-orientation", default="gt", choices=ORIENTATIONS)
    p.add_argument("--eval-orientation", default="orient", choices=ORIENTATIONS)
    p.add_argument("--posenet", default="", help="frozen PoseNet (checkpoint path or shipped name) for sets with pose")
    p.add_argument("--device", default="auto", help="auto (CUDA if present), cpu, cuda, cuda:1 ...")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The :class:`TrainConfig` the command line describes."""
    if args.epochs < 1 or args.batch_size < 1:
        raise InputError("--epochs and --batch-size must be at least 1")
    if args.data and not (Path(args.data) / "train_list.txt").exists():
        raise InputError(f"--data {args.data}: no train_list.txt there")
    model = ModelConfig(arch=args.model, sensors=args.sensors, fusion=args.fusion, width=args.width)
    try:
        model.check()
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    data = DataConfig(
        root=args.data, cache_dir=args.cache, sim_subjects=args.sim_subjects, sim_recordings_per_subject=args.sim_per_subject,
        sim_duration=args.sim_duration, train_orientation=args.train_orientation, eval_orientation=args.eval_orientation,
        remove_gravity=not args.with_gravity,
    )
    return TrainConfig(
        model=model, data=data, out=args.out, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
        device=args.device, posenet=args.posenet, threads=args.threads, max_train_windows=args.max_windows, progress=not args.no_progress,
    )


def run(args: argparse.Namespace) -> int:
    from mario_fg.train.loop import run_training

    cfg = config_from_args(args)
    try:
        result = run_training(cfg)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    print(json.dumps({"out": cfg.out, "best": result["best"], "last": result["history"][-1] if result["history"] else None}, indent=2))
    return 0
