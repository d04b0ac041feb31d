"""``mario-fg estimate`` gives the trajectories it gave before the estimator moved into
``mario_fg.pipeline`` (issue 14).

``data/pre_move_reference.npz``: the output of ``mario_fg.commands.estimate.estimate`` at commit
91d19a0 (the last one before the move) on ``default_recording(duration=12, seed=1, scenario="walk")``,
for strapdown (every 8th pose kept), classical Base and network TLIO +All, each starting from the
true initial state as it did then (now ``--init-from-truth``). At the move all ten methods and sets
compared agreed to 0.0 m except those whose streams issue 12 changed on purpose (a set reads only
the streams it names). A later change that alters these outputs on purpose must say so in its
commit and replace the file with the new outputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.data.h5format import save_recording
from mario_fg.data.trajectory import read_trajectory
from mario_fg.sim import default_recording

REFERENCE = Path(__file__).parent / "data" / "pre_move_reference.npz"
CASES = [("strapdown", "base", "tlio", 8), ("classical", "base", "tlio", 1), ("network", "all", "tlio", 1)]


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("pin") / "walk.h5"
    save_recording(default_recording(duration=12.0, seed=1, scenario="walk"), path)
    return path


@pytest.mark.parametrize("method, sensors, backbone, every", CASES)
def test_estimate_matches_the_pre_move_output(recording_file, tmp_path, method, sensors, backbone, every):
    ref = np.load(REFERENCE)
    out = tmp_path / "est.tum"
    args = ["estimate", str(recording_file), "--method", method, "--sensors", sensors, "--backbone", backbone, "--init-from-truth", "--quiet"]
    assert main(args + ["--out", str(out)]) == 0
    traj = read_trajectory(out)
    key = f"{method}_{sensors}_{backbone}"
    np.testing.assert_allclose(traj.t[::every], ref[f"{key}_t"], atol=1e-8)
    np.testing.assert_allclose(traj.p[::every], ref[f"{key}_p"], atol=1e-6)
    np.testing.assert_allclose(np.abs(np.sum(traj.q[::every] * ref[f"{key}_q"], axis=1)), 1.0, atol=1e-8)
