"""Side-by-side CPU time of the sped-up components against what they replaced, with their results.

    OMP_NUM_THREADS=1 python scripts/speed_components.py [--seed 101] [--broad-trial 24_disturbed_tapping_A] [--out results/speed_components.json]

In one process, one thread, CPU seconds (``time.process_time``), best of ``--repeat``:

* clock offset: the former per-lag search (201 lags, each resampling, smoothing and
  differentiating the second IMU again; kept here as the baseline) vs
  ``preprocess.time_offset.estimate_time_offset``, on simulated 60 s and 300 s walks with an
  added 23.4 ms offset; both offsets are reported.
* LM damping: a fresh sqrt(lambda) * I factor per variable per step (the former loop) vs
  ``solver.Damping`` re-weighting, per damped system, on the graph-fused TLIO +all graph.
* batched linearisation: the global solve of ``pipeline.estimate``'s graph-fused TLIO +all graph
  (60 s, benchmark protocol) with its custom factors in batches (``factors.batched``) vs one
  ``CustomFactor`` callback each, both from the captured initial values of that solve; CPU, LM
  iterations and the largest keyframe position difference between the two solutions.
* orientation smoother on a BROAD trial: magnetometer heading factors batched vs per factor;
  CPU and BROAD RMSE of both.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import gtsam
import numpy as np
from _common import provenance, single_thread
from scipy.ndimage import uniform_filter1d

from mario_fg.atomic import write_text_atomic
from mario_fg.paths import data_root
from mario_fg.preprocess.time_offset import GRID_HZ, SMOOTHING_SAMPLES, estimate_time_offset, shifted


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        c = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c)
    return best, out


def per_lag_offset(imu, imu2, max_lag_s: float) -> float:
    """The clock-offset search before the one-pass version (baseline only)."""

    def accel(stream, grid):
        w = stream.gyro @ stream.T_B_S[:3, :3].T
        w = np.column_stack([np.interp(grid, stream.t, w[:, k]) for k in range(3)])
        a = np.gradient(uniform_filter1d(w, SMOOTHING_SAMPLES, axis=0, mode="nearest"), grid, axis=0)
        a = a - a.mean(axis=0)
        return a / max(float(np.linalg.norm(a)), 1e-12)

    start = max(imu.t[0], imu2.t[0]) + max_lag_s
    end = min(imu.t[-1], imu2.t[-1]) - max_lag_s
    grid = np.arange(start, end, 1.0 / GRID_HZ)
    a = accel(imu, grid)
    lags = np.arange(-int(max_lag_s * GRID_HZ), int(max_lag_s * GRID_HZ) + 1)
    scores = np.array([np.sum(a * accel(imu2, grid + lag / GRID_HZ)) for lag in lags])
    k = int(np.argmax(scores))
    y0, y1, y2 = scores[k - 1 : k + 2]
    return float((lags[k] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) / GRID_HZ)


def clock_offset(seed: int, repeat: int) -> list[dict]:
    from mario_fg.sim import SimConfig, simulate_recording

    out = []
    for duration in (60.0, 300.0):
        rec = simulate_recording(SimConfig(duration=duration, seed=seed))
        imu2 = shifted(rec.imu2, -0.0234)
        old_s, old = _best(lambda: per_lag_offset(rec.imu, imu2, 0.1), 1)
        new_s, new = _best(lambda: estimate_time_offset(rec.imu, imu2, 0.1), repeat)
        out.append(
            {
                "duration_s": duration,
                "per_lag_cpu_s": old_s,
                "one_pass_cpu_s": new_s,
                "ratio": new_s / old_s,
                "per_lag_offset_s": old,
                "one_pass_offset_s": new,
                "difference_samples": (new - old) * GRID_HZ,
            }
        )
        print(json.dumps(out[-1]), flush=True)
    return out


def learned_graph(seed: int, repeat: int) -> dict:
    """Damping and batched-vs-per-factor solve on the graph ``pipeline.estimate`` builds."""
    from gtsam.symbol_shorthand import X

    import mario_fg.graph.smoother as smoother
    from mario_fg import solver
    from mario_fg.graph.ordering import keyframe_orderings
    from mario_fg.pipeline import EstimatorSpec, estimate
    from mario_fg.sim import SimConfig, simulate_recording

    record: dict = {}
    captured: dict = {}
    original = smoother.solve_graph
    lm = smoother.levenberg_marquardt

    def capture(graph, values, *args, **kwargs):
        if graph.size() > captured.get("graph", gtsam.NonlinearFactorGraph()).size():
            captured.update(graph=graph, values=values)
        return lm(graph, values, *args, **kwargs)

    smoother.levenberg_marquardt = capture

    def compare(rec, cg, start, config, progress=False, covariances=False, attitude=None):
        solution = original(rec, cg, start, config, progress, covariances, attitude)
        graph, values = captured["graph"], captured["values"]
        orderings = keyframe_orderings(graph, values.keys())
        runs = {}
        for name, batched in (("batched", cg.batches), ("per_factor", None)):
            stats: dict = {}
            cpu, out = _best(lambda: lm(graph, values, config.max_iterations, config.rel_tol, stats, batched=batched, orderings=orderings), 1)
            runs[name] = (cpu, out, stats)
        n = len(cg.kf_t)
        p_b, p_p = (np.array([runs[m][1].atPose3(X(k)).translation() for k in range(n)]) for m in ("batched", "per_factor"))
        record["solve"] = {
            "keyframes": n,
            "factors": cg.graph.size(),
            "batched_factors": len(cg.batches),
            "batched_cpu_s": runs["batched"][0],
            "per_factor_cpu_s": runs["per_factor"][0],
            "ratio": runs["batched"][0] / runs["per_factor"][0],
            "batched_solver": runs["batched"][2],
            "per_factor_solver": runs["per_factor"][2],
            "max_position_difference_m": float(np.abs(p_b - p_p).max()),
        }
        print(json.dumps(record["solve"]), flush=True)
        graph, values = captured["graph"], captured["values"]
        lin = graph.linearize(values)
        damping = solver.Damping(values)

        def fresh():
            g = lin.clone()
            zero = values.zeroVectors()
            for key in values.keys():
                d = zero.at(key).shape[0]
                g.add(key, np.sqrt(1e-3) * np.eye(d), np.zeros(d), gtsam.noiseModel.Unit.Create(d))
            return g

        fresh_s, _ = _best(fresh, repeat)
        reweight_s, _ = _best(lambda: damping.damped(lin, 1e-3), repeat)
        record["damping"] = {
            "variables": values.size(),
            "fresh_cpu_s": fresh_s,
            "reweighted_cpu_s": reweight_s,
            "ratio": reweight_s / fresh_s,
        }
        print(json.dumps(record["damping"]), flush=True)
        return solution

    smoother.solve_graph = compare
    rec = simulate_recording(SimConfig(duration=60.0, seed=seed))
    estimate(rec, EstimatorSpec(method="graph-fused", sensors="all", backbone="tlio", init_from_truth=True))
    smoother.solve_graph = original
    smoother.levenberg_marquardt = lm
    return record


def orientation(trial_name: str) -> dict:
    import mario_fg.orient.graph as og
    from mario_fg.data.broad import load_broad_trial
    from mario_fg.orient import OrientConfig, broad_rmse, smooth_orientation

    trial = load_broad_trial(data_root() / "broad" / f"{trial_name}.hdf5")
    original = og.levenberg_marquardt
    out = {"trial": trial_name, "duration_s": float(trial.t[-1] - trial.t[0])}
    for mode in ("batched", "per_factor"):
        if mode == "per_factor":
            og.levenberg_marquardt = lambda *a, batched=None, **k: original(*a, **k)
        cpu, res = _best(lambda: smooth_orientation(trial.t, trial.gyr, trial.acc, trial.mag, OrientConfig()), 1)
        og.levenberg_marquardt = original
        out[mode] = {
            "cpu_s": cpu,
            "x_real_time": out["duration_s"] / cpu,
            "rmse_deg": broad_rmse(res.quat_wxyz, trial.opt_quat, trial.movement),
        }
    out["ratio"] = out["batched"]["cpu_s"] / out["per_factor"]["cpu_s"]
    print(json.dumps(out), flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=101)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--broad-trial", default="24_disturbed_tapping_A")
    ap.add_argument("--out", default="results/speed_components.json")
    a = ap.parse_args(argv)
    single_thread()
    warnings.simplefilter("ignore")
    payload = {
        "_source": provenance(seed=a.seed, data=f"simulated default scenario seed {a.seed}; BROAD trial {a.broad_trial}"),
        "unit": "CPU seconds (time.process_time, one thread); ratio = new / old",
        "clock_offset": clock_offset(a.seed, a.repeat),
        "learned_graph_60s": learned_graph(a.seed, a.repeat),
        "orientation": orientation(a.broad_trial),
    }
    write_text_atomic(a.out, json.dumps(payload, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
