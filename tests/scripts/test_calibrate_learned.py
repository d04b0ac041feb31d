"""The overlap choice of scripts/calibrate_learned.py."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

from calibrate_learned import keep_unchanged, pick_overlap  # noqa: E402

TAUS = {"none": 0.0, "window": 0.9, "full": 2.9}


def test_a_near_tie_goes_to_the_longest_correlation():
    assert pick_overlap({"none": 7.44, "window": 7.72, "full": 7.47}, TAUS) == "full"


def test_a_clear_winner_is_kept():
    assert pick_overlap({"none": 44.3, "window": 26.6, "full": 22.3}, TAUS) == "full"
    assert pick_overlap({"none": 5.0, "window": 8.0, "full": 9.0}, TAUS) == "none"


def test_equal_correlations_keep_the_first_listed():
    assert pick_overlap({"none": 11.3, "window": 7.28, "full": 7.28}, {"none": 0.0, "window": 1.86, "full": 1.86}) == "window"


def test_a_reproduced_entry_keeps_its_record():
    old = {"a": {"nees_scale": 0.5, "command": "first"}, "b": {"nees_scale": 0.7, "command": "first"}}
    new = {"a": {"nees_scale": 0.5, "command": "second"}, "b": {"nees_scale": 0.8, "command": "second"}, "c": {"nees_scale": 1.0, "command": "second"}}
    out = keep_unchanged(old, new)
    assert out["a"]["command"] == "first" and out["b"] == new["b"] and out["c"] == new["c"]
