"""Save/load round trip of the HDF5 recording format and its one-line errors."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from synthetic import make_recording

from mario_fg.data import load_recording, save_recording
from mario_fg.data.h5format import FORMAT_VERSION
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError


def _assert_same(a, b) -> None:
    for role in ("imu", "imu2"):
        sa, sb = getattr(a, role), getattr(b, role)
        assert sa.name == sb.name
        np.testing.assert_allclose(sa.t, sb.t, atol=5e-10, rtol=0)
        for key in ("gyro", "accel", "T_B_S", "temperature"):
            np.testing.assert_array_equal(getattr(sa, key), getattr(sb, key))
        assert sa.noise == sb.noise
    np.testing.assert_array_equal(a.mag.field, b.mag.field)
    np.testing.assert_array_equal(a.baro.pressure, b.baro.pressure)
    np.testing.assert_array_equal(a.baro.temperature, b.baro.temperature)
    assert a.mag.noise_std == b.mag.noise_std and a.baro.noise_std == b.baro.noise_std
    ga, gb = a.ground_truth, b.ground_truth
    for key in ("p", "q", "v", "activity"):
        np.testing.assert_array_equal(getattr(ga, key), getattr(gb, key))
    assert ga.activity_names == gb.activity_names
    np.testing.assert_array_equal(ga.lower_body.joint_pos, gb.lower_body.joint_pos)
    np.testing.assert_array_equal(ga.lower_body.joint_rot, gb.lower_body.joint_rot)
    assert a.start_ns == b.start_ns and a.metadata == b.metadata


def test_round_trip_is_exact(tmp_path, recording):
    path = tmp_path / "rec.h5"
    save_recording(recording, path)
    loaded = load_recording(path)
    _assert_same(recording, loaded)
    save_recording(loaded, tmp_path / "again.h5")
    again = load_recording(tmp_path / "again.h5")
    for role in ("imu", "imu2", "mag", "baro"):
        np.testing.assert_array_equal(getattr(loaded, role).t, getattr(again, role).t)


def test_optional_streams_absent(tmp_path):
    rec = make_recording()
    rec.imu2 = rec.mag = rec.baro = rec.ground_truth = None
    save_recording(rec, tmp_path / "imu_only.h5")
    loaded = load_recording(tmp_path / "imu_only.h5")
    assert set(loaded.streams()) == {"imu"} and loaded.ground_truth is None


def test_save_is_atomic_on_failure(tmp_path, recording):
    path = tmp_path / "rec.h5"
    save_recording(recording, path)
    before = path.read_bytes()
    recording.metadata = {"bad": object()}
    with pytest.raises(TypeError):
        save_recording(recording, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["rec.h5"]


def _edit(tmp_path, recording, edit) -> str:
    path = tmp_path / "rec.h5"
    save_recording(recording, path)
    with h5py.File(path, "a") as f:
        edit(f)
    return str(path)


def _replace(f, key, value):
    del f[key]
    f[key] = value


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda f: f.attrs.__setitem__("format", "other"), "not a mario-fg recording"),
        (lambda f: f.attrs.__setitem__("version", FORMAT_VERSION + 1), "unsupported recording format version"),
        (lambda f: f.attrs.__setitem__("metadata", "{not json"), "metadata attribute is not valid JSON"),
        (lambda f: f.__delitem__("imu"), "stream 'imu': missing"),
        (lambda f: f["imu"].__delitem__("gyro"), "stream 'imu': missing required dataset 'gyro'"),
        (lambda f: _replace(f, "imu/t_ns", f["imu/t_ns"][()].astype(float)), "integer nanoseconds"),
        (lambda f: _replace(f, "imu/t_ns", f["imu/t_ns"][()][::-1]), "stream 'imu-right': timestamps not strictly increasing"),
        (lambda f: _replace(f, "imu2/accel", f["imu2/accel"][()][:-5]), "stream 'imu-left': 'accel' has shape"),
        (lambda f: f["imu/gyro"].__setitem__((7, 1), np.nan), "'gyro' has 1 non-finite samples, first at sample 7"),
        (lambda f: _replace(f, "imu/accel", f["imu/accel"][()] / 9.81), "median |accel| 1 m/s^2 is not near g (in g?"),
        (lambda f: _replace(f, "imu/gyro", f["imu/gyro"][()] * 0 + 20.0), "in deg/s?"),
        (lambda f: _replace(f, "imu/T_B_S", 2 * np.eye(4)), "T_B_S rotation is not a proper rotation"),
        (lambda f: _replace(f, "mag/field", f["mag/field"][()] * 1e-6), "(in Tesla? multiply by 1e6)"),
        (lambda f: _replace(f, "mag/field", f["mag/field"][()] * 1e-2), "(in Gauss? multiply by 100)"),
        (lambda f: _replace(f, "baro/pressure", f["baro/pressure"][()] / 100), "(in hPa? multiply by 100)"),
        (lambda f: _replace(f, "baro/pressure", f["baro/pressure"][()] / 1000), "(in kPa? multiply by 1000)"),
        (lambda f: _replace(f, "baro/temperature", f["baro/temperature"][()][:3]), "'temperature' has shape"),
        (lambda f: _replace(f, "ground_truth/q", 2 * f["ground_truth/q"][()]), "quaternions are not unit length"),
        (lambda f: _replace(f, "ground_truth/activity", f["ground_truth/activity"][()] + 5), "activity labels must index"),
        (lambda f: _replace(f, "ground_truth/lower_body/joint_pos", np.zeros((3, 9, 3))), "joint_pos has shape"),
        (lambda f: f["ground_truth/lower_body/joint_rot"].__setitem__((0, 0, 0), np.inf), "joint positions or rotations contain NaN"),
        (lambda f: _replace(f, "mag/t_ns", np.zeros(3)), "'t_ns' must be integer"),
    ],
)
def test_every_validation_error_is_one_line(tmp_path, recording, edit, message):
    path = _edit(tmp_path, recording, edit)
    with pytest.raises(InputError) as info:
        load_recording(path)
    text = str(info.value)
    assert message in text
    assert "\n" not in text and text.startswith(path)


def test_missing_and_corrupt_files(tmp_path, recording):
    with pytest.raises(InputError, match="file not found"):
        load_recording(tmp_path / "absent.h5")
    with pytest.raises(InputError, match="not a regular file"):
        load_recording(tmp_path)
    path = tmp_path / "rec.h5"
    save_recording(recording, path)
    data = path.read_bytes()
    (tmp_path / "truncated.h5").write_bytes(data[: len(data) // 3])
    with pytest.raises(InputError, match="truncated or corrupt"):
        load_recording(tmp_path / "truncated.h5")
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(InputError, match="not a readable HDF5 file"):
        load_recording(tmp_path / "text.h5")


def _in_memory_cases():
    def empty_times(r):
        r.imu.t, r.imu.gyro, r.imu.accel = r.imu.t[:0], r.imu.gyro[:0], r.imu.accel[:0]

    def nan_time(r):
        r.baro.t = r.baro.t.copy()
        r.baro.t[3] = np.nan

    def bad_last_row(r):
        r.imu2.T_B_S = r.imu2.T_B_S.copy()
        r.imu2.T_B_S[3, 0] = 1.0

    def bad_shape_extrinsic(r):
        r.mag.T_B_S = np.eye(3)

    def nan_velocity(r):
        r.ground_truth.v = r.ground_truth.v.copy()
        r.ground_truth.v[10, 2] = np.inf

    def nan_imu_temperature(r):
        r.imu.temperature = r.imu.temperature.copy()
        r.imu.temperature[5] = np.nan

    return [
        (empty_times, "timestamps must be a non-empty 1-D array"),
        (nan_time, "timestamps contain NaN or Inf"),
        (bad_last_row, "T_B_S last row must be [0 0 0 1]"),
        (bad_shape_extrinsic, "T_B_S must be a finite 4x4 matrix"),
        (nan_velocity, "'v' has 1 non-finite samples, first at sample 10"),
        (nan_imu_temperature, "'temperature' has 1 non-finite samples"),
    ]


@pytest.mark.parametrize(("edit", "message"), _in_memory_cases())
def test_in_memory_validation_errors(edit, message):
    rec = make_recording()
    edit(rec)
    with pytest.raises(InputError) as info:
        validate_recording(rec, "mem")
    assert message in str(info.value) and str(info.value).startswith("mem: stream '")
