"""Cost of every network: parameters, FLOPs per inference, CPU throughput batched and streaming.

    python scripts/net_cost.py [--threads 1] [--out results/nets_cost.json]

One inference = one window (TLIO / EqNIO / RoNIN 200 samples, AirIO 1000, PoseNet 200) with
the shipped sizes (ModelConfig defaults). FLOPs from torch.utils.flop_counter.FlopCounterMode
(counts 2 FLOPs per multiply-accumulate of matmuls, convolutions and attention; recurrent
cells are counted through the matmuls they dispatch, except torch's fused CPU LSTM, whose
gate matmuls 2 * 4h(in + h) per step, layer and direction are added analytically; element-wise
ops are not counted).
Parameters exclude nothing (a fused model's frozen PoseNet is counted, and listed apart).
Batched: batch of 64 windows; streaming: one window at a time (batch 1), both on this CPU.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

from mario_fg.nets.models import (
    ARCHS,
    SENSOR_SETS,
    ModelConfig,
    build_model,
    posenet_submodule,
    stream_channels,
)
from mario_fg.train.config import WINDOWS


def inputs(arch: str, sensors: str, batch: int) -> dict[str, torch.Tensor]:
    n = WINDOWS[arch][0]
    ch = stream_channels(arch)
    keys = ("pose",) if arch == "posenet" else SENSOR_SETS[sensors]
    return {k: torch.randn(batch, ch[k], n) for k in keys}


def lstm_flops(model: torch.nn.Module, length: int) -> int:
    """Matmul FLOPs of every nn.LSTM in ``model`` for one sequence of ``length`` steps."""
    total = 0
    for m in model.modules():
        if isinstance(m, torch.nn.LSTM):
            dirs = 2 if m.bidirectional else 1
            for layer in range(m.num_layers):
                cin = m.input_size if layer == 0 else m.hidden_size * dirs
                total += 2 * 4 * m.hidden_size * (cin + m.hidden_size) * length * dirs
    return total


def throughput(model: torch.nn.Module, x: dict[str, torch.Tensor], min_time: float) -> float:
    """Windows per second over at least ``min_time`` s (after one warm-up call)."""
    b = next(iter(x.values())).shape[0]
    with torch.inference_mode():
        model(x)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < min_time:
            model(x)
            n += 1
        return n * b / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--time", type=float, default=1.0, help="seconds per throughput measurement")
    ap.add_argument("--out", default="results/nets_cost.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rows = {}
    combos = [("posenet", "base")] + [(a, s) for a in ARCHS if a != "posenet" for s in SENSOR_SETS]
    for arch, sensors in combos:
        model = build_model(ModelConfig(arch=arch, sensors=sensors)).eval()
        pn = posenet_submodule(model)
        with FlopCounterMode(display=False) as fc, torch.inference_mode():
            model(inputs(arch, sensors, 1))
        name = arch if arch == "posenet" else f"{arch}-{sensors}"
        rows[name] = {
            "window_samples": WINDOWS[arch][0],
            "params": sum(p.numel() for p in model.parameters()),
            "params_frozen_posenet": sum(p.numel() for p in pn.parameters()) if pn is not None else 0,
            "mflops_per_inference": round((fc.get_total_flops() + lstm_flops(model, WINDOWS[arch][0])) / 1e6, 3),
            "batched_64_per_s": round(throughput(model, inputs(arch, sensors, 64), args.time), 1),
            "streaming_per_s": round(throughput(model, inputs(arch, sensors, 1), args.time), 1),
        }
        print(name, rows[name], flush=True)
    out = {
        "command": f"python scripts/net_cost.py --threads {args.threads} --time {args.time}",
        "torch": torch.__version__, "cpu": platform.processor() or platform.machine(), "threads": args.threads,
        "note": "CPU shared with other jobs while measured; FLOPs = 2 x multiply-accumulates",
        "models": rows,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
