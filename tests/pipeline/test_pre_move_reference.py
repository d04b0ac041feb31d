"""``mario-fg estimate --init-from-truth`` gives the trajectories pinned in ``data/pre_move_reference.npz``.

The file was first written from ``mario_fg.commands.estimate.estimate`` at commit 91d19a0, the
last one before the estimator moved into ``mario_fg.pipeline`` (issue 14); at the move all ten
methods and sets compared agreed to 0.0 m except the one whose streams issue 12 changed on
purpose. Later changes that alter these outputs on purpose replace it and say so in their commit:
the pedestrian model in the classical graph, the protocol-trained TLIO weights (issues 12, 13)
the gyro bias walk at the recording's own spec (``GraphConfig.gyro_bias_walk_factor``) and the
preintegration at the pieces' midpoint rotation (``graph.builder.midpoint_specific_force``) and the classical graph's positions chained again after the chunks (the same final cost, 1.29, in 3 instead of 26 LM iterations, the classical path 7 cm apart) and the networks' attitude from the primary IMU for every network (``pipeline.attitude_source``: network +all no longer on the orientation smoother) and the classical graph's chained guess at the primary IMU's attitude with 200-Hz pieces (``graph.smoother.solve_graph``, ``graph.config.CLASSICAL``: final cost 1.2871 -> 1.2864, 3 -> 4 LM iterations, the path 0.4 mm apart) and TLIO +All retrained to convergence (2026-12-21) and the classical batch graph's keyframes at 5 Hz (``graph.config.CLASSICAL``: the classical path's end 10 cm apart; 2026-12-21) did, rewritten with ``python tests/pipeline/test_pre_move_reference.py``.

Recording: ``default_recording(duration=12, seed=1, scenario="walk")``; strapdown keeps every 8th pose.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.data.h5format import save_recording
from mario_fg.data.trajectory import read_trajectory
from mario_fg.sim import default_recording

REFERENCE = Path(__file__).parent / "data" / "pre_move_reference.npz"
CASES = [("strapdown", "base", "tlio", 8), ("classical", "base", "tlio", 1), ("network", "all", "tlio", 1)]


def run_case(recording: Path, out: Path, method: str, sensors: str, backbone: str) -> None:
    args = ["estimate", str(recording), "--method", method, "--sensors", sensors, "--backbone", backbone, "--init-from-truth", "--quiet"]
    assert main(args + ["--out", str(out)]) == 0


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("pin") / "walk.h5"
    save_recording(default_recording(duration=12.0, seed=1, scenario="walk"), path)
    return path


@pytest.mark.parametrize("method, sensors, backbone, every", CASES)
def test_estimate_matches_the_pinned_output(recording_file, tmp_path, method, sensors, backbone, every):
    ref = np.load(REFERENCE)
    out = tmp_path / "est.tum"
    run_case(recording_file, out, method, sensors, backbone)
    traj = read_trajectory(out)
    key = f"{method}_{sensors}_{backbone}"
    np.testing.assert_allclose(traj.t[::every], ref[f"{key}_t"], atol=1e-8)
    np.testing.assert_allclose(traj.p[::every], ref[f"{key}_p"], atol=1e-6)
    np.testing.assert_allclose(np.abs(np.sum(traj.q[::every] * ref[f"{key}_q"], axis=1)), 1.0, atol=1e-8)


def write_reference(folder: Path) -> None:
    """Rewrite the pinned outputs with today's code (for a change that alters them on purpose)."""
    recording = folder / "walk.h5"
    save_recording(default_recording(duration=12.0, seed=1, scenario="walk"), recording)
    arrays = {}
    for method, sensors, backbone, every in CASES:
        out = folder / f"{method}.tum"
        run_case(recording, out, method, sensors, backbone)
        traj = read_trajectory(out)
        for name in "tpq":
            arrays[f"{method}_{sensors}_{backbone}_{name}"] = getattr(traj, name)[::every]
    np.savez_compressed(REFERENCE, **arrays)


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        write_reference(Path(tmp))
    sys.exit(0)
