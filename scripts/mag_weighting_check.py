"""Compare the magnetometer weighting and gyro bias walk settings on recordings -> JSON + Markdown.

Variants (``GraphConfig`` fields): ``per-sample`` (independent 10-Hz samples, gyro bias walk x5:
the settings before 2026-12-18), ``cells`` (place-weighted rows only), ``walk1`` (gyro bias walk
at the recording's spec only) and ``default`` (both: today's defaults). Benchmark protocol (true
start state, no alignment), through ``mario_fg.pipeline.estimate``. Recordings are files or
``seed:N`` (a fresh 5-min ``mixed`` simulation of seed N, as ``mario-fg simulate``).

    python scripts/mag_weighting_check.py seed:770008 seed:770012 --method graph-fused --out results/mag_weighting_dev
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import numpy as np
from _common import load_or_simulate, provenance, score

from mario_fg.atomic import write_report
from mario_fg.graph.config import CLASSICAL, GraphConfig
from mario_fg.pipeline import EstimatorSpec, estimate

VARIANTS = {
    "per-sample": dict(mag_cell_m=None, gyro_bias_walk_factor=1.0),
    "cells": dict(gyro_bias_walk_factor=1.0),
    "walk1": dict(mag_cell_m=None),
    "default": {},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+")
    parser.add_argument("--method", default="graph-fused")
    parser.add_argument("--backbone", default="tlio")
    parser.add_argument("--sensors", default="all")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--out", default="results/mag_weighting_check")
    a = parser.parse_args()
    base = CLASSICAL if a.method == "classical" else GraphConfig()
    rows = []
    for name in a.recordings:
        rec = load_or_simulate(name)
        for label in a.variants:
            spec = EstimatorSpec(method=a.method, backbone=a.backbone, sensors=a.sensors, init_from_truth=True,
                                 graph=dataclasses.replace(base, **VARIANTS[label]))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m = score(estimate(rec, spec).trajectory, rec)
            rows.append({"recording": name, "variant": label, **{k: m[k] for k in ("ate", "ate_v", "heading_rmse_deg")}})
            print(rows[-1], flush=True)
    total = {v: float(np.sum([r["ate"] for r in rows if r["variant"] == v])) for v in a.variants}
    lines = [f"# Magnetometer weighting check ({a.method} {a.backbone} +{a.sensors})", "",
             f"Command: `python scripts/mag_weighting_check.py {' '.join(a.recordings)} --method {a.method} --backbone {a.backbone} "
             f"--sensors {a.sensors}`. Benchmark protocol (true start, no alignment). ATE m / heading RMSE deg.", "",
             "| recording | " + " | ".join(a.variants) + " |", "|---|" + "---|" * len(a.variants)]
    for name in a.recordings:
        cells = [next(r for r in rows if r["recording"] == name and r["variant"] == v) for v in a.variants]
        lines.append(f"| {name} | " + " | ".join(f"{c['ate']:.2f} / {c['heading_rmse_deg']:.2f}" for c in cells) + " |")
    lines.append("| sum of ATE | " + " | ".join(f"{total[v]:.2f}" for v in a.variants) + " |")
    payload = {"_source": provenance(data=", ".join(a.recordings), seed="per recording"), "rows": rows, "ate_sum": total}
    write_report(a.out, payload, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
