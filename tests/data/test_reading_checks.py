"""Whole-recording checks of the windowed reader, and loaders that read no ground truth."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from synthetic import kinematic_recording

from mario_fg.data.h5format import save_recording
from mario_fg.data.load import load_any
from mario_fg.data.quality import GYRO_TILT_RATIO_MAX, gyro_tilt_ratio, repair_spikes
from mario_fg.data.tlio import export_tlio
from mario_fg.data.windows import FileWindows
from mario_fg.errors import InputError


def test_file_windows_refuse_a_long_imu_gap_on_opening(tmp_path):
    rec = kinematic_recording(4.0, seed=1, noise=True)
    rec.imu.t = np.where(rec.imu.t > 2.0, rec.imu.t + 600.0, rec.imu.t)
    save_recording(rec, tmp_path / "gap.h5")
    with pytest.raises(InputError, match="gap of 600.001 s at t = 2.000 s, longer than 10 s"):
        FileWindows(tmp_path / "gap.h5")


def test_file_windows_leave_a_bad_stream_out_of_every_window(tmp_path):
    rec = kinematic_recording(4.0, seed=2, noise=True)
    rec.baro.pressure = rec.baro.pressure / 100  # hPa
    save_recording(rec, tmp_path / "hpa.h5")
    with pytest.warns(UserWarning, match=r"in hPa\? multiply by 100\): left out"):
        windows = FileWindows(tmp_path / "hpa.h5")
    assert "baro" not in windows.times
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning per window: the stream is simply not read
        assert windows.window(1.0, 3.0).baro is None


def test_file_windows_warn_like_the_whole_recording(tmp_path):
    rec = kinematic_recording(12.0, seed=4, noise=True)
    rec.imu2.t = rec.imu2.t + 0.3
    rec.mag.t = rec.mag.t + 2.0
    save_recording(rec, tmp_path / "rec.h5")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_any(tmp_path / "rec.h5")
    whole = sorted(str(w.message) for w in caught)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        FileWindows(tmp_path / "rec.h5")
    assert sorted(str(w.message) for w in caught) == whole and len(whole) == 2


def test_tlio_and_blackbird_without_ground_truth(tmp_path, shared_data):
    rec = kinematic_recording(3.0, seed=3, noise=True)
    export_tlio(rec, tmp_path / "seq")
    assert load_any(tmp_path / "seq", ground_truth=False).ground_truth is None
    with_gt = load_any(shared_data / "blackbird" / "val")
    without = load_any(shared_data / "blackbird" / "val", ground_truth=False)
    assert without.ground_truth is None and without.start_ns == with_gt.start_ns
    np.testing.assert_array_equal(without.imu.t, with_gt.imu.t)


def test_spike_repair_interpolates_and_refuses_bursts():
    rec = kinematic_recording(2.0, seed=5, noise=True)
    clean = rec.imu.accel.copy()
    rec.imu.accel = clean.copy()
    rec.imu.accel[[300, 900], 2] = [1e6, -np.float64(1e300)]
    with pytest.warns(UserWarning, match=r"'accel': 2 sample\(s\) outside \[-400, 400\], first at sample 300"):
        repair_spikes(rec.imu, "mem", "imu")
    expected = 0.5 * (clean[[299, 899], 2] + clean[[301, 901], 2])
    np.testing.assert_allclose(rec.imu.accel[[300, 900], 2], expected)
    np.testing.assert_array_equal(np.delete(rec.imu.accel, [300, 900], axis=0), np.delete(clean, [300, 900], axis=0))
    rec.imu.gyro = rec.imu.gyro.copy()
    rec.imu.gyro[100:107, 0] = 100.0
    with pytest.raises(InputError, match="'gyro' has 7 samples outside \\[-70, 70\\], first at sample 100 .*longest run 7"):
        repair_spikes(rec.imu, "mem", "imu")


def test_gyro_tilt_ratio_tells_deg_s_from_rad_s():
    rec = kinematic_recording(20.0, seed=6, noise=True)
    ratio = gyro_tilt_ratio(rec.imu)  # None: this head tilts too little for the test to decide
    rec.imu.gyro = np.degrees(rec.imu.gyro)
    assert ratio is None or ratio < 1.2
    assert gyro_tilt_ratio(rec.imu) > GYRO_TILT_RATIO_MAX
