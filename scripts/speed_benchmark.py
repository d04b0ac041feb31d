"""Cost growth with recording length: x real time per pipeline stage, in-process, one thread.

    OMP_NUM_THREADS=1 python scripts/speed_benchmark.py [--durations 60 300] [--seed 101] \
        [--scenario walk] [--variants graph-fused:tlio:all classical:tlio:all] [--out results/speed_benchmark.json] [--plot results/figures/speed_growth.png]

Each (variant, duration) runs in a fresh process (spawn) on a freshly simulated recording
(``--scenario``, default ``walk``; ``--seed``; never used for tuning) through ``mario_fg.pipeline.estimate``
with the benchmark protocol (``init_from_truth=True``). A 5-s warm-up run in the same process
keeps imports and model loading out of the timings. Stage times are the pipeline's CPU seconds
per stage (``Estimate.cpu_timings``, ``time.process_time``), the least of ``--repeats`` runs of
the same estimate, the variants interleaved (on the project's shared 2-core host single runs of
the same code varied by 20-50 % with the host's load, which only adds time). x real time = recording seconds / CPU seconds (one core). A variant ``method:backbone:sensors:chained`` sets
``GraphConfig.initial_guess``, ``...:preintegration_hz=none`` any other field (side by side). Also recorded: the LM iterations, stop reason, QR fallback and
initial guess, peak RSS of the worker, ATE and heading RMSE of every run (also in the plot),
so that no speed-up hides an accuracy loss. With ``--cli`` each run also times one ``mario-fg
estimate`` process on the recording written to disk (CPU of the child: imports, model loading,
reading and writing included; ``cli_cpu_s``, the least over the repeats; ``cli_peak_rss_mb``, that
process's peak RSS (its ``VmHWM``), the largest over the repeats: the worker's own ``peak_rss_mb`` also holds the
simulated recording with its ground truth, which a user's ``mario-fg estimate`` does not build).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from _common import peak_rss_mb, provenance, score, single_thread

from mario_fg.atomic import write_text_atomic

TARGETS = {("graph-fused", 300.0): 50.0, ("classical", 1200.0): 100.0}
"""Issue 15's targets: x real time (one core) for a variant at a duration."""


def parse_variant(variant: str) -> tuple[str, str, str, dict]:
    """``method:backbone:sensors[:FIELD...]`` -> (method, backbone, sensors, GraphConfig overrides):
    a bare FIELD is ``initial_guess``, ``name=value`` any other field (``none``: None; numbers: float)."""
    method, backbone, sensors, *extra = variant.split(":")
    overrides: dict = {}
    for item in extra:
        name, eq, value = item.partition("=")
        if not eq:
            overrides["initial_guess"] = item
            continue
        try:
            overrides[name] = None if value.lower() == "none" else float(value)
        except ValueError:
            overrides[name] = value
    return method, backbone, sensors, overrides


_CLI_WITH_PEAK = (
    "import sys\n"
    "from mario_fg.cli import main\n"
    "rc = main(sys.argv[2:])\n"
    "hwm = [line.split()[1] for line in open('/proc/self/status') if line.startswith('VmHWM:')]\n"
    "open(sys.argv[1], 'w').write(hwm[0] if hwm else '')\n"
    "sys.exit(rc)\n"
)
"""``mario-fg`` run in-process by a child Python, which then writes its peak RSS (``VmHWM``, KiB) to
``argv[1]``: ``ru_maxrss`` of a child counts the parent's memory copied at the fork before its exec."""


def _cli_run(rec, method: str, backbone: str, sensors: str) -> tuple[float, float | None]:
    """CPU seconds (user + system) and peak RSS (MB; None where ``/proc`` is missing) of one
    ``mario-fg estimate`` process on ``rec`` written to disk (benchmark protocol, one thread):
    imports, model loading, reading and writing included."""
    from mario_fg.data.h5format import save_recording

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rec.h5"
        save_recording(rec, path)
        peak = Path(tmp) / "peak_kib"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        cmd = [sys.executable, "-c", _CLI_WITH_PEAK, str(peak), "estimate", str(path), "--method", method, "--backbone", backbone, "--sensors", sensors,
               "--init-from-truth", "--out", str(Path(tmp) / "est.tum")]
        subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        kib = peak.read_text().strip() if peak.exists() else ""
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), (float(kib) / 1024.0 if kib else None)


def _run(args: tuple[str, str, str, dict, float, int, str, bool]) -> dict:
    method, backbone, sensors, overrides, duration, seed, scenario, cli_run = args
    single_thread()
    warnings.simplefilter("ignore")
    from dataclasses import replace

    import mario_fg.pipeline as pipeline
    from mario_fg.graph.config import CLASSICAL, GraphConfig
    from mario_fg.sim import SimConfig, simulate_recording

    graph = replace(CLASSICAL if method == "classical" else GraphConfig(), **overrides) if overrides else None
    spec = pipeline.EstimatorSpec(method=method, sensors=sensors, backbone=backbone, init_from_truth=True, graph=graph)
    warm = simulate_recording(SimConfig(duration=5.0, seed=seed + 1000, scenario=scenario))
    pipeline.estimate(warm, spec)
    rec = simulate_recording(SimConfig(duration=duration, seed=seed, scenario=scenario))
    c0 = time.process_time()
    est = pipeline.estimate(rec, spec)
    cpu = time.process_time() - c0
    metrics = score(est.trajectory, rec)
    solver = getattr(est.solution, "solver", None) or {}
    cli_cpu, cli_rss = _cli_run(rec, method, backbone, sensors) if cli_run and not overrides else (None, None)
    return {
        "method": method,
        "backbone": backbone,
        "sensors": sensors,
        "initial_guess": solver.get("initial_guess"),
        "graph_overrides": {k: v for k, v in overrides.items() if k != "initial_guess"},
        "duration_s": rec.duration,
        "seed": seed,
        "scenario": scenario,
        "cpu_s": cpu,
        "cli_cpu_s": cli_cpu,
        "cli_peak_rss_mb": cli_rss,
        "stages_cpu_s": est.cpu_timings,
        "solver": solver,
        "peak_rss_mb": peak_rss_mb(),
        "ate_m": metrics["ate"],
        "heading_rmse_deg": metrics.get("heading_rmse_deg"),
        "rot_rmse_deg": metrics.get("rot_rmse_deg"),
    }


def _plot(runs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    def key(r: dict) -> tuple:
        extra = ", ".join(f"{k}={v}" for k, v in sorted((r.get("graph_overrides") or {}).items()))
        return r["method"], r["backbone"], r["sensors"], r.get("initial_guess") or "", extra

    for variant in sorted({key(r) for r in runs}):
        rs = sorted((r for r in runs if key(r) == variant), key=lambda r: r["duration_s"])
        d = [r["duration_s"] for r in rs]
        notes = [x for x in (variant[3] if variant[0] != "classical" else "", variant[4]) if x]
        guess = f" ({'; '.join(notes)})" if notes else ""
        label = f"{variant[0]} {variant[1] if variant[0] != 'classical' else ''} +{variant[2]}{guess}".replace("  ", " ")
        axes[0].plot(d, [r["cpu_s"] for r in rs], "o-", label=label)
        axes[1].plot(d, [r["x_real_time"] for r in rs], "o-", label=label)
        for r in rs:  # each run's accuracy next to its speed
            axes[1].annotate(f"ATE {r['ate_m']:.1f} m", (r["duration_s"], r["x_real_time"]), fontsize=7, xytext=(4, 4), textcoords="offset points")
    axes[0].set(xlabel="recording length (s)", ylabel="CPU s (one core)", title="cost growth", xscale="log", yscale="log")
    axes[1].set(xlabel="recording length (s)", ylabel="x real time", title="speed (ATE per run)", xscale="log")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", type=float, nargs="+", default=[60.0, 300.0])
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--scenario", default="walk", help="simulated scenario (mario_fg.sim): walk (default), mixed, office, stairs")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each estimate, the variants interleaved; the least CPU time (and per stage) is reported")
    ap.add_argument("--variants", nargs="+", default=["graph-fused:tlio:all", "classical:tlio:all"], help="method:backbone:sensors[:initial_guess][:FIELD=VALUE...] (GraphConfig overrides, e.g. preintegration_hz=none; default the method's config)")
    ap.add_argument("--cli", action="store_true", help="also time each variant (without GraphConfig overrides) as a `mario-fg estimate` process on the recording written to disk")
    ap.add_argument("--out", type=Path, default=Path("results/speed_benchmark.json"))
    ap.add_argument("--plot", type=Path, default=Path("results/figures/speed_growth.png"))
    a = ap.parse_args(argv)
    ctx = mp.get_context("spawn")
    runs: list[dict] = []

    def write() -> None:  # after every run, so a long run that is cut off keeps the finished ones
        payload = {
            "_source": provenance(seed=a.seed, data=f"simulated {a.scenario} scenario, seed {a.seed}, durations {a.durations}"),
            "unit": "CPU seconds (time.process_time, one thread); x real time = recording s / CPU s",
            "runs": runs,
        }
        write_text_atomic(a.out, json.dumps(payload, indent=2) + "\n")

    for duration in a.durations:
        tries: dict[str, list[dict]] = {v: [] for v in a.variants}
        for _ in range(a.repeats):  # variants interleaved, so that the host's load drifts over all of them alike
            for variant in a.variants:
                method, backbone, sensors, overrides = parse_variant(variant)
                with ctx.Pool(1) as pool:
                    tries[variant].append(pool.map(_run, [(method, backbone, sensors, overrides, duration, a.seed, a.scenario, a.cli)])[0])
        for variant, rs in tries.items():
            run = least(rs)
            target = TARGETS.get((run["method"], duration))
            run["target_x"] = target
            run["target_met"] = None if target is None else run["x_real_time"] >= target
            runs.append(run)
            print(
                f"{variant} {duration:g} s: {run['x_real_time']:.1f}x real time ({run['cpu_s']:.1f} CPU-s, least of "
                f"{', '.join(f'{c:.1f}' for c in run['cpu_s_repeats'])})"
                + (f", as a CLI process {run['cli_x_real_time']:.1f}x ({run['cli_cpu_s']:.1f} CPU-s)" if run["cli_cpu_s"] else "")
                + f", ATE {run['ate_m']:.2f} m, solver {run['solver']}",
                flush=True,
            )
        write()
    _plot(runs, a.plot)
    return 0


def least(rs: list[dict]) -> dict:
    """One record of repeated runs of an estimate: the fastest run, with every run's CPU seconds
    (``cpu_s_repeats``) and the least CPU seconds of each stage over the runs."""
    run = dict(min(rs, key=lambda r: r["cpu_s"]))
    run["cpu_s_repeats"] = [r["cpu_s"] for r in rs]
    cli = [r["cli_cpu_s"] for r in rs if r.get("cli_cpu_s") is not None]
    run["cli_cpu_s"], run["cli_cpu_s_repeats"] = (min(cli), cli) if cli else (None, [])
    run["cli_x_real_time"] = run["duration_s"] / run["cli_cpu_s"] if cli else None
    rss = [r["cli_peak_rss_mb"] for r in rs if r.get("cli_peak_rss_mb") is not None]
    run["cli_peak_rss_mb"] = max(rss) if rss else None
    run["stages_cpu_s"] = {k: min(r["stages_cpu_s"][k] for r in rs) for k in run["stages_cpu_s"]}
    run["x_real_time"] = run["duration_s"] / run["cpu_s"]
    run["stages_x_real_time"] = {k: (run["duration_s"] / v if v > 0 else None) for k, v in run["stages_cpu_s"].items()}
    return run


if __name__ == "__main__":
    sys.exit(main())
