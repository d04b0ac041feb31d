"""TLIO dataset folders: exact file round trip, conversion to a Recording, split lists, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import kinematic_recording

from mario_fg.data.load import load_any
from mario_fg.data.tlio import (
    export_tlio,
    export_tlio_dataset,
    load_tlio,
    read_split,
    recording_from_tlio,
    tlio_sequence,
    write_tlio,
)
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import strapdown


@pytest.fixture(scope="module")
def rec():
    r = kinematic_recording(duration=6.0)
    r.start_ns = 86_347_942_362
    return r


def test_file_round_trip_is_exact(tmp_path, rec):
    first = export_tlio(rec, tmp_path / "a")
    seq = load_tlio(first)
    second = write_tlio(seq, tmp_path / "b", device_frame="IMU sensor frame of imu-right")
    for name in ("imu0_resampled.npy", "imu0_resampled_description.json", "calibration.json"):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    again = load_tlio(second)
    for key in ("ts_us", "gyro_w", "accel_w", "q_xyzw", "p", "v"):
        np.testing.assert_array_equal(getattr(again, key), getattr(seq, key))
    assert seq.ts_us[0] == pytest.approx(rec.start_ns * 1e-3, abs=1e-3)


def test_recording_from_tlio_inverts_the_export(tmp_path, rec):
    seq = load_tlio(export_tlio(rec, tmp_path / "s"))
    back = recording_from_tlio(seq)
    validate_recording(back, "tlio")
    np.testing.assert_array_equal(back.imu.T_B_S, rec.imu.T_B_S)
    assert back.start_ns == pytest.approx(rec.start_ns, abs=1)
    t_abs = back.imu.t + (back.start_ns - rec.start_ns) * 1e-9
    p_ref = np.column_stack([np.interp(t_abs, rec.ground_truth.t, rec.ground_truth.p[:, k]) for k in range(3)])
    assert np.abs(back.ground_truth.p - p_ref).max() < 1e-6
    v_ref = np.column_stack([np.interp(t_abs, rec.ground_truth.t, rec.ground_truth.v[:, k]) for k in range(3)])
    assert np.abs(back.ground_truth.v - v_ref).max() < 2e-3
    g_ref = np.column_stack([np.interp(t_abs, rec.imu.t, rec.imu.gyro[:, k]) for k in range(3)])
    assert np.abs(back.imu.gyro - g_ref).max() < 1e-9
    again = tlio_sequence(back, rate_hz=200.0)
    n = len(again.ts_us)
    np.testing.assert_allclose(again.ts_us, seq.ts_us[:n], rtol=0, atol=1e-3)
    np.testing.assert_allclose(again.p, seq.p[:n], atol=1e-9)
    np.testing.assert_allclose(again.accel_w, seq.accel_w[:n], atol=1e-9)
    est = strapdown(back)
    assert np.linalg.norm(est.p[-1] - back.ground_truth.p[-1]) < 0.5


def test_dataset_split_lists_and_load_any(tmp_path, rec):
    recs = {f"seq{i}": rec for i in range(3)}
    root = export_tlio_dataset(recs, tmp_path / "tlio", {"train": ["seq0", "seq1"], "val": ["seq2"], "test": []})
    assert read_split(root, "train") == ["seq0", "seq1"]
    assert read_split(root, "val") == ["seq2"] and read_split(root, "test") == []
    assert (root / "all_ids.txt").read_text().split() == ["seq0", "seq1", "seq2"]
    loaded = load_any(root / "seq2")
    assert loaded.ground_truth is not None and loaded.imu.rate_hz == pytest.approx(200.0)
    (root / "val_list.txt").write_text("seq2\nmissing_seq\n")
    with pytest.raises(InputError, match="missing_seq"):
        read_split(root, "val")
    with pytest.raises(InputError, match="split list 'nope'"):
        read_split(root, "nope")
    with pytest.raises(ValueError, match="not exported"):
        export_tlio_dataset(recs, tmp_path / "x", {"train": ["other"]})


@pytest.mark.parametrize(
    "payload, match",
    [(b"\x93NUMPY garbage", "not a readable .npy"), (None, "expected an \\(N, 17\\) array")],
)
def test_bad_npy_is_one_line_input_error(tmp_path, payload, match):
    d = tmp_path / "seq"
    d.mkdir()
    if payload is None:
        np.save(d / "imu0_resampled.npy", np.zeros((5, 16)))
    else:
        (d / "imu0_resampled.npy").write_bytes(payload)
    with pytest.raises(InputError, match=match) as err:
        load_any(d)
    assert "\n" not in str(err.value)
