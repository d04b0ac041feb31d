"""``mario-fg estimate`` reads no ground truth unless ``--init-from-truth`` asks for the benchmark protocol."""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.data import h5format
from mario_fg.data.h5format import save_recording
from mario_fg.data.trajectory import read_trajectory
from mario_fg.sim import default_recording


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("truth") / "walk.h5"
    save_recording(default_recording(duration=6.0, seed=4, scenario="walk"), path)
    return path


@pytest.mark.parametrize(
    "method, extra",
    [("strapdown", []), ("classical", ["--sensors", "baro"]), ("classical", ["--sensors", "baro", "--smoother", "fixed-lag", "--lag", "2"]),
     ("network", ["--sensors", "base"]), ("graph-fused", ["--sensors", "all"])],
)
def test_default_estimate_never_reads_ground_truth(recording_file, tmp_path, monkeypatch, method, extra):
    def refuse(*_args, **_kwargs):
        raise AssertionError("the estimator read /ground_truth")

    monkeypatch.setattr(h5format, "read_ground_truth", refuse)
    out = tmp_path / "est.tum"
    assert main(["estimate", str(recording_file), "--method", method, *extra, "--out", str(out), "--quiet"]) == 0
    traj = read_trajectory(out)
    np.testing.assert_allclose(traj.p[0], 0.0, atol=1e-6)  # the sensors' start: the origin


def test_init_from_truth_reads_it_and_starts_there(recording_file, tmp_path):
    out = tmp_path / "est.tum"
    assert main(["estimate", str(recording_file), "--method", "strapdown", "--init-from-truth", "--out", str(out), "--quiet"]) == 0
    truth = h5format.load_recording(recording_file).ground_truth
    np.testing.assert_allclose(read_trajectory(out).p[0], truth.p[0], atol=1e-3)  # truth at the first IMU sample, <1 ms later
