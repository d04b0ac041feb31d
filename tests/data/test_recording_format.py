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
        (lambda f: f["imu/gyro"].__setitem__((7, 1), np.nan), "'gyro' has 1 non-finite samples, first at sample 7"),
        (lambda f: _replace(f, "imu/accel", f["imu/accel"][()] / 9.81), "median |accel| 1 m/s^2 is not near g (in g?"),
        (lambda f: _replace(f, "imu/gyro", f["imu/gyro"][()] * 0 + 20.0), "in deg/s?"),
        (lambda f: _replace(f, "imu/T_B_S", 2 * np.eye(4)), "T_B_S rotation is not a proper rotation"),
        (lambda f: f.attrs.__setitem__("start_ns", np.uint64(2**64 - 1)), "start_ns attribute 18446744073709551615 is out of the int64"),
        (lambda f: f.attrs.__setitem__("start_ns", "soon"), "start_ns attribute is not an integer"),
        (lambda f: f.attrs.__setitem__("version", "one"), "version attribute is not an integer"),
        (lambda f: f.attrs.__setitem__("metadata", "[1, 2]"), "metadata attribute is JSON but not an object"),
        (lambda f: f["imu"].attrs.__setitem__("gyro_noise_density", 0.0), "gyro_noise_density must be a finite positive number, got 0"),
        (lambda f: f["imu"].attrs.__setitem__("accel_noise_density", np.nan), "accel_noise_density must be a finite positive number, got nan"),
        (lambda f: f["imu"].attrs.__setitem__("accel_bias_random_walk", "high"), "attribute 'accel_bias_random_walk' is not a number"),
        (lambda f: _replace(f, "imu/gyro", f["imu/gyro"][()][:-1]), "stream 'imu': 'gyro' has 3999 rows, 't_ns' has 4000"),
        (lambda f: _replace(f, "imu/accel", 0 * f["imu/accel"][()]), "every accel sample is zero"),
        (lambda f: _replace(f, "ground_truth/p", f["ground_truth/p"][()][:10]), "stream 'ground_truth': 'p' has 10 rows"),
        (lambda f: _replace(f, "ground_truth/q", 2 * f["ground_truth/q"][()]), "quaternions are not unit length"),
        (lambda f: _replace(f, "ground_truth/activity", f["ground_truth/activity"][()] + 5), "activity labels must index"),
        (lambda f: _replace(f, "ground_truth/lower_body/joint_pos", np.zeros((3, 9, 3))), "joint_pos has shape"),
        (lambda f: f["ground_truth/lower_body/joint_rot"].__setitem__((0, 0, 0), np.inf), "joint positions or rotations contain NaN"),
    ],
)
def test_every_validation_error_is_one_line(tmp_path, recording, edit, message):
    path = _edit(tmp_path, recording, edit)
    with pytest.raises(InputError) as info:
        load_recording(path)
    text = str(info.value)
    assert message in text
    assert "\n" not in text and text.startswith(path)


@pytest.mark.parametrize(
    ("edit", "role", "message"),
    [
        (lambda f: _replace(f, "imu2/accel", f["imu2/accel"][()][:-5]), "imu2", "stream 'imu2': 'accel' has 3195 rows, 't_ns' has 3200"),
        (lambda f: _replace(f, "imu2/accel", 0 * f["imu2/accel"][()]), "imu2", "every accel sample is zero (a dead accelerometer)"),
        (lambda f: f["imu2/gyro"].__setitem__((slice(7, 407), 1), np.nan), "imu2", "'gyro' has 400 non-finite samples, first at sample 7"),
        (lambda f: _replace(f, "mag/field", f["mag/field"][()] * 1e-6), "mag", "(in Tesla? multiply by 1e6)"),
        (lambda f: _replace(f, "mag/field", f["mag/field"][()] * 1e-2), "mag", "(in Gauss? multiply by 100)"),
        (lambda f: _replace(f, "mag/t_ns", f["mag/t_ns"][()].astype(float)), "mag", "'t_ns' must be integer"),
        (lambda f: f["mag"].attrs.__setitem__("noise_std", 0.0), "mag", "noise_std must be a finite positive number, got 0"),
        (lambda f: _replace(f, "baro/pressure", f["baro/pressure"][()] / 100), "baro", "(in hPa? multiply by 100)"),
        (lambda f: _replace(f, "baro/pressure", f["baro/pressure"][()] / 1000), "baro", "(in kPa? multiply by 1000)"),
        (lambda f: _replace(f, "baro/temperature", f["baro/temperature"][()][:3]), "baro", "'temperature' has 3 rows"),
    ],
)
def test_bad_auxiliary_streams_are_left_out_with_a_warning(tmp_path, recording, edit, role, message):
    path = _edit(tmp_path, recording, edit)
    with pytest.warns(UserWarning) as record:
        rec = load_recording(path)
    texts = [str(w.message) for w in record if "left out" in str(w.message)]
    assert len(texts) == 1 and message in texts[0] and texts[0].startswith(path), [str(w.message) for w in record]
    assert getattr(rec, role) is None and rec.imu is not None
    assert set(rec.streams()) == {"imu", "imu2", "mag", "baro"} - {role}


@pytest.mark.parametrize(("role", "array"), [("imu2", "gyro"), ("mag", "field"), ("baro", "pressure")])
def test_a_few_nonfinite_auxiliary_samples_are_cut_out(tmp_path, recording, role, array):
    """NaN/Inf in a few (at most 5 %) of an auxiliary stream's samples: those samples go, the stream stays (with a warning)."""
    n = len(getattr(recording, role).t)
    rows = [3, n // 2, n // 2 + 1][: int(0.05 * n)]

    def edit(f):
        x = f[f"{role}/{array}"][()].astype(float)
        x[rows[0]] = np.inf
        x[rows[1:]] = np.nan
        _replace(f, f"{role}/{array}", x)

    path = _edit(tmp_path, recording, edit)
    with pytest.warns(UserWarning, match=f"': {len(rows)} samples with NaN/Inf values cut out"):
        rec = load_recording(path)
    kept = getattr(rec, role)
    assert kept is not None and len(kept.t) == n - len(rows)
    assert np.isfinite(getattr(kept, array)).all()
    np.testing.assert_allclose(kept.t, np.delete(getattr(recording, role).t, rows), atol=1e-6)


def test_ground_truth_false_never_opens_the_group(tmp_path, recording, monkeypatch):
    """``ground_truth=False``: ``/ground_truth`` is never looked up, so even garbage there cannot matter."""
    path = _edit(tmp_path, recording, lambda f: (_replace(f, "ground_truth/p", np.full((7, 2), np.nan)), _replace(f, "ground_truth/t_ns", np.zeros(3))))
    with pytest.raises(InputError, match="ground_truth"):
        load_recording(path)
    touched = []
    for cls in (h5py.File, h5py.Group):
        for name in ("__getitem__", "get", "__contains__"):
            original = getattr(cls, name)

            def spy(self, key, *args, _original=original, **kwargs):
                touched.append(f"{self.name}/{key}")
                return _original(self, key, *args, **kwargs)

            monkeypatch.setattr(cls, name, spy)
    rec = load_recording(path, ground_truth=False)
    assert rec.ground_truth is None and len(rec.imu.t) == 4000
    assert touched and not any("ground_truth" in k for k in touched), [k for k in touched if "ground_truth" in k]
    from mario_fg.data.load import load_any
    from mario_fg.data.windows import FileWindows

    assert load_any(path, ground_truth=False).ground_truth is None
    windows = FileWindows(path, ground_truth=False)
    assert "ground_truth" not in windows.times and windows.window(0.5, 1.5).ground_truth is None
    assert not any("ground_truth" in k for k in touched)


def test_claimed_sizes_are_checked_before_reading(tmp_path, recording):
    def claim(group: str, key: str, shape: tuple):
        def edit(f):
            del f[f"{group}/{key}"]
            f[group].create_dataset(key, shape=shape, dtype="int64" if key == "t_ns" else "float64", chunks=True)
        return edit

    def claim_all(f):
        for key, shape in (("t_ns", (10**12,)), ("gyro", (10**12, 3)), ("accel", (10**12, 3)), ("temperature", (10**12,))):
            claim("imu", key, shape)(f)

    path = _edit(tmp_path, recording, claim_all)
    with pytest.raises(InputError, match=r"stream 'imu': dataset 't_ns' claims shape \(1000000000000,\) \(7.45e\+03 GiB\) but stores 0 MiB"):
        load_recording(path)
    path = _edit(tmp_path, recording, claim("imu", "gyro", (10**12, 3)))
    with pytest.raises(InputError, match="stream 'imu': 'gyro' has 1000000000000 rows, 't_ns' has 4000"):
        load_recording(path)


def test_missing_and_corrupt_files(tmp_path, recording):
    with pytest.raises(InputError, match="file not found"):
        load_recording(tmp_path / "absent.h5")
    with pytest.raises(InputError, match="is a folder, expected a file"):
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
        r.imu.t = r.imu.t.copy()
        r.imu.t[3] = np.nan

    def bad_last_row(r):
        r.imu.T_B_S = r.imu.T_B_S.copy()
        r.imu.T_B_S[3, 0] = 1.0

    def bad_shape_extrinsic(r):
        r.imu.T_B_S = np.eye(3)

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
