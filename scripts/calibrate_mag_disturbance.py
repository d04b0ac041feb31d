"""Measure the magnetometer's heading error along the path -> results/mag_disturbance.{md,json}.

On the benchmark protocol's ``train`` split, every magnetometer sample is corrected with the
recording's true hard and soft iron and turned into W with the true attitude; its horizontal
azimuth minus the Earth field's azimuth is the heading error the indoor disturbances cause.
Samples within ``INLIER_DEG`` of north stand for what the field gate and the robust kernel
leave in the graph. Reported: the error's correlation over horizontal path and over time in
place, the std of its mean over grid cells of ``--cell-m`` (``mag_disturbance_sigma_rad``)
and the scatter inside a cell (``mag_white_sigma_rad``); ``graph.mag_disturbance`` uses them.

    python scripts/calibrate_mag_disturbance.py --split train
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import provenance

from mario_fg.atomic import write_report
from mario_fg.data.h5format import load_recording
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval.association import interpolate
from mario_fg.geometry import rotation_from_wxyz
from mario_fg.graph.config import GraphConfig
from mario_fg.graph.mag_disturbance import place_cells
from mario_fg.train.dataset import DataConfig, benchmark_root, split_files

INLIER_DEG = 20.0
PATH_LAGS_M = (0.25, 0.5, 1.0, 2.0, 3.0, 5.0)
STILL_LAG_S, STILL_MAX_PATH_M = 20.0, 0.3


def heading_errors(path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), true positions (n,3) and horizontal path (m) in W, and the disturbance heading
    error (rad) of each magnetometer sample."""
    rec = load_recording(path)
    err = rec.metadata["sensor_errors"]["mag0"]
    mag = rec.mag
    truth = interpolate(ground_truth_trajectory(rec.ground_truth), np.clip(mag.t, rec.ground_truth.t[0], rec.ground_truth.t[-1]))
    m_S = np.linalg.solve(np.array(err["soft_iron"]), (mag.field - np.array(err["hard_iron_ut"])).T).T
    m_W = rotation_from_wxyz(truth.q).apply(m_S @ mag.T_B_S[:3, :3].T)
    earth = np.array(rec.metadata["site"]["field_w_ut"])
    d = np.angle(np.exp(1j * (np.arctan2(m_W[:, 1], m_W[:, 0]) - np.arctan2(earth[1], earth[0]))))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(truth.p[:, :2], axis=0), axis=1))])
    return mag.t, truth.p, s, d


def _corr(pairs: list[np.ndarray]) -> tuple[float, int]:
    c = np.concatenate(pairs, axis=1)
    c = c[:, np.isfinite(c).all(axis=0)]
    return (float(np.corrcoef(c)[0, 1]) if c.shape[1] > 2 else float("nan")), int(c.shape[1])


def statistics(recs: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], cell_m: float) -> dict:
    """Correlations and statistics over the cells of ``graph.mag_disturbance.place_cells`` (at the
    true positions) of the inlier heading errors (deg where named so)."""
    inlier = [np.where(np.abs(d) < np.radians(INLIER_DEG), d, np.nan) for *_, d in recs]
    every = np.concatenate([d for *_, d in recs])
    kept = np.concatenate(inlier)
    kept = kept[np.isfinite(kept)]
    out: dict = {"samples": int(len(every)), "inlier_fraction": float(len(kept) / len(every)),
                 "inlier_std_deg": float(np.degrees(kept.std())), "path_corr": {}}
    for lag in PATH_LAGS_M:
        pairs = []
        for (_, _, s, _), d in zip(recs, inlier):
            j = np.searchsorted(s, s + lag)
            ok = j < len(s)
            pairs.append(np.stack([d[ok], d[j[ok]]]))
        out["path_corr"][f"{lag:g}"] = _corr(pairs)[0]
    pairs = []
    for (t, _, s, _), d in zip(recs, inlier):
        j = np.searchsorted(t, t + STILL_LAG_S)
        ok = j < len(t)
        a, b = np.flatnonzero(ok), j[ok]
        still = s[b] - s[a] < STILL_MAX_PATH_M
        pairs.append(np.stack([d[a[still]], d[b[still]]]))
    out["still_corr"], out["still_pairs"] = _corr(pairs)
    within, means = [], []
    for (t, p, _, _), d in zip(recs, inlier):
        cell = place_cells(t, p, cell_m)
        for c in np.unique(cell):
            x = d[cell == c]
            x = x[np.isfinite(x)]
            if len(x) >= 3:
                within.append(x - x.mean())
                means.append(x.mean())
    out["cell_m"] = cell_m
    out["cells"] = len(means)
    out["cell_mean_std_rad"] = float(np.std(means))
    out["within_cell_std_rad"] = float(np.concatenate(within).std())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="train", choices=("train", "val"))
    parser.add_argument("--cell-m", type=float, default=GraphConfig.mag_cell_m)
    parser.add_argument("--out", default="results/mag_disturbance")
    a = parser.parse_args()
    root = benchmark_root(DataConfig(root="protocol"))
    files = split_files(root, a.split)
    st = statistics([heading_errors(f) for f in files], a.cell_m)
    cfg = GraphConfig()
    data = f"benchmark protocol ({root.name}) '{a.split}' split, {len(files)} recordings; true pose and true hard/soft iron"
    payload = {"_source": provenance(data=data, seed="protocol"), **st}
    lines = [
        "# Magnetometer heading error along the path",
        "",
        f"Command: `python scripts/calibrate_mag_disturbance.py --split {a.split} --cell-m {a.cell_m:g}`. Data: {data}.",
        "",
        f"{st['samples']} samples; {100 * st['inlier_fraction']:.1f} % within {INLIER_DEG:g} deg of north "
        f"(the rest is what the field gate and the Cauchy kernel are for), std {st['inlier_std_deg']:.2f} deg.",
        "",
        "| horizontal path between samples (m) | " + " | ".join(st["path_corr"]) + " |",
        "|---|" + "---|" * len(st["path_corr"]),
        "| correlation of the heading error | " + " | ".join(f"{c:.3f}" for c in st["path_corr"].values()) + " |",
        "",
        f"In place (under {STILL_MAX_PATH_M:g} m of path in {STILL_LAG_S:g} s, {st['still_pairs']} pairs): "
        f"correlation {st['still_corr']:.3f}: the error follows the place, not the time.",
        "",
        f"Grid cells of {a.cell_m:g} m at the 1-s mean positions ({st['cells']} with >= 3 samples): std of the cell means "
        f"**{st['cell_mean_std_rad']:.4f} rad** ({np.degrees(st['cell_mean_std_rad']):.2f} deg), scatter inside a cell "
        f"**{st['within_cell_std_rad']:.4f} rad** ({np.degrees(st['within_cell_std_rad']):.2f} deg).",
        f"GraphConfig: mag_cell_m {cfg.mag_cell_m:g}, mag_disturbance_sigma_rad {cfg.mag_disturbance_sigma_rad:g}, "
        f"mag_white_sigma_rad {cfg.mag_white_sigma_rad:g} (the white part also covers the tilt error of the estimated attitude).",
    ]
    write_report(a.out, payload, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
