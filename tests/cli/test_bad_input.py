"""Every bad input of issue 8 through the real command line: one line, exit 2, no output.

Refusals print ``mario-fg CMD: error: ...`` as the only stderr line; degraded but usable
input (gaps, clock offsets, clipping, missing streams) runs and prints one warning line per
finding. Load-level cases of the HDF5 format live in ``tests/data/test_recording_format.py``;
here each category goes through ``mario_fg.cli.main`` once.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from synthetic import kinematic_recording, make_recording

import mario_fg.data.trajectory as trajectory_module
from mario_fg.cli import main
from mario_fg.data.h5format import save_recording
from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory, read_tum, write_tum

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
    s = getattr(rec, role)
    sel = keep(s.t)
    for name in ("t", "gyro", "accel", "field", "pressure", "temperature"):
        x = getattr(s, name, None)
        if x is not None:
            setattr(s, name, x[sel])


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
    _refused(capsys, "shorter than one keyframe interval", "estimate", tmp_path / "cut.vrs", "--out", tmp_path / "o.tum")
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
    (lambda r: r.imu2.gyro.__setitem__((slice(7, 9), 1), np.inf), "imu2", "'gyro' has 2 non-finite samples, first at sample 7"),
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
    assert est.t[0] < 0.01 and est.t[-1] > 3.9 and np.all(np.isfinite(est.p))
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
    _refused(capsys, "shorter than one keyframe interval at --keyframe-hz 10", "estimate", _save(tmp_path, rec), "--out", tmp_path / "o.tum")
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
