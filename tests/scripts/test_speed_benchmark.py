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
