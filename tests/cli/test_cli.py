"""The mario-fg command line: info and evaluate, exit codes and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.data import save_recording
from mario_fg.data.trajectory import Trajectory, write_tum


def test_info_prints_streams_and_json(tmp_path, recording, capsys):
    path = tmp_path / "rec.h5"
    save_recording(recording, path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "imu-right" in out and "imu-left" in out and "ground truth: 4000 poses" in out
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["streams"]["imu"]["rate_hz"] == pytest.approx(1000.0)
    assert info["streams"]["imu2"]["T_B_S_translation_m"] == [0.07, 0.0, 0.0]
    assert info["streams"]["baro"]["rate_hz"] == pytest.approx(50.0)


def test_evaluate_tum_against_recording(tmp_path, recording, capsys):
    rec_path = tmp_path / "rec.h5"
    save_recording(recording, rec_path)
    gt = recording.ground_truth
    est = Trajectory(t=gt.t[::5], p=gt.p[::5] + [0.0, 0.3, 0.4], q=gt.q[::5])
    write_tum(tmp_path / "est.tum", est)
    out_json = tmp_path / "m" / "metrics.json"
    code = main(["evaluate", "--est", str(tmp_path / "est.tum"), "--gt", str(rec_path), "--json", str(out_json)])
    assert code == 0
    text = capsys.readouterr().out
    assert "ATE" in text and "0.5000 m" in text
    m = json.loads(out_json.read_text())
    for key in ("ate", "ate_h", "ate_v", "rte_1s", "rte_5s", "drift_pct", "rte_1s_rmse", "rte_5s_rmse"):
        assert key in m
    assert m["ate"] == pytest.approx(0.5) and m["ate_h"] == pytest.approx(0.3) and m["ate_v"] == pytest.approx(0.4)
    assert m["rte_5s"] is None  # a 4 s recording has no 5 s window


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["info", "{d}/missing.h5"], "missing.h5: file not found"),
        (["evaluate", "--est", "{d}/missing.tum", "--gt", "{d}/missing.tum"], "file not found"),
        (["evaluate", "--est", "{d}/bad.tum", "--gt", "{d}/bad.tum"], "not a number"),
        (["evaluate", "--est", "{d}/a.tum", "--gt", "{d}/far.tum"], "do not overlap in time"),
        (["evaluate", "--est", "{d}/a.tum", "--gt", "{d}/nogt.h5"], "recording has no ground truth"),
    ],
)
def test_bad_input_one_line_error_and_exit_2(tmp_path, recording, capsys, args, message):
    (tmp_path / "bad.tum").write_text("0 1 2 3 0 0 0 1\nbad line here x x x x\n")
    t = np.arange(0, 5, 0.1)
    p = np.zeros((len(t), 3))
    q = np.tile([1.0, 0, 0, 0], (len(t), 1))
    write_tum(tmp_path / "a.tum", Trajectory(t, p, q))
    write_tum(tmp_path / "far.tum", Trajectory(t + 50, p, q))
    recording.ground_truth = None
    save_recording(recording, tmp_path / "nogt.h5")
    code = main([a.format(d=tmp_path) for a in args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out.json").exists()


def test_console_script_runs_as_a_module():
    proc = subprocess.run([sys.executable, "-m", "mario_fg.cli", "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "evaluate" in proc.stdout and "info" in proc.stdout


@pytest.mark.xfail(
    strict=True,
    reason="known limitation (issue 12): the pedestrian model finds 19 steps and 2 stair windows in this non-walking synthetic "
    "motion; classical +baro ATE 3.58 m against strapdown 2.47 m (2.36 m with the model off)",
)
def test_classical_is_no_worse_than_strapdown_horizontally_on_non_walking_motion():
    from synthetic import kinematic_recording

    from mario_fg.data.trajectory import ground_truth_trajectory
    from mario_fg.eval import evaluate_trajectories
    from mario_fg.pipeline import EstimatorSpec, estimate

    rec = kinematic_recording(12.0, seed=2, noise=True)
    gt = ground_truth_trajectory(rec.ground_truth)
    ate = {m: evaluate_trajectories(estimate(rec, EstimatorSpec(m, "baro" if m == "classical" else "base", init_from_truth=True)).trajectory, gt).metrics["ate"]
           for m in ("strapdown", "classical")}
    assert ate["classical"] < ate["strapdown"]


def test_estimate_then_evaluate(tmp_path, capsys):
    from synthetic import kinematic_recording

    rec_path = tmp_path / "rec.h5"
    save_recording(kinematic_recording(12.0, seed=2, noise=True), rec_path)
    results = {}
    # barometer only: on this magnetically clean recording the default AHRS attitude priors
    # (with the magnetometer) cost horizontal accuracy (docs/graph.md)
    for method in ("strapdown", "classical"):
        est = tmp_path / f"{method}.tum"
        # benchmark protocol (true start state): scored without alignment below
        assert main(["estimate", str(rec_path), "--method", method, "--sensors", "baro", "--init-from-truth", "--out", str(est), "--quiet"]) == 0
        assert "x real time" in capsys.readouterr().out
        assert main(["evaluate", "--est", str(est), "--gt", str(rec_path), "--json", str(tmp_path / f"{method}.json")]) == 0
        results[method] = json.loads((tmp_path / f"{method}.json").read_text())
    assert results["classical"]["ate_v"] < 0.2 * results["strapdown"]["ate_v"]
    code = main(["estimate", str(rec_path), "--keyframe-hz", "0", "--out", str(tmp_path / "x.tum")])
    err = capsys.readouterr().err
    assert code == 2 and err == "mario-fg estimate: error: argument --keyframe-hz: 0 is out of range: must be in [0.1, 1000] Hz (see --help)\n"
    assert not (tmp_path / "x.tum").exists()


def test_missing_streams_are_dropped_with_a_warning(tmp_path, capsys):
    from synthetic import kinematic_recording

    rec = kinematic_recording(6.0, seed=4, noise=True)
    rec.mag = None
    rec.baro = None
    save_recording(rec, tmp_path / "rec.h5")
    code = main(["estimate", str(tmp_path / "rec.h5"), "--sensors", "all", "--out", str(tmp_path / "e.tum"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0 and (tmp_path / "e.tum").exists()
    assert "mario-fg estimate: warning: recording has no baro, mag stream: those factors are left out" in err


def test_network_method_runs_shipped_weights_and_refuses_unknown(tmp_path, capsys, monkeypatch):
    from synthetic import kinematic_recording

    import mario_fg.nets.registry as registry

    shipped = registry.shipped_index()
    monkeypatch.setattr(registry, "shipped_index", lambda: {k: v for k, v in shipped.items() if k != "tlio-baro"})  # as if not shipped

    rec_path = tmp_path / "rec.h5"
    save_recording(kinematic_recording(12.0, seed=5, noise=True), rec_path)
    out = tmp_path / "net.tum"
    assert main(["estimate", str(rec_path), "--method", "network", "--backbone", "tlio", "--sensors", "base", "--out", str(out), "--quiet"]) == 0
    lines = [x for x in out.read_text().splitlines() if not x.startswith("#")]
    assert len(lines) == 12  # one pose per second: the start and 11 chained 1 s displacements
    capsys.readouterr()
    code = main(["estimate", str(rec_path), "--method", "network", "--sensors", "baro", "--out", str(tmp_path / "x.tum")])
    assert code == 2 and "no shipped model 'tlio-baro'" in capsys.readouterr().err
    code = main(["estimate", str(rec_path), "--method", "classical", "--sensors", "pose", "--out", str(tmp_path / "x.tum")])
    assert code == 2 and "needs --method network" in capsys.readouterr().err


def test_learned_graph_variants_from_the_cli(tmp_path, capsys):
    from synthetic import kinematic_recording

    rec_path = tmp_path / "rec.h5"
    save_recording(kinematic_recording(12.0, seed=6, noise=True), rec_path)
    for method in ("graph-fused", "network-fused", "hybrid"):
        out = tmp_path / f"{method}.tum"
        assert main(["estimate", str(rec_path), "--method", method, "--sensors", "all", "--out", str(out), "--quiet"]) == 0
        assert len([x for x in out.read_text().splitlines() if not x.startswith("#")]) > 100  # 10 Hz keyframes
    capsys.readouterr()
    code = main(["estimate", str(rec_path), "--method", "graph-fused", "--backbone", "airio", "--out", str(tmp_path / "x.tum"), "--quiet"])
    assert code == 0 and len([x for x in (tmp_path / "x.tum").read_text().splitlines() if not x.startswith("#")]) > 100


def test_imu_rate_output_from_the_cli(tmp_path, capsys):
    from synthetic import kinematic_recording

    rec = kinematic_recording(4.0, seed=7, noise=True)
    save_recording(rec, tmp_path / "rec.h5")
    out = tmp_path / "dense.csv"
    assert main(["estimate", str(tmp_path / "rec.h5"), "--method", "classical", "--imu-rate", "--out", str(out), "--quiet"]) == 0
    assert len(out.read_text().splitlines()) == 1 + len(rec.imu.t)
    capsys.readouterr()
    code = main(["estimate", str(tmp_path / "rec.h5"), "--imu-rate", "--smoother", "isam2", "--out", str(tmp_path / "x.tum")])
    assert code == 2 and "IMU-rate output is for the batch graph methods" in capsys.readouterr().err
