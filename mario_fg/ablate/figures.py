"""The ablation's figures: RTE-5s CDFs per backbone and trajectories (base vs +pose vs +all)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mario_fg.ablate.runner import GridResult
from mario_fg.atomic import atomic_path
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import rte_cdf

TRAJECTORY_SETS = ("base", "pose", "all")


def _save(fig, path: Path) -> str:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return str(path)


def rte_cdf_figures(grid: GridResult, folder: str | Path) -> list[str]:
    """One figure per backbone: a panel per variant, the CDF of RTE-5s windows pooled over sequences per sensor set."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(dict.fromkeys(v for v, _, _ in grid.table1))
    written = []
    for b in dict.fromkeys(b for _, b, _ in grid.table1):
        fig, axes = plt.subplots(1, len(variants), figsize=(4.2 * len(variants), 3.6), squeeze=False, sharey=True)
        for ax, v in zip(axes[0], variants):
            for (cv, cb, s), job in grid.table1.items():
                if (cv, cb) != (v, b):
                    continue
                errs = [np.asarray(r["rte_5s_errors"]) for r in grid.results[job.key] if r.get("status") == "ok"]
                if errs:
                    e, f = rte_cdf(np.concatenate(errs))
                    ax.plot(e, f, label=f"{s} (n={len(errs)})")
            ax.set_title(f"{b} {v}")
            ax.set_xlabel("RTE-5s window error (m)")
            ax.set_xlim(left=0)
            ax.grid(alpha=0.3)
            if ax.lines:
                ax.legend(fontsize=7)
        axes[0][0].set_ylabel("fraction of windows")
        fig.tight_layout()
        written.append(_save(fig, Path(folder) / f"ablation_rte5s_cdf_{b}.png"))
        plt.close(fig)
    return written


def trajectory_figures(grid: GridResult, folder: str | Path, aligned: bool = False) -> list[str]:
    """One figure per variant on the first test sequence: top view, a panel per backbone, truth and base / +pose / +all,
    as scored (``aligned``: after the yaw + translation alignment of a sensor start)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seq = grid.sequences[0]
    gt = ground_truth_trajectory(seq.load().ground_truth)
    backbones = list(dict.fromkeys(b for _, b, _ in grid.table1))
    written = []
    for v in dict.fromkeys(v for v, _, _ in grid.table1):
        fig, axes = plt.subplots(1, len(backbones), figsize=(4.0 * len(backbones), 4.0), squeeze=False)
        for ax, b in zip(axes[0], backbones):
            ax.plot(gt.p[:, 0], gt.p[:, 1], "k-", lw=1.5, label="truth")
            for s in TRAJECTORY_SETS:
                job = grid.table1.get((v, b, s))
                r = grid.results[job.key][0] if job else {}
                if r.get("status") == "ok" and "trajectory" in r:
                    p = np.asarray(r["trajectory"]["p"])
                    ax.plot(p[:, 0], p[:, 1], lw=1, label=f"{s} (ATE {r['metrics']['ate']:.1f} m)")
            ax.set_title(f"{b} {v}")
            ax.set_xlabel("x (m)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        axes[0][0].set_ylabel("y (m)")
        span = f"first {seq.duration:g} s" if seq.duration else "whole recording"
        fig.suptitle(f"{seq.name}, {span}, top view (W, {'yaw-aligned' if aligned else 'no alignment'})", fontsize=9)
        fig.tight_layout()
        written.append(_save(fig, Path(folder) / f"ablation_trajectories_{v}.png"))
        plt.close(fig)
    return written
