"""Trajectories from the shipped networks on held-out simulated recordings vs IMU integration.

    python scripts/net_eval.py [--models tlio-base ...] [--split test] [--orientation orient]

Per test recording (subjects unseen in training), the network's outputs are integrated with
the *estimated* attitude (``--orientation``, default the mario_fg.orient smoother, anchored to
the true first attitude), from the true initial position:
* TLIO / EqNIO: consecutive 1 s windows, p_{k+1} = p_k + R_z(theta_k) d_k (evaluated at 1 Hz);
* RoNIN: velocity every 0.1 s, v_W = R_z(theta) v_H, Euler-integrated;
* AirIO: body velocity every 9 samples (45 ms), v_W = R v_B, Euler-integrated.
Baselines on the same instants: strapdown integration of the primary IMU from the true initial
state (mario_fg.estimate.strapdown), and "stand still" (the initial position throughout).
ATE = sqrt(mean |p_hat - p|^2), m, no alignment. Writes results/nets_eval_<orientation>.json / .md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_shipped import DATA

from mario_fg.data.h5format import load_recording
from mario_fg.data.resample import resample
from mario_fg.estimate.strapdown import strapdown
from mario_fg.eval.metrics import ate as ate_hv
from mario_fg.geometry import heading, rot_z
from mario_fg.nets.models import SENSOR_SETS
from mario_fg.nets.registry import list_models, load_checkpoint, load_model
from mario_fg.train.dataset import benchmark_root, cached_streams, split_files
from mario_fg.train.features import AIRIO_STEP, Streams, window


@torch.no_grad()
def run_windows(model: torch.nn.Module, st: Streams, arch: str, sensors: str, starts: list[int], length: int) -> np.ndarray:
    keys = SENSOR_SETS[sensors]
    outs = []
    for i in range(0, len(starts), 64):
        xs = [window(st, arch, s, length, DATA.remove_gravity)[0] for s in starts[i : i + 64]]
        batch = {k: torch.from_numpy(np.stack([x[k] for x in xs])) for k in keys}
        outs.append(model(batch)["mean"].numpy())
    return np.concatenate(outs)


def integrate(model: torch.nn.Module, st: Streams, arch: str, sensors: str) -> tuple[np.ndarray, np.ndarray]:
    """(sample indices, estimated positions there) from the network's outputs."""
    n = len(st)
    if arch in ("tlio", "eqnio"):
        starts = list(range(1, n - 199, 200))
        d = run_windows(model, st, arch, sensors, starts, 200)
        ref = np.array(starts) - 1
        steps = np.einsum("kij,kj->ki", rot_z(heading(st.R[ref])), d)
        idx = np.append(ref, ref[-1] + 200)
    elif arch == "ronin":
        starts = list(range(0, n - 199, 20))
        v = run_windows(model, st, arch, sensors, starts, 200)
        idx = np.array(starts) + 199
        steps = np.einsum("kij,kj->ki", rot_z(heading(st.R[idx])), v)[:-1] * 0.1
    else:
        starts = list(range(0, n - 999, 112 * AIRIO_STEP))
        v = run_windows(model, st, arch, sensors, starts, 1000).reshape(-1, 3)
        idx = (np.array(starts)[:, None] + AIRIO_STEP * np.arange(112)[None]).reshape(-1)
        steps = np.einsum("kij,kj->ki", st.R[idx], v)[:-1] * AIRIO_STEP / 200.0
    p = st.p[idx[0]] + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    return idx, p


def ate(p_hat: np.ndarray, p: np.ndarray) -> float:
    return float(ate_hv(p_hat, p)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="*", default=None)
    ap.add_argument("--split", default="test")
    ap.add_argument("--orientation", default="orient", choices=("orient", "gyro", "gt"))
    ap.add_argument("--out", default="", help="default results/nets_eval_<orientation>.json (and .md)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    names = args.models or [m for m in list_models() if m != "posenet"]
    root = benchmark_root(DATA)
    files = split_files(root, args.split)
    per_rec = []
    for f in files:
        st = cached_streams(f, args.orientation, DATA.resolved_cache())
        rec = load_recording(f)
        t = resample(rec, 200.0).t
        sd = strapdown(rec)
        p_sd = np.column_stack([np.interp(t, sd.t, sd.p[:, k]) for k in range(3)])
        row = {"file": f.name, "duration_s": round(len(st) / 200.0, 1), "path_length_m": float(np.linalg.norm(np.diff(st.p, axis=0), axis=1).sum()), "models": {}}
        for name in names:
            cfg = load_checkpoint(name)["config"]["model"]
            idx, p_hat = integrate(load_model(name), st, cfg["arch"], cfg["sensors"])
            row["models"][name] = {"ate_m": ate(p_hat, st.p[idx]), "strapdown_ate_m": ate(p_sd[idx], st.p[idx]),
                                   "stand_still_ate_m": ate(np.repeat(st.p[idx[:1]], len(idx), 0), st.p[idx])}
        per_rec.append(row)
        print(f.name, {k: round(v["ate_m"], 3) for k, v in row["models"].items()}, flush=True)
    summary = {}
    for name in names:
        summary[name] = {k: float(np.mean([r["models"][name][k] for r in per_rec])) for k in ("ate_m", "strapdown_ate_m", "stand_still_ate_m")}
    out = {"command": "python scripts/net_eval.py " + " ".join(sys.argv[1:]), "split": args.split, "orientation": args.orientation,
           "alignment": "none (true initial state)", "mean_over_recordings": summary, "recordings": per_rec}
    path = Path(args.out or f"results/nets_eval_{args.orientation}.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    lines = [
        f"# Network trajectories on the {args.split} split, attitude from `{args.orientation}`",
        "",
        f"Generated by `{out['command']}`. {len(per_rec)} recordings of {per_rec[0]['duration_s']:.0f} s (subjects unseen in",
        "training); ATE in m, no alignment, from the true initial state; mean over recordings.",
        "",
        "| model | ATE | " + " | ".join(r["file"].removesuffix(".h5") for r in per_rec) + " |",
        "|---|---|" + "---|" * len(per_rec),
    ]
    for name, s in summary.items():
        lines.append(f"| {name} | {s['ate_m']:.2f} | " + " | ".join(f"{r['models'][name]['ate_m']:.2f}" for r in per_rec) + " |")
    first = names[0]
    for label, key in (("strapdown (IMU integration)", "strapdown_ate_m"), ("stand still", "stand_still_ate_m")):
        lines.append(f"| {label} | {summary[first][key]:.2f} | " + " | ".join(f"{r['models'][first][key]:.2f}" for r in per_rec) + " |")
    lines.append("")
    path.with_suffix(".md").write_text("\n".join(lines))
    for name, s in summary.items():
        print(f"{name:14s} ATE {s['ate_m']:.3f} m  strapdown {s['strapdown_ate_m']:.1f} m  stand still {s['stand_still_ate_m']:.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
