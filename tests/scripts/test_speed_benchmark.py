"""The variant syntax of scripts/speed_benchmark.py."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

from speed_benchmark import parse_variant  # noqa: E402


def test_a_variant_names_the_estimator_and_its_graph_overrides():
    assert parse_variant("classical:tlio:all") == ("classical", "tlio", "all", {})
    assert parse_variant("graph-fused:airio:base:chunks") == ("graph-fused", "airio", "base", {"initial_guess": "chunks"})
    method, backbone, sensors, overrides = parse_variant("graph-fused:tlio:all:preintegration_hz=none:rel_tol=1e-5:chained")
    assert (method, backbone, sensors) == ("graph-fused", "tlio", "all")
    assert overrides == {"preintegration_hz": None, "rel_tol": 1e-5, "initial_guess": "chained"}


def test_repeats_report_the_fastest_run_and_each_stage_at_its_least():
    from speed_benchmark import least

    runs = [
        {"duration_s": 60.0, "cpu_s": 3.0, "stages_cpu_s": {"graph": 1.0, "solve": 2.0}, "ate_m": 1.0},
        {"duration_s": 60.0, "cpu_s": 2.0, "stages_cpu_s": {"graph": 1.2, "solve": 0.8}, "ate_m": 1.0},
    ]
    run = least(runs)
    assert run["cpu_s"] == 2.0 and run["cpu_s_repeats"] == [3.0, 2.0] and run["x_real_time"] == 30.0
    assert run["stages_cpu_s"] == {"graph": 1.0, "solve": 0.8}
    assert run["cli_cpu_s"] is None and run["cli_x_real_time"] is None
    for r, cli in zip(runs, (6.0, 4.0)):
        r["cli_cpu_s"] = cli
    run = least(runs)
    assert run["cli_cpu_s"] == 4.0 and run["cli_cpu_s_repeats"] == [6.0, 4.0] and run["cli_x_real_time"] == 15.0
