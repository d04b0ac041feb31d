"""Overview figure of a simulated recording: path, altitude, leg angles, activities."""

from __future__ import annotations

import os

import numpy as np

from mario_fg.data.recording import Recording
from mario_fg.geometry import rotation_from_wxyz


def leg_angles(joint_rot: np.ndarray) -> dict[str, np.ndarray]:
    """Hip and knee flexion (rad, positive = flexion) of both legs from SMPL-style local rotations (M,9,4)."""
    down = np.array([0.0, -1.0, 0.0])
    out = {}
    for side, base in (("left", 1), ("right", 5)):
        thigh = rotation_from_wxyz(joint_rot[:, base]).apply(down)
        shank = rotation_from_wxyz(joint_rot[:, base + 1]).apply(down)
        out[f"{side}_hip"] = np.arctan2(thigh[:, 2], -thigh[:, 1])
        out[f"{side}_knee"] = np.arctan2(-shank[:, 2], -shank[:, 1])
    return out


def _longest_run_start(t: np.ndarray, mask: np.ndarray, window_s: float) -> float:
    """Start time of a ``window_s`` window centred in the longest run of ``mask`` (else t[0])."""
    if not mask.any():
        return float(t[0])
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    mid = 0.5 * (t[starts[k]] + t[ends[k] - 1])
    return float(max(t[0], mid - 0.5 * window_s))


def plot_recording(rec: Recording, path: str | os.PathLike, window_s: float = 6.0) -> None:
    """Write a 2x2 overview PNG: top-down path by activity, altitude (truth and barometer),
    hip/knee flexion over a walking window, activity timeline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mario_fg.preprocess.baro import pressure_to_altitude

    gt = rec.ground_truth
    names = gt.activity_names
    fig, ax = plt.subplots(2, 2, figsize=(13, 9))
    cmap = plt.get_cmap("tab20")
    step = max(1, len(gt.t) // 20000)
    for k, name in enumerate(names):
        m = gt.activity[::step] == k
        if m.any():
            ax[0, 0].scatter(gt.p[::step][m, 0], gt.p[::step][m, 1], s=1, color=cmap(k), label=name)
    ax[0, 0].set_aspect("equal", adjustable="datalim")
    ax[0, 0].set_xlabel("x [m]")
    ax[0, 0].set_ylabel("y [m]")
    ax[0, 0].set_title("device path (top view), coloured by activity")
    ax[0, 0].legend(markerscale=8, fontsize=7, loc="best")

    site = rec.metadata.get("site", {})
    ax[0, 1].plot(gt.t[::step], gt.p[::step, 2], label="true device height")
    if rec.baro is not None:
        h = pressure_to_altitude(rec.baro.pressure) - site.get("elevation_m", 0.0)
        h -= np.median(h[: max(1, len(h) // 100)]) - gt.p[0, 2]
        ax[0, 1].plot(rec.baro.t, h, lw=0.5, alpha=0.7, label="barometer (ISA), aligned at t0")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("z [m]")
    ax[0, 1].set_title("altitude")
    ax[0, 1].legend(fontsize=8)

    lb = gt.lower_body
    ang = leg_angles(lb.joint_rot)
    act_lb = gt.activity[np.searchsorted(gt.t, lb.t).clip(0, len(gt.t) - 1)]
    walk = names.index("walk") if "walk" in names else 0
    t0 = _longest_run_start(lb.t, act_lb == walk, window_s)
    m = (lb.t >= t0) & (lb.t < t0 + window_s)
    for key, style in (("left_hip", "-"), ("right_hip", "--"), ("left_knee", "-"), ("right_knee", "--")):
        ax[1, 0].plot(lb.t[m], np.rad2deg(ang[key][m]), style, label=key.replace("_", " "))
    ax[1, 0].set_xlabel("t [s]")
    ax[1, 0].set_ylabel("flexion [deg]")
    ax[1, 0].set_title(f"leg angles while walking ({window_s:.0f} s)")
    ax[1, 0].legend(fontsize=8)

    ax[1, 1].plot(gt.t[::step], gt.activity[::step], lw=0.8)
    ax[1, 1].set_yticks(range(len(names)))
    ax[1, 1].set_yticklabels(names, fontsize=8)
    ax[1, 1].set_xlabel("t [s]")
    ax[1, 1].set_title("activity schedule")
    meta = rec.metadata
    fig.suptitle(
        f"simulated '{meta.get('scenario', '?')}' recording, seed {meta.get('seed', '?')}, {rec.duration:.0f} s"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
