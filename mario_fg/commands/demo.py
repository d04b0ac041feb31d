"""``mario-fg demo``: simulate the default recording, run the estimators, print metrics, plot.

Estimators: strapdown, the classical graph (base, +baro, +all), the shipped networks
integrated the paper's way (``network``) and the IMU-only TLIO's displacements as factors in
the graph with every analytic factor (``graph-fused``).

The main job on the built-in default (no downloads): a simulated walk with dual IMUs,
magnetometer and barometer; each estimator is evaluated against the simulated truth. Outputs
go to ``--out`` (default ``mario_fg_demo/``): the recording, one TUM file per estimator,
``metrics.json`` and ``trajectories.png``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mario_fg.atomic import atomic_path, write_text_atomic
from mario_fg.commands.options import declare_paths, float_in, non_negative_int
from mario_fg.data.h5format import save_recording
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory, write_tum
from mario_fg.eval.association import aligned_to
from mario_fg.eval.metrics import Evaluation, evaluate_trajectories
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sim.config import SCENARIOS

DEMO_DURATION_S = float_in(10.0, 3600.0, "s")
"""Simulated seconds the demo accepts (argparse type)."""
DEMO_RUNS: tuple[tuple[str, str, str, str], ...] = (
    ("strapdown", "strapdown", "base", ""),
    ("classical base", "classical", "base", ""),
    ("classical +baro", "classical", "baro", ""),
    ("classical +all", "classical", "all", ""),
    ("network TLIO base", "network", "base", "tlio"),
    ("network TLIO +all", "network", "all", "tlio"),
    ("network EqNIO base", "network", "base", "eqnio"),
    ("graph-fused TLIO +all", "graph-fused", "all", "tlio"),
)
"""(label, method, sensor set, backbone) of every estimator the demo runs; networks use the
shipped weights, attitude from the primary IMU (gyro + accelerometer)."""


def metrics_table(rows: dict[str, Evaluation]) -> str:
    """One line per estimator: ATE (H, V), RTE-5s, RTE-1s (means), drift, rotation RMSE."""
    w = max([len("estimator"), *map(len, rows)])
    head = f"{'estimator':<{w}} {'ATE (H, V) m':>22} {'RTE-5s m':>9} {'RTE-1s m':>9} {'drift %':>8} {'rot deg':>8}"
    lines = [head, "-" * len(head)]
    for label, ev in rows.items():
        m = ev.metrics
        ate = f"{m['ate']:.2f} ({m['ate_h']:.2f}, {m['ate_v']:.2f})"
        lines.append(f"{label:<{w}} {ate:>22} {m['rte_5s']:>9.3f} {m['rte_1s']:>9.3f} {m['drift_pct']:>8.2f} {m['rot_rmse_deg']:>8.2f}")
    return "\n".join(lines)


def plot_trajectories(path: Path, gt: Trajectory, estimates: dict[str, Trajectory]) -> None:
    """Top-down view and altitude over time of the truth and every estimate (PNG, atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1.2, 1]})
    ax_xy.plot(gt.p[:, 0], gt.p[:, 1], "k-", lw=2, label="ground truth")
    ax_z.plot(gt.t, gt.p[:, 2], "k-", lw=2, label="ground truth")
    span = max(float(np.ptp(gt.p[:, :2], axis=0).max()), 1.0)
    centre = gt.p[:, :2].mean(axis=0)
    for label, traj in estimates.items():
        ax_xy.plot(traj.p[:, 0], traj.p[:, 1], lw=1, label=label)
        ax_z.plot(traj.t, traj.p[:, 2], lw=1, label=label)
    ax_xy.set_xlim(centre[0] - span, centre[0] + span)
    ax_xy.set_ylim(centre[1] - span, centre[1] + span)
    ax_xy.set_aspect("equal")
    ax_xy.set(xlabel="x (m)", ylabel="y (m)", title="top view (W, Z up)")
    z = gt.p[:, 2]
    ax_z.set_ylim(float(z.min()) - 2.0, float(z.max()) + 2.0)
    ax_z.set(xlabel="time (s)", ylabel="altitude z (m)", title="altitude")
    ax_xy.legend(loc="best", fontsize=8)
    ax_xy.grid(alpha=0.3)
    ax_z.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from mario_fg.sim import default_recording

    out = Path(args.out)
    t0 = time.perf_counter()
    rec = default_recording(duration=args.duration, seed=args.seed, scenario=args.scenario)
    save_recording(rec, out / "demo.h5")
    print(f"simulated {rec.duration:.0f} s '{args.scenario}' recording (seed {args.seed}) in {time.perf_counter() - t0:.1f} s -> {out / 'demo.h5'}")
    gt = ground_truth_trajectory(rec.ground_truth)
    rows: dict[str, Evaluation] = {}
    estimates: dict[str, Trajectory] = {}
    align = "none" if args.init_from_truth else "yaw"
    for label, method, sensors, backbone in DEMO_RUNS:
        t1 = time.perf_counter()
        spec = EstimatorSpec(method, sensors, backbone or "tlio", init_from_truth=args.init_from_truth)
        traj = estimate(rec, spec).trajectory
        rows[label] = evaluate_trajectories(traj, gt, align=align)
        estimates[label] = aligned_to(traj, gt, align)
        write_tum(out / f"{label.replace(' ', '_').replace('+', '')}.tum", traj)
        print(f"  {label:<18} {time.perf_counter() - t1:6.1f} s")
    start = "the true initial state, no alignment (benchmark protocol)" if args.init_from_truth else (
        "the primary IMU (no ground truth read); scored after yaw + translation alignment (--init-from-truth: benchmark protocol)"
    )
    print(f"\nstart state from {start}")
    print(metrics_table(rows))
    payload = {label: ev.to_json() for label, ev in rows.items()}
    payload["_source"] = {"command": "mario-fg demo" + (" --init-from-truth" if args.init_from_truth else ""), "scenario": args.scenario,
                          "duration_s": args.duration, "seed": args.seed, "alignment": align}
    write_text_atomic(out / "metrics.json", json.dumps(payload, indent=2) + "\n")
    if not args.no_plot:
        plot_trajectories(out / "trajectories.png", gt, estimates)
        print(f"\nfigure: {out / 'trajectories.png'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="simulate the default recording, run the estimators, print metrics, plot")
    p.add_argument("--out", default="mario_fg_demo", help="output folder (default: mario_fg_demo)")
    p.add_argument("--duration", type=DEMO_DURATION_S, default=60.0, help="simulated seconds, 10-3600 (default: 60)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="simulation seed (default: 0)")
    p.add_argument("--scenario", choices=SCENARIOS, default="walk", help="simulated scenario (default: walk)")
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    declare_paths(p, folders=("out",))
    p.add_argument("--init-from-truth", action="store_true",
                   help="benchmark protocol: every estimator starts from the true initial state and is scored without alignment")
    p.set_defaults(func=run)
