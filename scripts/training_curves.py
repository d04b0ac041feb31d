"""Training curves of the shipped networks: the validation metric on training and validation windows per epoch.

    python scripts/training_curves.py [--models tlio-base tlio-all ...] [--out results/training_curves]

Reads the full per-epoch history stored in each shipped checkpoint (``mario_fg/weights/<name>.pt``,
written by ``scripts/train_shipped.py``). The metric is the one the best checkpoint is chosen by
(``train.loop.SELECT_METRIC``: mean displacement-error norm in m for TLIO / EqNIO, mean velocity-error
norm in m/s for AirIO / RoNIN, MPJPE in mm for PoseNet), computed every epoch on the validation
windows and on a fixed, non-augmented set of training windows (``TrainConfig.train_eval_windows``), so
the two curves compare; epoch 0 is the Base model a fused model starts from. Models trained before the
per-epoch training metric existed are skipped. Writes ``<out>.json`` and ``<out>.png``.
"""

from __future__ import annotations

import argparse
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from mario_fg.atomic import write_text_atomic
from mario_fg.nets.registry import list_models, load_checkpoint
from mario_fg.train.loop import SELECT_METRIC


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="*", default=None)
    ap.add_argument("--out", default="results/training_curves")
    args = ap.parse_args()
    curves = {}
    for name in args.models or list_models():
        ck = load_checkpoint(name)
        arch = ck["config"]["model"]["arch"]
        key = SELECT_METRIC[arch]
        hist = ck.get("history", [])
        if not hist or f"train_{key}" not in hist[-1]:
            continue
        curves[name] = {
            "metric": key,
            "epoch": [h["epoch"] for h in hist],
            "train": [h.get(f"train_{key}") for h in hist],
            "val": [h[key] for h in hist],
            "train_loss": [h["train_loss"] for h in hist],
            "best_epoch": int(min(hist, key=lambda h: h[key])["epoch"]),
            "config": {k: ck["config"][k] for k in ("epochs", "max_train_windows", "patience", "init_from", "seed") if k in ck["config"]},
        }
    if not curves:
        print("no shipped model has per-epoch training metrics", file=sys.stderr)
        return 1
    write_text_atomic(f"{args.out}.json", json.dumps({"command": "python scripts/training_curves.py " + " ".join(sys.argv[1:]), "curves": curves}, indent=2) + "\n")
    groups: dict[str, list[str]] = {}
    for name in curves:
        groups.setdefault(name.split("-")[0], []).append(name)
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4), squeeze=False)
    for ax, (arch, names) in zip(axes[0], groups.items()):
        for i, name in enumerate(names):
            c = curves[name]
            color = f"C{i}"
            ax.plot(c["epoch"], c["val"], "-o", color=color, ms=3, label=f"{name} val")
            ax.plot(c["epoch"], c["train"], "--", color=color, label=f"{name} train")
        ax.set_xlabel("epoch (0: the Base start of a fused model)")
        ax.set_ylabel(curves[names[0]]["metric"])
        ax.set_title(arch)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{args.out}.png", dpi=110)
    print(f"wrote {args.out}.json / .png ({len(curves)} models)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
