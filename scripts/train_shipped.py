"""Train the shipped networks on the simulated benchmark and write mario_fg/weights/.

    python scripts/train_shipped.py [--models posenet-v3 tlio-base ...] [--cache DIR] [--runs DIR]

Order: PoseNet first (the pose sensor sets load it frozen), then every backbone for the
sensor sets base, pose, all, sec-imu, baro, mag, then the TLIO +All fusion and gravity ablations and the
controls (`*-decoupled`, `*-nostop`: recorded in results/training_controls.{json,md}, not shipped). Each model's best validation checkpoint (validation inputs use
the estimated attitude of mario_fg.orient) is stripped to config + weights + history and
recorded in mario_fg/weights/index.json with the command, seed, data and validation figures.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import sys
from dataclasses import asdict, replace
from pathlib import Path
from typing import NamedTuple

import torch

from mario_fg.atomic import write_text_atomic
from mario_fg.nets.config import SENSOR_SETS, ModelConfig
from mario_fg.sim.benchmark import PROTOCOL
from mario_fg.train.config import SHIPPED_DATA, DataConfig, TrainConfig
from mario_fg.train.dataset import load_split
from mario_fg.train.loop import run_training

REPO = Path(__file__).resolve().parent.parent
WEIGHTS = REPO / "mario_fg" / "weights"
DATA = SHIPPED_DATA
SEED = 0


class Budget(NamedTuple):
    """Training budget, identical for every sensor set of a backbone: at most ``epochs`` epochs of
    ``windows`` training windows, stopped when validation has not improved for ``patience`` epochs;
    validation windows every ``val_stride`` samples; Adam with batch ``batch`` and learning rate ``lr``."""

    epochs: int
    windows: int
    patience: int
    val_stride: int
    batch: int = 64
    lr: float = 1e-3


BUDGET: dict[str, Budget] = {
    "posenet": Budget(40, 3200, 4, 1600, batch=32, lr=3e-3),
    "tlio": Budget(12, 6400, 2, 200),
    "airio": Budget(30, 1600, 3, 1000),
    "ronin": Budget(40, 3200, 3, 200),
    "eqnio": Budget(30, 6400, 3, 200),
}
"""Per backbone, identical for all its sensor sets. The PoseNet: 40 epochs of 3200 windows, stopped by patience
(``posenet-v2`` had 4 epochs of 1920, about 2 CPU-minutes at the 60 windows/s of one idle core, and its gait heads
had not left the constant prediction: stance recall 1.0, foot-velocity RMSE that of the mean). TLIO: sized for a shared 2-core CPU
(five agents; each job got 5-15 % of a core), TLIO-base stopped by patience (best epoch 9 of 11). AirIO,
RoNIN, EqNIO: raised so that validation, not the epoch cap, stops training (AirIO-base was still
improving at its former cap of 10 epochs)."""
TRAIN_EVAL_WINDOWS = 1000
WARM_LR_SCALE = 0.3
"""Learning-rate factor of the fused models, which start from their trained Base: at Base's rate Adam's first
steps knocked TLIO +sec-imu from Base's 0.1255 m to 0.138 m validation error in epoch 1."""


class Plan(NamedTuple):
    """One shipped model: architecture, sensor set, fusion strategy, whether gravity is removed
    from the accelerometer input (the gravity ablation) and whether the extra streams are decoupled
    (``DataConfig.decoupled``: the content control). Every sensor set but ``base`` starts from the
    trained Base of its backbone (``TrainConfig.init_from``) and then gets Base's budget."""

    arch: str
    sensors: str
    fusion: str = "gated"
    remove_gravity: bool = True
    decoupled: bool = False
    patience: int | None = None
    """Early-stopping patience (None: the backbone's :data:`BUDGET`; 0: every epoch of the budget is trained)."""

    @property
    def control(self) -> bool:
        """A control run (decoupled streams or its own stopping rule): recorded in :data:`CONTROLS`, not shipped."""
        return self.decoupled or self.patience is not None


SHIPPED_POSENET = "posenet-v3"
"""The gait PoseNet this script trains (results/posenet.md); ``posenet`` is the first (v1) PoseNet, kept for the graph's
calibrated stillness cue."""
FUSED_POSENET = "posenet-v2"
"""The shipped PoseNet that every pose sensor set loads frozen (``TrainConfig.posenet``): all shipped fused networks
hold its weights, so that +Pose and +All of every backbone, and their controls, see the same pose prior."""


PLAN: dict[str, Plan] = {
    SHIPPED_POSENET: Plan("posenet", "base"),
    **{f"{arch}-base": Plan(arch, "base") for arch in ("tlio", "airio", "ronin", "eqnio")},
    **{f"{arch}-{sensors}": Plan(arch, sensors) for arch in ("tlio", "airio", "ronin", "eqnio") for sensors in ("pose", "all", "sec-imu", "baro", "mag")},
    **{f"{arch}-base-ft": Plan(arch, "base") for arch in ("tlio", "airio", "ronin", "eqnio")},
    "tlio-all-mid": Plan("tlio", "all", fusion="mid"),
    "tlio-all-early": Plan("tlio", "all", fusion="early"),
    "tlio-all-xattn": Plan("tlio", "all", fusion="xattn"),
    "tlio-all-gravity": Plan("tlio", "all", remove_gravity=False),
    **{f"tlio-{sensors}-decoupled": Plan("tlio", sensors, decoupled=True) for sensors in ("pose", "all")},
    "tlio-base-ft-nostop": Plan("tlio", "base", patience=0),
}
"""Shipped models by name. ``<arch>-base-ft``: the control of the fused models, Base continued from its own
best checkpoint with the fused models' second-stage budget and learning rate (so Base and every fused
set get the same total budget). ``tlio-all-mid`` / ``-early`` / ``-xattn``: the fusion-strategy ablation
(the paper's mid fusion without the residual path, raw concatenation, cross-attention);
``tlio-all-gravity``: the accelerometer input keeps gravity (the gravity ablation). ``<arch>-<sensors>-decoupled``:
the content control, trained and validated with every extra stream taken from another window (no estimator could
use it: at inference the streams are aligned). ``<arch>-base-ft-nostop``: the stopping-rule control, ``<arch>-base-ft`` trained for every epoch of the
budget (the fused sets often train longer, since patience stops a noisy validation curve at different epochs).
Controls (``Plan.control``) are not shipped; their records go to :data:`CONTROLS`."""
CONTROLS = REPO / "results" / "training_controls.json"
"""Records of the control runs (``Plan.control``), in the index's format, and beside it their report (.md)."""


def trained(runs: Path, run: str, shipped: str) -> str:
    """Best checkpoint of ``run`` under ``runs``, or the shipped model ``shipped`` when that run is not there
    (a fresh machine: the fused models then start from the weights in mario_fg/weights/)."""
    best = runs / run / "best.pt"
    return str(best) if best.exists() else shipped


def run_record(name: str, run_dir: Path, cfg: TrainConfig, command: str, shipped: bool = True) -> dict:
    """The index record of a finished run; ``shipped``: its best checkpoint is stripped into WEIGHTS too.
    train_seconds sums the epochs' seconds (a resumed run included)."""
    ck = torch.load(run_dir / "best.pt", map_location="cpu", weights_only=False)
    history = torch.load(run_dir / "last.pt", map_location="cpu", weights_only=False)["history"]
    if shipped:
        WEIGHTS.mkdir(parents=True, exist_ok=True)
        torch.save({"config": ck["config"], "model": ck["model"], "history": history}, WEIGHTS / f"{name}.pt")
    best = next(h for h in history if h["epoch"] == ck["epoch"])
    data = cfg.data
    seconds = sum(h.get("seconds", 0.0) for h in history)
    params = sum(v.numel() for k, v in ck["model"].items() if not k.startswith(("posenet.", "inner.posenet.")))
    return {
        **({"file": f"{name}.pt"} if shipped else {}), "arch": cfg.model.arch, "sensors": cfg.model.sensors, "fusion": cfg.model.fusion,
        "params": int(params), "command": command, "seed": cfg.seed, "epochs_trained": int(history[-1]["epoch"]),
        "max_epochs": cfg.epochs, "patience": cfg.patience, "init_from": (Path(cfg.init_from).parent.name if cfg.init_from.endswith(".pt") else cfg.init_from) if cfg.init_from else "",
        "best_epoch": ck["epoch"], "train_seconds": round(seconds, 1), "max_train_windows": cfg.max_train_windows,
        "data": {"root": data.root, "benchmark": asdict(PROTOCOL) if data.root == "protocol" else None, "train_orientation": data.train_orientation,
                 "val_orientation": data.eval_orientation, "remove_gravity": data.remove_gravity, "decoupled": data.decoupled,
                 "augment": data.augment.__dict__},
        "validation": {k: v for k, v in best.items() if k not in ("epoch", "seconds")},
    }


def _epochs(record: dict) -> str:
    """Epochs trained and, in brackets, the best epoch of an index record."""
    return f"{record['epochs_trained']} ({record['best_epoch']})"


def write_controls(controls: dict) -> None:
    """The report beside :data:`CONTROLS`: each control's validation error against the shipped run it repeats
    with one change (its reference) and against its backbone's Base."""
    from mario_fg.nets.registry import base_model, shipped_index

    shipped = shipped_index()
    commands = sorted({r["command"] for r in controls["models"].values()})
    lines = [
        "# Training controls: where the fused networks' validation gain over Base comes from",
        "",
        "Each control repeats a shipped run (its reference) with the same plan, start, budget and seed and one change:",
        "",
        "* `-decoupled` (the content control): every input stream but the primary IMU is taken from the window half the",
        "  dataset away (`DataConfig.decoupled`, in training and validation), so the extra streams keep their statistics",
        "  and the fusion its parameters, but their content is gone. As good as its reference: the gain is not the sensors.",
        "* `-nostop` (the stopping-rule control): Base-ft trained for every epoch of the budget, not stopped by patience.",
        "",
        f"Commands: {'; '.join(f'`{c}`' for c in commands)} (training seed {SEED}, data `protocol`). Validation error",
        "(m for displacement backbones, m/s for velocity ones) at the best epoch, on the protocol's validation split;",
        "epochs trained (best epoch).",
        "",
        "| control | reference | epochs | reference epochs | Base | Base error | reference error | control error | control vs Base | reference vs Base |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in sorted(controls["models"].items()):
        ref = name.removesuffix("-decoupled").removesuffix("-nostop")
        base = base_model(r["arch"])
        key = next(k for k in r["validation"] if k.startswith("err_norm"))
        b, a, c = shipped[base]["validation"][key], shipped[ref]["validation"][key], r["validation"][key]
        lines.append(f"| {name} | {ref} | {_epochs(r)} | {_epochs(shipped[ref])} | {base} | {b:.4f} | {a:.4f} | {c:.4f} | "
                     f"{100 * (c / b - 1):+.1f} % | {100 * (a / b - 1):+.1f} % |")
    write_text_atomic(CONTROLS.with_suffix(".md"), "\n".join(lines) + "\n")


def write_readme(index: dict) -> None:
    """mario_fg/weights/README.md: one table row per shipped model, from index.json
    (``python -c "import json, train_shipped as t; t.write_readme(json.load(open(t.WEIGHTS / 'index.json')))"`` from scripts/)."""
    lines = [
        "# Shipped weights",
        "",
        "Trained by `scripts/train_shipped.py` (exact command, seed, data, budget and full per-epoch history in",
        "index.json and in each checkpoint), training seed 0, CPU, 1 thread. Two generations:",
        "",
        "* data `protocol`: the benchmark protocol (`mario_fg.sim.benchmark.PROTOCOL`: 30 training / 6 validation /",
        "  10 test people x 2 x 300 s, varied leg length, device fit and sensor errors); validation inputs on the",
        "  primary-IMU-only attitude (`imu`); gated fusion started from the backbone's trained Base (`init from`),",
        "  then Base's budget (max epochs, windows per epoch, patience: `BUDGET`); one loss throughout (`mse+sigma`);",
        f"  the pose sets load `{FUSED_POSENET}` frozen. Best epoch 0 = the Base start was never beaten on validation (the gate learned nothing useful).",
        "* data `sim-10x2x150`: the older models (10 subjects x 2 x 150 s, splits 6/2/2, benchmark seed 0; validation",
        "  on the mario_fg.orient attitude; mid fusion; v1 PoseNet; MSE then NLL). Kept until retrained.",
        "",
        "Each backbone's Base in the pipeline and the ablation is `<arch>-base-ft` (`mario_fg.nets.registry.base_model`):",
        "`<arch>-base` continued with the fused sets' second stage, so that Base has their training budget.",
        "",
        "\"train s\" is wall time on a shared machine (several jobs per core).",
        "",
        "| name | data | fusion | init from | gravity removed | params (trainable) | epochs (best) | train s | validation at the best epoch |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in sorted(index["models"].items()):
        keys = ("mpjpe_mm", "stance_f1", "foot_vel_rmse_m_s") if r["arch"] == "posenet" else [k for k in r["validation"] if k.startswith(("err_norm", "target_norm"))]
        val = ", ".join(f"{k}={r['validation'][k]:.3g}" for k in keys if k in r["validation"])
        fusion = r["fusion"] if r["sensors"] != "base" else "-"
        data = r["data"].get("root") or "sim-10x2x150"
        lines.append(f"| {name} | {data} | {fusion} | {r.get('init_from') or '-'} | {'yes' if r['data']['remove_gravity'] else 'no'} | {r['params']} | "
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
    train = load_split(data, "train", data.train_orientation, progress=not args.quiet)
    val = load_split(data, "val", data.eval_orientation, progress=not args.quiet)
    index_file = WEIGHTS / "index.json"
    command = "python scripts/train_shipped.py " + " ".join(sys.argv[1:])
    for name in args.models:
        plan = PLAN[name]
        budget = BUDGET[plan.arch]
        run_dir = Path(args.runs) / name
        posenet = FUSED_POSENET if "pose" in SENSOR_SETS[plan.sensors] else ""
        init = trained(Path(args.runs), f"{plan.arch}-base", f"{plan.arch}-base") if plan.sensors != "base" or "-base-ft" in name else ""
        model = ModelConfig(arch=plan.arch, sensors=plan.sensors, fusion=plan.fusion)
        warm = bool(init) and plan.fusion == "gated" and plan.remove_gravity
        cfg = TrainConfig(model=model, data=replace(data, remove_gravity=plan.remove_gravity, val_stride=budget.val_stride, decoupled=plan.decoupled), out=str(run_dir),
                          epochs=budget.epochs, batch_size=budget.batch, lr=budget.lr * (WARM_LR_SCALE if warm else 1.0), loss="mse+sigma", seed=SEED, device="cpu",
                          posenet=posenet, threads=args.threads, max_train_windows=budget.windows, progress=not args.quiet,
                          patience=budget.patience if plan.patience is None else plan.patience, train_eval_windows=TRAIN_EVAL_WINDOWS, init_from=init if warm else "")
        run_training(cfg, train, val)
        record = run_record(name, run_dir, cfg, command, shipped=not plan.control)
        target = CONTROLS if plan.control else index_file
        with open(Path(args.runs) / "index.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            index = json.loads(target.read_text()) if target.exists() else {"models": {}}
            index["models"][name] = record
            write_text_atomic(target, json.dumps(index, indent=2) + "\n")
            if plan.control:
                write_controls(index)
            else:
                write_readme(index)
        print(f"{'recorded' if plan.control else 'shipped'} {name}: {record['validation']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
