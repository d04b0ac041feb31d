"""``scripts/calibrate_mag_disturbance.py`` recovers a known place-bound heading error."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

from calibrate_mag_disturbance import statistics  # noqa: E402


def test_statistics_recover_the_cell_and_white_sigmas():
    rng = np.random.default_rng(0)
    recs = []
    for _ in range(4):
        t = np.arange(0.0, 600.0, 0.1)
        p = np.column_stack([0.5 * t, np.zeros_like(t), np.full_like(t, 1.6)])  # 0.5 m/s along x
        s = 0.5 * t
        place = rng.normal(0.0, 0.05, 400)[np.floor(s).astype(int)]  # one error per metre of x
        recs.append((t, p, s, place + rng.normal(0.0, 0.03, len(t))))
    st = statistics(recs, 1.0)
    assert st["cell_mean_std_rad"] == pytest.approx(0.05, rel=0.1)
    assert st["within_cell_std_rad"] == pytest.approx(0.03, rel=0.1)
    assert st["path_corr"]["0.25"] > 0.5 and abs(st["path_corr"]["2"]) < 0.1
