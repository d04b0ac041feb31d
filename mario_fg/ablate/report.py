"""The ablation's tables (Markdown) and record (JSON) from a :class:`GridResult`.

Tables show mean ± std (ddof 0) over the test sequences, no alignment from the true start (yaw +
translation alignment from the sensor start, ``AblateConfig.init_from_truth``), RTE as the window mean
(paper text); a cell whose job did not run on every sequence says how many it covers.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from mario_fg.ablate.config import AblateConfig
from mario_fg.ablate.jobs import Job, weights_used
from mario_fg.ablate.runner import REFERENCE_MODEL, GridResult
from mario_fg.eval.metrics import Evaluation, aggregate
from mario_fg.nets.registry import base_model, shipped_index

COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("ate", "ATE m", 2), ("ate_h", "ATE-H m", 2), ("ate_v", "ATE-V m", 2),
    ("rte_5s", "RTE-5s m", 3), ("rte_1s", "RTE-1s m", 3), ("drift_pct", "drift %", 1),
)
DIVERGED_FRACTION = 0.5
"""A sequence whose ATE exceeds this fraction of its path length is listed as off in the findings."""
SENSOR_LABEL = {"base": "Base", "pose": "+Pose", "sec-imu": "+sec. IMU", "baro": "+Baro", "mag": "+Mag", "all": "+All"}
ABLATION_LABEL = {
    REFERENCE_MODEL: "mid fusion (the paper's), gravity removed: tlio-all",
    "tlio-all-early": "early concatenation: tlio-all-early",
    "tlio-all-xattn": "mid + cross-attention (pose queries IMU): tlio-all-xattn",
    "tlio-all-gravity": "mid fusion, gravity kept in the accelerometer input: tlio-all-gravity",
}


def evaluations(results: list[dict]) -> list[Evaluation]:
    """The successful per-sequence results as :class:`Evaluation` (NaN for missing metrics)."""
    out = []
    for r in results:
        if r.get("status") == "ok":
            m = {k: math.nan if v is None else float(v) for k, v in r["metrics"].items() if isinstance(v, (int, float)) or v is None}
            out.append(Evaluation(m, "none", r["metrics"]["n_poses"], r["metrics"]["duration_s"], r["metrics"]["path_length_m"],
                                  {"rte_5s": np.asarray(r["rte_5s_errors"])}))
    return out


def cell_summary(results: list[dict]) -> dict:
    """Aggregate of the successful sequences, and the status / reason of the others."""
    evs = evaluations(results)
    bad = [r for r in results if r.get("status") != "ok"]
    return {
        "n_ok": len(evs), "n": len(results), "aggregate": aggregate(evs) if evs else None,
        "ate_max": max((e.metrics["ate"] for e in evs), default=None),
        "ate_per_path_max": max((e.metrics["ate"] / max(e.path_length_m, 1e-9) for e in evs), default=None),
        "status": "ok" if not bad else bad[0].get("status", "pending"), "reason": bad[0].get("reason", "") if bad else "",
    }


def _fmt(summary: dict, key: str, digits: int) -> str:
    if summary["aggregate"] is None:
        return ""
    a = summary["aggregate"][key]
    return "—" if a["mean"] is None else f"{a['mean']:.{digits}f} ± {a['std']:.{digits}f}"


def _status_note(summary: dict) -> str:
    if summary["n_ok"] == summary["n"]:
        return ""
    reason = summary["reason"].replace("|", "/")
    return f"{summary['status']} ({reason})" if summary["n_ok"] == 0 else f"{summary['n_ok']}/{summary['n']} sequences; {summary['status']}: {reason}"


def _max_ate(summary: dict) -> float:
    return summary["ate_max"] if summary.get("ate_max") is not None else 0.0


def _max_ate_per_path(summary: dict) -> float:
    return summary["ate_per_path_max"] if summary.get("ate_per_path_max") is not None else 0.0


def _ate(summary: dict) -> float | None:
    return summary["aggregate"]["ate"]["mean"] if summary["aggregate"] else None


def _metric_row(label: str, summary: dict, extra: str = "") -> str:
    cells = [_fmt(summary, k, d) for k, _, d in COLUMNS]
    note = _status_note(summary)
    if summary["n_ok"] == 0:
        cells = [note] + [""] * (len(cells) - 1)
        note = ""
    return f"| {label} | " + " | ".join(cells) + f" | {extra} | {note} |"


def summarise(grid: GridResult) -> dict:
    """Cell summaries: ``table1[variant][backbone][sensors]`` and ``ablation[model]`` (each with its job)."""
    table1: dict = {}
    for (v, b, s), job in grid.table1.items():
        table1.setdefault(v, {}).setdefault(b, {})[s] = {"job": job.key, **cell_summary(grid.results[job.key])}
    ablation = {m: {"job": job.key, **cell_summary(grid.results[job.key])} for m, job in grid.ablation.items()}
    return {"table1": table1, "ablation": ablation}


def _relative(new: float | None, ref: float | None) -> float | None:
    return None if new is None or ref is None or ref == 0 else 100.0 * (new - ref) / ref


def _change(new: float | None, ref: float | None) -> str:
    r = _relative(new, ref)
    return "" if r is None else f"{r:+.0f} %"


def _against_base(per_b: dict, sensors: str) -> dict[str, float]:
    """Backbone -> ATE change (%) of ``sensors`` against Base, where both ran."""
    out = {}
    for b, cells in per_b.items():
        r = _relative(_ate(cells[sensors]), _ate(cells["base"])) if "base" in cells and sensors in cells else None
        if r is not None:
            out[b] = r
    return out


def findings(summary: dict) -> list[str]:
    """Bullet points answering the issue's questions from the numbers (regenerated with the tables)."""
    out = []
    t1 = summary["table1"]
    for v, per_b in t1.items():
        for sensors, test, goal in (("all", lambda r: r <= -40.0, "the >= 40 % reduction target is met"), ("pose", lambda r: r < 0.0, "+Pose improves")):
            changes = _against_base(per_b, sensors)
            if changes:
                listed = ", ".join(f"{b} {r:+.0f} %" for b, r in changes.items())
                hits = sum(1 for r in changes.values() if test(r))
                out.append(f"**{v}**, ATE of {SENSOR_LABEL[sensors]} against Base: {listed} ({goal} for {hits} of {len(changes)} backbones).")
    for v, per_b in t1.items():
        off = [f"{b} {SENSOR_LABEL[s]} {_max_ate(c):.0f} m" for b, cells in per_b.items() for s, c in cells.items()
               if _max_ate_per_path(c) > DIVERGED_FRACTION]
        if off:
            out.append(f"**{v}**, cells with a sequence whose ATE exceeds {100 * DIVERGED_FRACTION:.0f} % of its path (worst ATE): {', '.join(off)}.")
    graph = [v for v in ("network-fused", "graph-fused", "hybrid") if v in t1]
    for b in t1[graph[0]] if len(graph) > 1 else ():
        ates = {v: _ate(t1[v][b]["all"]) for v in graph if b in t1[v] and "all" in t1[v][b]}
        ates = {v: a for v, a in ates.items() if a is not None}
        if len(ates) > 1:
            order = " < ".join(f"{v} {a:.2f} m" for v, a in sorted(ates.items(), key=lambda kv: kv[1]))
            out.append(f"{b} +All, the graph variants by ATE: {order}.")
    return out


def validation_findings(backbones: list[str]) -> list[str]:
    """The shipped networks' validation error per sensor set (index.json), which bounds what ``network`` can gain."""
    index = shipped_index()
    out = []
    for b in backbones:
        errs = {}
        for s in SENSOR_LABEL:
            v = index.get(base_model(b) if s == "base" else f"{b}-{s}", {}).get("validation", {})
            key = next((k for k in v if k.startswith("err_norm")), None)
            if key:
                errs[s] = (v[key], key.removeprefix("err_norm_"))
        if errs:
            unit = next(iter(errs.values()))[1].replace("_", "/")
            out.append(f"{b} validation error of the shipped networks ({unit}): " + ", ".join(f"{SENSOR_LABEL[s]} {e:.3f}" for s, (e, _) in errs.items()) + ".")
    return out


def _weights_record(jobs: list[Job]) -> dict:
    index = shipped_index()
    names = sorted({n for j in jobs for n in weights_used(j)})
    keep = ("file", "arch", "sensors", "fusion", "command", "seed", "epochs_trained", "best_epoch", "max_train_windows", "data")
    return {n: ({k: index[n][k] for k in keep if k in index[n]} if n in index else None) for n in names}


def _job_record(job: Job, results: list[dict]) -> dict:
    """A job's per-sequence results without the bulky parts; its weights and warnings once."""
    drop = ("rte_5s_errors", "trajectory", "weights", "warnings")
    return {
        "job": asdict(job),
        "weights": next((r["weights"] for r in results if "weights" in r), None),
        "warnings": sorted({w for r in results for w in r.get("warnings", [])}),
        "per_sequence": [{k: v for k, v in r.items() if k not in drop} for r in results],
    }


def uncalibrated(record: dict) -> list[str]:
    """Networks that graph cells used without a ``calibration.json`` entry (fallback variance scale)."""
    names = set()
    for j in record["jobs"].values():
        if j["job"]["method"] != "network" and j["weights"]:
            names |= {n for n, w in j["weights"].items() if "calibration" in w and w["calibration"] is None}
    return sorted(names)


def payload(grid: GridResult, cfg: AblateConfig, command: str, wall_s: float) -> dict:
    """The JSON record: command, config, data, weights, per-sequence metrics of every job, cell summaries, timing."""
    ok = [r for rs in grid.results.values() for r in rs if r.get("status") == "ok"]
    return {
        "command": command,
        "config": {k: v for k, v in asdict(cfg).items() if k not in ("progress",)},
        "sequences": [{"name": s.name, "file": s.path, "duration_s": s.duration} for s in grid.sequences],
        "weights": _weights_record(grid.jobs()),
        "jobs": {j.key: _job_record(j, grid.results[j.key]) for j in grid.jobs()},
        "cells": summarise(grid),
        "timing": {
            "tasks": sum(len(rs) for rs in grid.results.values()), "tasks_ok": len(ok), "computed_this_run": grid.computed,
            "wall_s_this_run": wall_s, "cpu_s_all_ok_tasks": sum(r.get("cpu_s", 0.0) for r in ok),
            "recording_s_all_ok_tasks": sum(r.get("recording_s", 0.0) for r in ok),
            "code_versions": sorted({r.get("code", "?") for r in ok}),
        },
    }


def sequence_lengths(record: dict) -> dict[str, tuple[float, float]]:
    """Sequence name -> (duration s, true path length m), from the first job that scored it."""
    out: dict[str, tuple[float, float]] = {}
    names = [s["name"] for s in record["sequences"]]
    for j in record["jobs"].values():
        for name, r in zip(names, j["per_sequence"]):
            if name not in out and r.get("status") == "ok":
                out[name] = (float(r["metrics"]["duration_s"]), float(r["metrics"]["path_length_m"]))
    return out


def sequence_table(record: dict) -> list[str]:
    """One row per test sequence (duration, path length), and their mean ± std."""
    lengths = sequence_lengths(record)
    lines = ["| sequence | duration s | path length m |", "|---|---|---|"]
    for s in record["sequences"]:
        d, p = lengths.get(s["name"], (math.nan, math.nan))
        lines.append(f"| {s['name']} | {d:.0f} | {p:.1f} |")
    if lengths:
        d, p = np.array(list(lengths.values())).T
        lines.append(f"| mean ± std | {d.mean():.0f} ± {d.std():.0f} | {p.mean():.1f} ± {p.std():.1f} |")
    return lines


def per_recording_tables(record: dict) -> list[str]:
    """Per variant with Base and +All: each sequence's ATE Base -> +All per backbone, how many sequences +All
    improves and the median change (one diverged sequence dominates a mean), then the jobs' solver warnings."""
    names = [s["name"] for s in record["sequences"]]
    jobs = record["jobs"]
    lines: list[str] = []
    for v, per_b in record["cells"]["table1"].items():
        pairs = {b: (jobs[c["base"]["job"]], jobs[c["all"]["job"]]) for b, c in per_b.items() if "base" in c and "all" in c}
        if not pairs:
            continue
        lines += [f"## Per recording: {v} +All against Base (ATE m)", "", "| sequence | " + " | ".join(pairs) + " |", "|---" * (len(pairs) + 1) + "|"]
        changes: dict[str, list[float]] = {b: [] for b in pairs}
        for i, name in enumerate(names):
            row = []
            for b, (jb, ja) in pairs.items():
                rb, ra = jb["per_sequence"][i], ja["per_sequence"][i]
                if rb.get("status") == "ok" and ra.get("status") == "ok":
                    ab, aa = rb["metrics"]["ate"], ra["metrics"]["ate"]
                    changes[b].append(100.0 * (aa / ab - 1.0))
                    row.append(f"{ab:.2f} -> {aa:.2f} ({changes[b][-1]:+.0f} %)")
                else:
                    row.append("-")
            lines.append(f"| {name} | " + " | ".join(row) + " |")
        lines.append("| +All better on | " + " | ".join(f"{sum(c < 0 for c in changes[b])} of {len(changes[b])}" for b in pairs) + " |")
        lines.append("| median change | " + " | ".join(f"{np.median(changes[b]):+.0f} %" if changes[b] else "-" for b in pairs) + " |")
        lines.append("")
        warned = [(jobs[c["job"]]["job"], w) for cells in per_b.values() for c in cells.values() for w in jobs[c["job"]]["warnings"]]
        if warned:
            lines += [f"Warnings of {v} cells: " + "; ".join(f"{j['backbone']} {SENSOR_LABEL.get(j['sensors'], j['sensors'])}: {w}" for j, w in warned) + ".", ""]
    return lines


def markdown(record: dict, figures: list[str]) -> str:
    """The report: findings first, then the setup, Table 1 per variant, the pose-prior and the fusion / gravity tables."""
    cells, cfg, timing = record["cells"], record["config"], record["timing"]
    seqs = record["sequences"]
    head = "| cell | " + " | ".join(c for _, c, _ in COLUMNS)
    lines = ["# Ablation: network-fused vs graph-fused vs hybrid, four backbones, six sensor sets", ""]
    backbones = list(next(iter(cells["table1"].values()), {}))
    lines += ["## What the tables say", "", *[f"- {f}" for f in findings(cells)], ""]
    lines += ["Context: " + " ".join(validation_findings(backbones)), ""]
    missing = uncalibrated(record)
    if missing:
        lines += [f"Caveat: the graph cells of {', '.join(missing)} ran without a `calibration.json` entry (the uncalibrated "
                  "overlap factor scales their covariance; scripts/calibrate_learned.py has not fitted them).", ""]
    crop = "whole" if not cfg["duration"] else f"each its first {cfg['duration']:g} s"
    lines += [
        "## Setup", "",
        f"Generated by `{record['command']}` (`mario_fg/ablate/`). Data: the test split of {cfg['root'] or 'the simulated benchmark the shipped weights were trained against'}",
        f"(test subjects unseen in training), {len(seqs)} sequences, {crop}; their duration and true path length:",
        "",
        *sequence_table(record),
        "",
        f"Graphs: keyframes at {cfg['keyframe_hz']:g} Hz. Metrics: " + ("no alignment (the estimate starts at the true initial state);" if cfg.get("init_from_truth", True)
                                                                        else "after yaw + translation alignment (every estimator starts from the sensors; no ground truth read);"),
        "mean ± std (ddof 0) over the sequences; RTE = mean over windows (paper text); drift = end-point error / path length.",
        "Attitude of the networks' inputs (never ground truth): gyro + accelerometer for every network",
        "(`mario_fg.pipeline.attitude_source`); a fused network that reads the magnetometer gets it as an input. Weights: `mario_fg/weights/` (files and",
        "`index.json` entries listed in the JSON record under `weights`, with sha1 and calibration entries per job).",
        f"Cost: {timing['tasks_ok']} of {timing['tasks']} sequence-cells ran; their CPU time sums to {timing['cpu_s_all_ok_tasks']:.0f} s "
        f"({timing['cpu_s_all_ok_tasks'] / 2 / 60:.1f} min on 2 idle cores) for {timing['recording_s_all_ok_tasks']:.0f} s of recording; "
        f"this run computed {timing['computed_this_run']} cells in {timing['wall_s_this_run']:.0f} s wall (the rest from the cache). "
        f"Estimator source versions: {', '.join(timing['code_versions'])}.",
        "Identical cells are computed once: +Base of network-fused, graph-fused and hybrid is one job. Cells that could not",
        "run say why (n/a: the estimator refused the input, e.g. a model not shipped; failed: an error).",
        "",
    ]
    for v, per_b in cells["table1"].items():
        lines += [f"## Table 1 analogue: {v}", "", head + " | ATE vs Base | note |", "|---" * (len(COLUMNS) + 3) + "|"]
        for b, per_s in per_b.items():
            base = _ate(per_s.get("base", {"aggregate": None}))
            for s, c in per_s.items():
                shared = "" if c["job"].startswith(v + "_") else f" (= {c['job'].split('_')[0]})"
                extra = _change(_ate(c), base) if s != "base" else ""
                lines.append(_metric_row(f"{b} {SENSOR_LABEL.get(s, s)}{shared}", c, extra))
        lines.append("")
    lines += per_recording_tables(record)
    lines += ["## Pose prior: Base vs +Pose", "", "| backbone | variant | ATE Base m | ATE +Pose m | change | RTE-5s Base m | RTE-5s +Pose m |", "|---|---|---|---|---|---|---|"]
    for v, per_b in cells["table1"].items():
        for b, per_s in per_b.items():
            if "base" in per_s and "pose" in per_s:
                bs, ps = per_s["base"], per_s["pose"]
                lines.append(f"| {b} | {v} | {_fmt(bs, 'ate', 2) or _status_note(bs)} | {_fmt(ps, 'ate', 2) or _status_note(ps)} | "
                             f"{_change(_ate(ps), _ate(bs))} | {_fmt(bs, 'rte_5s', 3)} | {_fmt(ps, 'rte_5s', 3)} |")
    lines.append("")
    if cells["ablation"]:
        ref = _ate(cells["ablation"].get(REFERENCE_MODEL, {"aggregate": None}))
        lines += ["## Fusion strategy and gravity (TLIO +All, method network)", "", head + " | ATE vs mid | note |", "|---" * (len(COLUMNS) + 3) + "|"]
        for m, c in cells["ablation"].items():
            lines.append(_metric_row(ABLATION_LABEL.get(m, m), c, _change(_ate(c), ref) if m != REFERENCE_MODEL else ""))
        lines.append("")
    if figures:
        lines += ["## Figures", "", *[f"- [{f.split('/')[-1]}]({f})" for f in figures], ""]
    return "\n".join(lines)
