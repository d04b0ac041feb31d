"""Every bad input of issues 8 and 16 through the real command line: one line, exit 2, no output.

Refusals print ``mario-fg CMD: error: ...`` as the only stderr line; degraded but usable
input (gaps, clock offsets, clipping, missing streams) runs and prints one warning line per
finding. Load-level cases of the HDF5 format live in ``tests/data/test_recording_format.py``;
here each category goes through ``mario_fg.cli.main`` once.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from synthetic import kinematic_recording, make_recording

import mario_fg.data.trajectory as trajectory_module
from mario_fg.cli import main
from mario_fg.data.h5format import save_recording
from mario_fg.data.recording import Recording, stream_rows
from mario_fg.data.tlio import export_tlio
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory, read_tum, write_tum

ARIA_VRS = "aria/gen1_aea_recording/recording.vrs"


def _cli(capsys, *args) -> tuple[int, str]:
    return _run(capsys, *args)[::2]


def _run(capsys, *args) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of ``mario-fg ARGS`` (argparse's own refusals give status 2)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def _refused(capsys, message: str, *args) -> None:
    code, err = _cli(capsys, *args)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith(f"mario-fg {args[0]}: error: ") and "Traceback" not in err
    assert message in err, err


def _warnings(err: str) -> list[str]:
    return [line for line in err.splitlines() if ": warning: " in line]


def _save(tmp_path: Path, rec: Recording, name: str = "rec.h5") -> Path:
    path = tmp_path / name
    save_recording(rec, path)
    return path


def _cut(rec: Recording, role: str, keep) -> None:
    """Keep the samples of stream ``role`` where ``keep(t)`` is true (every per-sample array)."""
    stream = getattr(rec, role)
    setattr(rec, role, stream_rows(stream, keep(stream.t)))


def _tum(path: Path, t: np.ndarray) -> Path:
    write_tum(path, Trajectory(t, np.column_stack([t, 0 * t, 0 * t]), np.tile([1.0, 0, 0, 0], (len(t), 1))))
    return path


# ---- missing, unreadable, truncated and corrupt files ---------------------------------


def test_missing_and_unreadable_files(tmp_path, capsys):
    out = tmp_path / "out.tum"
    _refused(capsys, "absent.h5: file not found", "estimate", tmp_path / "absent.h5", "--out", out)
    _refused(capsys, "not a recording folder", "estimate", tmp_path, "--out", out)
    (tmp_path / "rec.bin").write_bytes(b"\x00")
    _refused(capsys, "unknown recording type '.bin'", "info", tmp_path / "rec.bin")
    (tmp_path / "binary.tum").write_bytes(b"\xff\xfe\x00garbage\x81")
    _refused(capsys, "binary.tum: unreadable (UnicodeDecodeError)", "evaluate", "--est", tmp_path / "binary.tum", "--gt", tmp_path / "binary.tum")
    assert not out.exists()


def test_truncated_and_corrupt_hdf5_csv_tum(tmp_path, capsys, recording):
    data = _save(tmp_path, recording).read_bytes()
    (tmp_path / "cut.h5").write_bytes(data[: len(data) // 2])
    _refused(capsys, "cut.h5: not a readable HDF5 file (truncated or corrupt?)", "estimate", tmp_path / "cut.h5", "--out", tmp_path / "o.tum")
    corrupt = bytearray(data)
    corrupt[:8] = b"garbage!"
    (tmp_path / "bad.h5").write_bytes(bytes(corrupt))
    _refused(capsys, "bad.h5: not a readable HDF5 file", "info", tmp_path / "bad.h5")

    lines = _tum(tmp_path / "a.tum", np.arange(0, 3, 0.1)).read_text().splitlines(keepends=True)
    (tmp_path / "cut.tum").write_text("".join(lines[:17]) + lines[17][:25])  # cut inside line 18 (a cut between lines is a valid, shorter file)
    _refused(capsys, "cut.tum: line 18: 3 columns, expected 8", "evaluate", "--est", tmp_path / "cut.tum", "--gt", tmp_path / "a.tum")
    (tmp_path / "a.csv").write_text("t,px,py,pz,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0\n")
    _refused(capsys, "a.csv: line 2: 7 columns, expected 8", "evaluate", "--est", tmp_path / "a.csv", "--gt", tmp_path / "a.tum")
    (tmp_path / "b.csv").write_text("time,x,y\n0,1,2\n")
    _refused(capsys, "b.csv: CSV header lacks columns t,px,py,pz,qw,qx,qy,qz", "evaluate", "--est", tmp_path / "b.csv", "--gt", tmp_path / "a.tum")


def test_truncated_and_corrupt_vrs(tmp_path, capsys, shared_data):
    (tmp_path / "junk.vrs").write_bytes(np.random.default_rng(0).bytes(4096))
    _refused(capsys, "junk.vrs: not a readable Aria VRS file", "info", tmp_path / "junk.vrs")
    (tmp_path / "empty.vrs").write_bytes(b"")
    _refused(capsys, "empty.vrs: not a readable Aria VRS file", "estimate", tmp_path / "empty.vrs", "--out", tmp_path / "o.tum")
    # VRS is built to survive a cut: the records before it load, so the estimate is refused only for being too short
    (tmp_path / "cut.vrs").write_bytes((shared_data / ARIA_VRS).read_bytes()[:200_000])
    _refused(capsys, "one keyframe interval at --keyframe-hz 5", "estimate", tmp_path / "cut.vrs", "--out", tmp_path / "o.tum")
    assert not (tmp_path / "o.tum").exists()


# ---- content: units, timestamps, non-finite values -----------------------------------


PRIMARY_UNITS = [
    (lambda r: setattr(r.imu, "gyro", np.degrees(r.imu.gyro) + 20), "stream 'imu-right': median |gyro|"),
    (lambda r: setattr(r.imu, "accel", r.imu.accel / 9.81), "stream 'imu-right': median |accel| 1 m/s^2 is not near g (in g? multiply by 9.81)"),
]
AUX_PROBLEMS = [
    (lambda r: setattr(r.baro, "pressure", r.baro.pressure / 100), "baro", "stream 'baro0': median pressure 1010 is not in the pascal range (in hPa? multiply by 100)"),
    (lambda r: setattr(r.baro, "pressure", r.baro.pressure / 1000), "baro", "(in kPa? multiply by 1000)"),
    (lambda r: setattr(r.mag, "field", r.mag.field * 1e-6), "mag", "stream 'mag0': median |field| 4.6e-05 is not in the microtesla range (in Tesla? multiply by 1e6)"),
    (lambda r: setattr(r.mag, "field", r.mag.field / 100), "mag", "(in Gauss? multiply by 100)"),
    (lambda r: setattr(r.imu2, "accel", r.imu2.accel / 9.81), "imu2", "stream 'imu-left': median |accel| 1 m/s^2 is not near g (in g? multiply by 9.81)"),
    (lambda r: (setattr(r.imu2, "accel", 0 * r.imu2.accel), setattr(r.imu2, "gyro", 0 * r.imu2.gyro)), "imu2", "every gyro and accel sample is zero (a dead or unconnected sensor)"),
    (lambda r: setattr(r.mag, "field", 0 * r.mag.field), "mag", "every field sample is zero"),
    (lambda r: r.mag.t.__setitem__(12, r.mag.t[11]), "mag", "stream 'mag0': timestamps not strictly increasing at sample 12 (1 non-increasing steps)"),
    (lambda r: r.baro.pressure.__setitem__(slice(40, 60), np.nan), "baro", "stream 'baro0': 'pressure' has 20 non-finite samples, first at sample 40"),
    (lambda r: r.imu2.gyro.__setitem__((slice(7, 407), 1), np.inf), "imu2", "'gyro' has 400 non-finite samples, first at sample 7"),
    (lambda r: setattr(r.mag, "noise_std", 0.0), "mag", "noise_std must be a finite positive number, got 0"),
]


@pytest.mark.parametrize(("edit", "message"), PRIMARY_UNITS)
def test_wrong_units_of_the_primary_imu_are_refused_with_the_fix(tmp_path, capsys, recording, edit, message):
    edit(recording)
    _refused(capsys, message, "estimate", _save(tmp_path, recording), "--out", tmp_path / "o.tum")


@pytest.mark.parametrize(("edit", "role", "message"), AUX_PROBLEMS)
def test_a_bad_auxiliary_stream_is_left_out_with_the_reason(tmp_path, capsys, recording, edit, role, message):
    """Wrong units, a dead sensor, bad timestamps or NaN in the second IMU, magnetometer or barometer: the rest runs."""
    rec = copy.deepcopy(recording)
    for s in rec.streams().values():
        for name in ("t", "gyro", "accel", "field", "pressure"):
            if getattr(s, name, None) is not None:
                setattr(s, name, getattr(s, name).copy())
    edit(rec)
    code, out, err = _run(capsys, "info", _save(tmp_path, rec), "--json")
    assert code == 0, err
    left_out = [w for w in _warnings(err) if w.endswith("left out (fix the stream to use it)")]
    assert len(left_out) == 1 and message in left_out[0], err
    assert "in g?" not in left_out[0] or "accel| 1 m/s^2" in left_out[0]  # a dead sensor is not blamed on units
    assert role not in json.loads(out)["streams"] and "imu" in json.loads(out)["streams"]


def test_a_few_nonfinite_auxiliary_samples_are_cut_out_not_the_stream(tmp_path, capsys, recording):
    """Two Inf gyro samples in the second IMU: those samples go (one warning saying so), the stream stays."""
    rec = copy.deepcopy(recording)
    rec.imu2.gyro = rec.imu2.gyro.copy()
    rec.imu2.gyro[[7, 900], 1] = np.inf
    code, out, err = _run(capsys, "info", _save(tmp_path, rec), "--json")
    assert code == 0, err
    cut = [w for w in _warnings(err) if "2 samples with NaN/Inf values cut out" in w]
    assert len(cut) == 1 and f"stream '{rec.imu2.name}'" in cut[0], err
    assert not [w for w in _warnings(err) if "left out" in w], err
    assert "imu2" in json.loads(out)["streams"]


def test_non_monotonic_and_duplicate_timestamps(tmp_path, capsys, recording):
    rec = copy.deepcopy(recording)
    rec.imu.t = rec.imu.t.copy()
    rec.imu.t[[30, 31]] = rec.imu.t[[31, 30]]
    _refused(capsys, "stream 'imu-right': timestamps not strictly increasing at sample 31", "info", _save(tmp_path, rec))
    lines = _tum(tmp_path / "a.tum", np.arange(0, 2, 0.1)).read_text().splitlines()
    (tmp_path / "dup.tum").write_text("\n".join(lines[:6] + [lines[5]] + lines[6:]) + "\n")
    _refused(capsys, "dup.tum: timestamps not strictly increasing at pose 5", "evaluate", "--est", tmp_path / "dup.tum", "--gt", tmp_path / "a.tum")


def test_nan_and_inf_bursts_in_the_primary_imu_are_refused(tmp_path, capsys, recording):
    rec = copy.deepcopy(recording)
    rec.imu.accel = rec.imu.accel.copy()
    rec.imu.accel[100:350, 2] = np.inf
    _refused(capsys, "stream 'imu-right': 'accel' has 250 non-finite samples, first at sample 100", "info", _save(tmp_path, rec))
    (tmp_path / "nan.tum").write_text("0 0 0 0 0 0 0 1\n0.1 nan 0 0 0 0 0 1\n")
    _refused(capsys, "nan.tum: positions contain NaN or Inf (first at pose 1)", "evaluate", "--est", tmp_path / "nan.tum", "--gt", tmp_path / "nan.tum")


# ---- degraded but usable: warn and estimate ------------------------------------------


def test_gaps_are_estimated_through_with_a_warning(tmp_path, capsys):
    rec = kinematic_recording(4.0, seed=3, noise=True)
    for role in ("imu", "imu2", "mag", "baro"):
        _cut(rec, role, lambda t: (t < 1.5) | (t > 2.7))
    out = tmp_path / "gap.tum"
    code, err = _cli(capsys, "estimate", _save(tmp_path, rec), "--smoother", "fixed-lag", "--init-from-truth", "--out", out, "--quiet")
    assert code == 0, err
    gap_lines = [w for w in _warnings(err) if "gap(s) in the samples, longest 1." in w and "estimating through them" in w]
    assert len(gap_lines) == 4  # one per stream
    est = read_tum(out)
    assert est.t[0] < 0.01 and est.t[-1] > 3.79 and np.all(np.isfinite(est.p))  # up to the last 5-Hz keyframe
    assert np.any(est.t < 1.5) and np.any(est.t > 2.7)
    truth = np.column_stack([np.interp(est.t, rec.ground_truth.t, rec.ground_truth.p[:, k]) for k in range(3)])
    error = np.linalg.norm(est.p - truth, axis=1)
    assert np.max(error[est.t < 1.5]) < 0.3  # before the gap the estimate is as good as without one


def test_clock_offsets_and_clipping_are_warned_about(tmp_path, capsys):
    rec = kinematic_recording(12.0, seed=4, noise=True)
    rec.imu2.t = rec.imu2.t + 0.3
    rec.mag.t = rec.mag.t + 30.0
    rec.baro.t = rec.baro.t + 2.0
    rec.imu.accel = rec.imu.accel.copy()
    rec.imu.accel[4000:4012, 1] = 2 * 9.81
    code, err = _cli(capsys, "info", _save(tmp_path, rec))
    assert code == 0, err
    text = "\n".join(_warnings(err))
    assert "stream 'imu-left': clock offset of about +0.30 s from the primary IMU" in text
    assert "stream 'mag0': covers [30.000, 41.900] s, no overlap with the primary IMU" in text
    assert "stream 'baro0': covers [2.000, 13.980] s of the primary IMU's [0.000, 11.999] s (clock offset or cut?)" in text
    assert "stream 'imu-right': accel axis y clipped at +19.62 m/s^2 on 12 samples (saturated?)" in text
    assert len(_warnings(err)) == 4


def test_clean_recording_has_no_warnings(tmp_path, capsys):
    code, err = _cli(capsys, "info", _save(tmp_path, kinematic_recording(12.0, seed=4, noise=True)))
    assert code == 0 and err == ""


def test_recordings_too_short_for_a_window(tmp_path, capsys):
    rec = kinematic_recording(2.0, seed=5, noise=True)
    for role in ("imu", "imu2", "mag", "baro"):
        _cut(rec, role, lambda t: t < 0.6)
    path = _save(tmp_path, rec)
    for method in ("network", "graph-fused", "hybrid"):
        _refused(capsys, f"too short for {method}: tlio needs more than 1 s (one window)", "estimate", path, "--method", method, "--out", tmp_path / "o.tum")
    _cut(rec, "imu", lambda t: t < 0.05)
    _refused(capsys, "one keyframe interval at --keyframe-hz 5", "estimate", _save(tmp_path, rec), "--out", tmp_path / "o.tum")
    assert not (tmp_path / "o.tum").exists()


@pytest.mark.parametrize(
    ("method", "expected"),
    [
        pytest.param("network-fused", "network gets placeholders", marks=pytest.mark.slow),
        ("graph-fused", "those factors are left out"),
    ],
)
def test_missing_streams_warn_for_the_learned_variants(tmp_path, capsys, method, expected):
    rec = kinematic_recording(1.6, seed=6, noise=True)
    rec.mag = rec.baro = None
    out = tmp_path / "e.tum"
    code, err = _cli(capsys, "estimate", _save(tmp_path, rec), "--method", method, "--sensors", "all", "--out", out, "--quiet")
    assert code == 0, err
    assert any("recording has no baro, mag stream" in w and expected in w for w in _warnings(err)), err
    assert len(read_tum(out)) == 16


# ---- evaluate: empty and mismatched trajectories --------------------------------------


def test_evaluate_empty_and_mismatched_trajectories(tmp_path, capsys):
    gt = _tum(tmp_path / "gt.tum", np.arange(0, 10, 0.01))
    (tmp_path / "empty.tum").write_text("")
    _refused(capsys, "empty.tum: no poses in TUM file", "evaluate", "--est", tmp_path / "empty.tum", "--gt", gt)
    (tmp_path / "comments.tum").write_text("# timestamp tx ty tz qx qy qz qw\n\n")
    _refused(capsys, "comments.tum: no poses in TUM file", "evaluate", "--est", gt, "--gt", tmp_path / "comments.tum")
    (tmp_path / "header.csv").write_text("t,px,py,pz,qw,qx,qy,qz\n")
    _refused(capsys, "header.csv: no poses in CSV", "evaluate", "--est", tmp_path / "header.csv", "--gt", gt)
    one = _tum(tmp_path / "one.tum", np.array([3.0]))
    _refused(capsys, "trajectories too short to evaluate (1 estimated", "evaluate", "--est", one, "--gt", gt)
    late = _tum(tmp_path / "late.tum", np.arange(20, 30, 0.1))
    _refused(capsys, "do not overlap in time", "evaluate", "--est", late, "--gt", gt, "--json", tmp_path / "m.json")
    t = np.arange(0, 10, 0.01)
    holed = _tum(tmp_path / "holed.tum", t[(t < 4) | (t > 6)])
    inside = _tum(tmp_path / "inside.tum", np.array([4.5, 5.0, 5.5]))
    _refused(capsys, "fewer than 2 matched poses", "evaluate", "--est", inside, "--gt", holed)
    assert not (tmp_path / "m.json").exists()


# ---- outputs are atomic ---------------------------------------------------------------


def test_failed_runs_leave_existing_outputs_untouched(tmp_path, capsys, recording, monkeypatch):
    out, report = tmp_path / "est.tum", tmp_path / "m.json"
    previous = _tum(out, np.arange(0, 2, 0.1)).read_text()
    report.write_text("{}\n")
    bad = copy.deepcopy(recording)
    bad.imu.accel = bad.imu.accel / 9.81
    _refused(capsys, "in g?", "estimate", _save(tmp_path, bad, "bad.h5"), "--out", out)
    _refused(capsys, "in g?", "evaluate", "--est", out, "--gt", tmp_path / "bad.h5", "--json", report)

    def crash_midway(fname, X, *args, **kwargs):
        fname.write("0.0 partial line")
        raise OSError("disk full")

    monkeypatch.setattr(trajectory_module.np, "savetxt", crash_midway)
    rec = make_recording(duration=1.0)
    with pytest.raises(OSError, match="disk full"):
        main(["estimate", str(_save(tmp_path, rec)), "--method", "strapdown", "--out", str(out)])
    assert out.read_text() == previous and report.read_text() == "{}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.h5", "est.tum", "m.json", "rec.h5"]


# ---- issue 16, class 1: the default estimate reads no ground truth -------------------------------


def test_estimate_reads_no_ground_truth_unless_init_from_truth(tmp_path, capsys):
    rec = kinematic_recording(3.0, seed=7, noise=True)
    rec.ground_truth.p = rec.ground_truth.p.copy()
    rec.ground_truth.p[5:9] = np.nan  # a recording whose truth is unusable: the estimator must not care
    path = _save(tmp_path, rec)
    out = tmp_path / "e.tum"
    code, err = _cli(capsys, "estimate", path, "--method", "strapdown", "--out", out)
    assert code == 0 and err == "", err
    first = out.read_bytes()
    rec.ground_truth.p[5:9] = 1e3  # a different truth: the same estimate, bit for bit
    code, err = _cli(capsys, "estimate", _save(tmp_path, rec, "other.h5"), "--method", "strapdown", "--out", out)
    assert code == 0 and out.read_bytes() == first
    _refused(capsys, "stream 'ground_truth': 'p' has 4 non-finite samples", "estimate", path, "--method", "strapdown", "--init-from-truth", "--out", tmp_path / "t.tum")


# ---- class 2: outputs that would destroy inputs -----------------------------------------------------


def test_outputs_onto_inputs_or_each_other_are_refused(tmp_path, capsys, recording):
    rec_path = _save(tmp_path, recording)
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.h5").symlink_to(rec_path)
    os.link(rec_path, tmp_path / "hard.h5")
    gt = _tum(tmp_path / "gt.tum", np.arange(0, 3, 0.1))
    trial = tmp_path / "trial.hdf5"
    with h5py.File(trial, "w") as f:
        for key, value in (("imu_gyr", np.zeros((200, 3))), ("imu_acc", np.tile([0, 0, 9.81], (200, 1))), ("imu_mag", np.tile([20.0, 0, -40], (200, 1)))):
            f[key] = value
        f.attrs["sampling_rate"] = 100.0
    tlio = tmp_path / "tlio"
    export_tlio(make_recording(duration=3.0), tlio)
    before = {p: p.read_bytes() for p in (rec_path, gt, trial, tlio / "imu0_resampled.npy")}
    for out in (rec_path, tmp_path / "sub" / ".." / "rec.h5", tmp_path / "link.h5", tmp_path / "hard.h5"):
        _refused(capsys, "is the input recording; writing it would destroy the input", "estimate", rec_path, "--method", "strapdown", "--out", out)
    _refused(capsys, "is the input --est", "evaluate", "--est", gt, "--gt", rec_path, "--json", gt)
    _refused(capsys, "is the input --gt", "evaluate", "--est", gt, "--gt", rec_path, "--json", tmp_path / "link.h5")
    _refused(capsys, "is the input trial", "orient", trial, "--out", trial)
    _refused(capsys, "--tum", "simulate", "--duration", "2", "--out", tmp_path / "s.h5", "--tum", tmp_path / "s.h5")
    _refused(capsys, "is inside the output folder --tlio", "simulate", "--duration", "2", "--out", tlio / "rec.h5", "--tlio", tlio)
    _refused(capsys, "would replace imu0_resampled.npy of the input folder recording", "estimate", tlio, "--method", "strapdown", "--out", tlio / "imu0_resampled.npy")
    assert all(p.read_bytes() == data for p, data in before.items())
    assert not (tmp_path / "s.h5").exists()


# ---- class 3: one line instead of a traceback ----------------------------------------------------------


def test_unwritable_and_odd_output_paths(tmp_path, capsys, recording):
    rec_path = _save(tmp_path, recording)
    (tmp_path / "sub").mkdir()
    for out, message in (
        (tmp_path / "sub", "--out " + str(tmp_path / "sub") + ": is an existing folder"),
        ("", "--out: empty path"),
        ("/proc/mario-fg-test/e.tum", "--out: cannot write in /proc"),
        (str(rec_path) + "/e.tum", "is a file, not a folder"),
    ):
        _refused(capsys, message, "estimate", rec_path, "--method", "strapdown", "--out", out)
    _refused(capsys, "--json " + str(tmp_path / "sub") + ": is an existing folder", "evaluate", "--est", rec_path, "--gt", rec_path, "--json", tmp_path / "sub")
    _refused(capsys, "--plot " + str(tmp_path / "f.h5") + ": the figure must be .png", "simulate", "--duration", "2", "--out", tmp_path / "s.h5", "--plot", tmp_path / "f.h5")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["estimate", "REC", "--lag", "nan", "--out", "o.tum"], "argument --lag: 'nan' is not a finite number"),
        (["estimate", "REC", "--lag", "-1", "--out", "o.tum"], "argument --lag: -1 must be > 0"),
        (["estimate", "REC", "--keyframe-hz", "inf", "--out", "o.tum"], "argument --keyframe-hz: 'inf' is not a finite number"),
        (["estimate", "REC", "--keyframe-hz", "0.01", "--out", "o.tum"], "argument --keyframe-hz: 0.01 is out of range: must be in [0.1, 1000] Hz"),
        (["simulate", "--seed", "-1", "--out", "s.h5"], "argument --seed: -1 must be >= 0"),
        (["simulate", "--duration", "inf", "--out", "s.h5"], "argument --duration: 'inf' is not a finite number"),
        (["simulate", "--benchmark", "b", "--subjects", "0"], "argument --subjects: 0 must be >= 1"),
    ],
)
def test_nan_inf_and_negative_options_are_one_line(tmp_path, capsys, argv, message):
    code, err = _cli(capsys, *[str(tmp_path / a) if a in ("REC", "o.tum", "s.h5", "b") else a for a in argv])
    assert code == 2 and err.count("\n") == 1 and message in err and err.startswith(f"mario-fg {argv[0]}: error: "), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda f: f.attrs.__setitem__("start_ns", np.uint64(2**64 - 1)), "start_ns attribute 18446744073709551615 is out of the int64 nanosecond range"),
        (lambda f: f.attrs.__setitem__("start_ns", 1e30), "is out of the int64 nanosecond range"),
        (lambda f: f["imu"].attrs.__setitem__("gyro_noise_density", 0.0), "stream 'imu-right': gyro_noise_density must be a finite positive number, got 0"),
        (lambda f: f["imu"].attrs.__setitem__("gyro_noise_density", np.nan), "gyro_noise_density must be a finite positive number, got nan"),
        (lambda f: (f["imu"].__delitem__("t_ns"), f["imu"].create_dataset("t_ns", shape=(10**12,), dtype="int64", chunks=True)), "'gyro' has 4000 rows, 't_ns' has 1000000000000"),
    ],
)
def test_out_of_range_header_values(tmp_path, capsys, recording, edit, message):
    path = _save(tmp_path, recording)
    with h5py.File(path, "a") as f:
        edit(f)
    _refused(capsys, message, "estimate", path, "--method", "strapdown", "--out", tmp_path / "o.tum")


def _tlio_folder(tmp_path, name: str, calibration: str | None = None, edit=None) -> Path:
    folder = tmp_path / name
    export_tlio(make_recording(duration=3.0), folder)
    if calibration is not None:
        (folder / "calibration.json").write_text(calibration)
    if edit is not None:
        a = np.load(folder / "imu0_resampled.npy")
        edit(a)
        np.save(folder / "imu0_resampled.npy", a)
    return folder


@pytest.mark.parametrize(
    ("calibration", "edit", "message"),
    [
        ("[1, 2]", None, "calibration.json: calibration must be a JSON object, got list"),
        ('{"T_B_Device": [["a", 0, 0, 0]]}', None, "T_B_Device is not a 4x4 matrix of numbers"),
        ('{"T_B_Device": [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]}', None, "T_B_Device is not a rigid transform"),
        (None, lambda a: a.__setitem__((slice(10, 20), slice(7, 11)), 0.0), "qxyzw_World_Device is not a unit quaternion in 10 rows (first: row 10, norm 0)"),
        (None, lambda a: a.__setitem__((30, 8), np.nan), "column qxyzw_World_Device has NaN or Inf in 1 rows, first at row 30"),
        (None, lambda a: a.__setitem__((slice(None), 0), a[:, 0] * 1e-6), "ts_us median step 0.005 gives a 2e+08 Hz IMU (expected 10-20000 Hz): in seconds? multiply by 1e6"),
    ],
)
def test_odd_tlio_folders(tmp_path, capsys, calibration, edit, message):
    _refused(capsys, message, "info", _tlio_folder(tmp_path, "seq", calibration, edit))


@pytest.mark.parametrize(("value", "message"), [("fast", "sampling_rate must be one number in Hz, got 'fast'"), (np.nan, "sampling_rate must be positive, got nan")])
def test_broad_sampling_rate_must_be_a_number(tmp_path, capsys, value, message):
    trial = tmp_path / "trial.hdf5"
    with h5py.File(trial, "w") as f:
        for key in ("imu_gyr", "imu_acc", "imu_mag"):
            f[key] = np.ones((50, 3))
        f.attrs["sampling_rate"] = value
    _refused(capsys, message, "orient", trial, "--out", tmp_path / "o.csv")


def test_sigterm_while_writing_leaves_the_old_output_and_no_temporary_file(tmp_path, capsys, monkeypatch):
    """A real SIGTERM arrives in the middle of writing the output: exit 143, one line, old file intact."""
    rec_path = _save(tmp_path, make_recording(duration=1.0))
    out = _tum(tmp_path / "est.tum", np.arange(0, 2, 0.1))
    previous = out.read_bytes()

    def killed_midway(fname, X, *args, **kwargs):
        fname.write("0.0 partial line")
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(trajectory_module.np, "savetxt", killed_midway)
    code, err = _cli(capsys, "estimate", rec_path, "--method", "strapdown", "--out", out)
    assert code == 143 and err == "mario-fg estimate: terminated by signal 15\n"
    assert out.read_bytes() == previous and sorted(p.name for p in tmp_path.iterdir()) == ["est.tum", "rec.h5"]


@pytest.mark.slow
def test_ctrl_c_during_start_up_is_one_line(tmp_path):
    """SIGINT while the modules load (a fresh interpreter): 'interrupted', no traceback, exit 130."""
    rec_path = _save(tmp_path, make_recording(duration=1.0))
    proc = subprocess.Popen([sys.executable, "-m", "mario_fg.cli", "estimate", rec_path, "--out", str(tmp_path / "o.tum")], stderr=subprocess.PIPE, text=True)
    time.sleep(0.8)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert "Traceback" not in err and proc.returncode in (130, -signal.SIGINT), err
    assert not (tmp_path / "o.tum").exists()


# ---- class 4: silent wrong results: detected or handled ------------------------------------------------


def test_isolated_impossible_samples_are_repaired_with_a_warning(tmp_path, capsys):
    rec = kinematic_recording(6.0, seed=8, noise=True)
    clean = _save(tmp_path, rec, "clean.h5")
    rec.imu.accel = rec.imu.accel.copy()
    rec.imu.gyro = rec.imu.gyro.copy()
    rec.imu.accel[2000, 1] = 1e6
    rec.imu.gyro[3000, 2] = np.float64(0.5).view(np.uint64).__xor__(np.uint64(1 << 62)).view(np.float64)  # a flipped exponent bit: 9e307
    spiked = _save(tmp_path, rec, "spiked.h5")
    outs = {}
    for name, path in (("clean", clean), ("spiked", spiked)):
        outs[name] = tmp_path / f"{name}.tum"
        code, err = _cli(capsys, "estimate", path, "--method", "strapdown", "--init-from-truth", "--out", outs[name])
        assert code == 0, err
    lines = _warnings(err)
    assert len(lines) == 2 and all("replaced by their neighbours (glitch or flipped bit?)" in w for w in lines)
    assert "'accel': 1 sample(s) outside [-400, 400], first at sample 2000 (t = 2.000 s, 1e+06)" in lines[0]
    assert "'gyro': 1 sample(s) outside [-70, 70], first at sample 3000" in lines[1]
    a, b = read_tum(outs["clean"]), read_tum(outs["spiked"])
    assert np.max(np.linalg.norm(a.p - b.p, axis=1)) < 0.01  # repaired: the spiked recording gives the clean estimate
    rec.imu.accel[2000:2020, 1] = 1e6  # a burst is a fault, not a glitch
    _refused(capsys, "'accel' has 20 samples outside [-400, 400], first at sample 2000", "info", _save(tmp_path, rec, "burst.h5"))


def test_stuck_axis_and_slow_deg_per_s_gyro(tmp_path, capsys):
    rec = kinematic_recording(12.0, seed=9, noise=True)
    stuck = copy.deepcopy(rec)
    stuck.imu.accel = stuck.imu.accel.copy()
    stuck.imu.accel[3000:8000, 0] = stuck.imu.accel[3000, 0]
    code, err = _cli(capsys, "info", _save(tmp_path, stuck, "stuck.h5"))
    assert code == 0 and len(_warnings(err)) == 1
    assert "stream 'imu-right': accel axis x stuck at" in err and "for 5.00 s from t = 3.000 s while the other axes move (stuck sensor?)" in err
    from mario_fg.sim import SimConfig, simulate_recording

    slow = simulate_recording(SimConfig(scenario="office", duration=20.0, seed=1))
    slow.imu.gyro = np.degrees(slow.imu.gyro)  # a slow head (seated), in deg/s: the median test alone misses it
    assert np.median(np.linalg.norm(slow.imu.gyro, axis=1)) < 10
    _refused(capsys, "faster than the accelerometer sees it tilt (rad/s gives under 1): gyro in deg/s? multiply by pi/180", "info", _save(tmp_path, slow, "deg.h5"))


def test_trajectory_file_conventions_are_named(tmp_path, capsys):
    rec = kinematic_recording(20.0, seed=10)
    gt = ground_truth_trajectory(rec.ground_truth)
    gt_path = tmp_path / "gt.tum"
    write_tum(gt_path, gt)
    sub = Trajectory(gt.t[::20], gt.p[::20], gt.q[::20])
    cases = {
        "wxyz": (np.column_stack([sub.t, sub.p, sub.q]), "quaternions look stored in w,x,y,z order (TUM wants qx qy qz qw)? reorder the columns"),
        "inverted": (np.column_stack([sub.t, sub.p, sub.q[:, [1, 2, 3, 0]] * [-1, -1, -1, 1]]), "quaternions look inverted (q_B_W instead of q_W_B)? conjugate them"),
        "mm": (np.column_stack([sub.t, 1000 * sub.p, sub.q[:, [1, 2, 3, 0]]]), "positions in millimetres? divide by 1000"),
    }
    for name, (rows, message) in cases.items():
        np.savetxt(tmp_path / f"{name}.tum", rows, fmt="%.9f")
        code, err = _cli(capsys, "evaluate", "--est", tmp_path / f"{name}.tum", "--gt", gt_path)
        assert code == 0 and len(_warnings(err)) == 1 and message in err, err
    write_tum(tmp_path / "good.tum", sub)
    code, err = _cli(capsys, "evaluate", "--est", tmp_path / "good.tum", "--gt", gt_path, "--align", "se3")
    assert code == 0 and err == ""


def test_se3_alignment_that_flips_a_planar_path_is_named(tmp_path, capsys):
    t = np.arange(0, 40, 0.1)
    loop = np.column_stack([5 * np.sin(2 * np.pi * t / 40), 5 - 5 * np.cos(2 * np.pi * t / 40), 1.6 + 0 * t])
    q = np.tile([1.0, 0, 0, 0], (len(t), 1))
    write_tum(tmp_path / "gt.tum", Trajectory(t, loop, q))
    write_tum(tmp_path / "mirrored.tum", Trajectory(t, loop * [1, -1, 1], q))  # turns the wrong way
    code, err = _cli(capsys, "evaluate", "--est", tmp_path / "mirrored.tum", "--gt", tmp_path / "gt.tum", "--align", "se3")
    assert code == 0 and "--align se3 tilts the estimate by 180 deg" in err and "use --align yaw" in err


# ---- class 5: a long gap is refused at once --------------------------------------------------------------


def test_an_hour_long_gap_is_refused_before_anything_is_allocated(tmp_path, capsys):
    rec = kinematic_recording(4.0, seed=11, noise=True)
    for s in rec.streams().values():
        s.t = np.where(s.t > 2.0, s.t + 3600.0, s.t)
    path = _save(tmp_path, rec)
    for method in ("classical", "strapdown"):
        _refused(capsys, "stream 'imu-right': gap of 3600 s at t = 2.000 s, longer than 10 s: the IMU cannot be integrated across it (split", "estimate", path, "--method", method, "--out", tmp_path / "o.tum")
    _refused(capsys, "gap of 3600 s", "estimate", path, "--smoother", "fixed-lag", "--out", tmp_path / "o.tum")


# ---- class 6: messages that name the real cause ----------------------------------------------------------


def test_messages_name_the_real_cause(tmp_path, capsys, recording):
    one = copy.deepcopy(recording)
    _cut(one, "imu", lambda t: t <= t[0])
    _refused(capsys, "stream 'imu-right': 1 sample(s): an IMU stream needs at least 2", "estimate", _save(tmp_path, one, "one.h5"), "--out", tmp_path / "o.tum")
    late = copy.deepcopy(recording)
    for s in late.streams().values():
        s.t = s.t * 1000.0
    late.ground_truth = None
    _refused(capsys, "rate 1 Hz is implausible for an IMU (expected 10-20000 Hz): timestamps 1000x too large?", "estimate", _save(tmp_path, late, "t1000.h5"), "--out", tmp_path / "o.tum")
    (tmp_path / "fifo.tum").unlink(missing_ok=True)
    os.mkfifo(tmp_path / "pipe.tum")
    _refused(capsys, "pipe.tum: is a FIFO (named pipe), not a regular file", "evaluate", "--est", tmp_path / "pipe.tum", "--gt", tmp_path / "pipe.tum")
    _refused(capsys, "/dev/zero: is a character device, not a regular file", "info", "/dev/zero")
    (tmp_path / "a.h5").symlink_to(tmp_path / "b.h5")
    (tmp_path / "b.h5").symlink_to(tmp_path / "a.h5")
    _refused(capsys, "a.h5: symlink loop", "estimate", tmp_path / "a.h5", "--out", tmp_path / "o.tum")
    (tmp_path / "dangling.tum").symlink_to(tmp_path / "nowhere.tum")
    _refused(capsys, "dangling.tum: broken symlink", "evaluate", "--est", tmp_path / "dangling.tum", "--gt", tmp_path / "dangling.tum")
    bom = tmp_path / "bom.csv"
    bom.write_text("\ufefft,px,py,pz,qw,qx,qy,qz\n" + "".join(f"{t:.1f},{t:.1f},0,0,1,0,0,0\n" for t in np.arange(0, 3, 0.1)), encoding="utf-8")
    code, err = _cli(capsys, "evaluate", "--est", bom, "--gt", bom)
    assert code == 0 and err == ""


def test_second_imu_clock_offsets_within_the_graph_search_are_not_warned(tmp_path, capsys):
    rec = kinematic_recording(12.0, seed=4, noise=True)
    rec.imu2.t = rec.imu2.t + 0.05
    code, err = _cli(capsys, "info", _save(tmp_path, rec))
    assert code == 0 and err == ""
    from mario_fg.data.quality import IMU2_COMPENSATED_S
    from mario_fg.graph.config import GraphConfig

    assert GraphConfig().imu2_max_offset_s == IMU2_COMPENSATED_S  # the warning names the range the graph searches
