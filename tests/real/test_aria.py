"""Aria VRS loader on the shared real Gen1 and Gen2 recordings."""

from __future__ import annotations

import functools
import json
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mario_fg.cli import main
from mario_fg.data.aria import INSTALL_HINT, imu_valid_times, load_vrs, open_vrs
from mario_fg.data.load import load_any
from mario_fg.data.resample import interp_columns
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.geometry import rotation_from_wxyz
from mario_fg.preprocess.mag import dip_angle

NOMINAL_HZ = {
    "Gen1": {"imu": 1000.0, "imu2": 800.0, "mag": 10.0, "baro": 50.0},
    "Gen2": {"imu": 800.0, "imu2": 800.0, "mag": 100.0, "baro": 50.0},
}
RATE_TOLERANCE = {"imu": 0.01, "imu2": 0.01, "mag": 0.01, "baro": 0.01}
GEN1_MAG_TOLERANCE = 0.03
"""The Gen1 sample's magnetometer really runs at 9.78 Hz (steady 102.25 ms steps), 2.2 % below its
nominal 10 Hz: the only stream outside 1 %, so it alone gets 3 %."""


@functools.cache
def _load(path: str):
    return load_vrs(path)


@pytest.fixture(params=["gen1", "gen2"])
def vrs(request):
    return request.getfixturevalue(f"{request.param}_vrs")


def test_streams_rates_and_validation(vrs):
    rec = _load(str(vrs))
    version = rec.metadata["device_version"]
    assert set(rec.streams()) == {"imu", "imu2", "mag", "baro"}
    assert rec.imu.name == "imu-right" and rec.imu2.name == "imu-left"
    for role, s in rec.streams().items():
        nominal = NOMINAL_HZ[version][role]
        assert rec.metadata["nominal_rate_hz"][s.name] == nominal
        tol = GEN1_MAG_TOLERANCE if (version, role) == ("Gen1", "mag") else RATE_TOLERANCE[role]
        assert s.rate_hz == pytest.approx(nominal, rel=tol), role
        assert np.all(np.diff(s.t) > 0) and s.t[0] >= 0.0
    validate_recording(rec, "again")


def test_units_plausible(vrs):
    rec = _load(str(vrs))
    for imu in (rec.imu, rec.imu2):
        assert np.mean(np.linalg.norm(imu.accel, axis=1)) == pytest.approx(9.81, abs=0.6)
        assert np.median(np.linalg.norm(imu.gyro, axis=1)) < 5.0
    field = np.linalg.norm(rec.mag.field, axis=1)
    assert 20.0 < field.min() and field.max() < 100.0
    assert 90_000.0 < rec.baro.pressure.min() and rec.baro.pressure.max() < 105_000.0
    assert np.ptp(rec.baro.pressure) < 50.0


def test_extrinsics_equal_factory_cpf_transforms(vrs, projectaria):
    rec = _load(str(vrs))
    provider = open_vrs(vrs)
    calib = provider.get_device_calibration()
    for s in (rec.imu, rec.imu2):
        np.testing.assert_allclose(s.T_B_S, calib.get_transform_cpf_sensor(s.name).to_matrix(), atol=1e-12)
    T_cpf_device = np.linalg.inv(calib.get_transform_device_cpf().to_matrix())
    np.testing.assert_allclose(rec.baro.T_B_S, T_cpf_device, atol=1e-12)
    mag_frame = T_cpf_device @ np.diag([-1.0, 1.0, -1.0, 1.0]) if rec.metadata["device_version"] == "Gen1" else T_cpf_device
    np.testing.assert_allclose(rec.mag.T_B_S, mag_frame, atol=1e-12)


def test_rectification_matches_projectaria(vrs, projectaria):
    rec = _load(str(vrs))
    provider = open_vrs(vrs)
    calib = provider.get_device_calibration()
    for s in (rec.imu, rec.imu2):
        sid = provider.get_stream_id_from_label(s.name)
        ic = calib.get_imu_calib(s.name)
        shift_ns = round(rec.metadata["time_shifts_s"][s.name] * 1e9)
        accel_lag_ns = (ic.get_time_offset_sec_device_accel() - ic.get_time_offset_sec_device_gyro()) * 1e9
        for i in (2, 7, len(s.t) - 3):
            d = [provider.get_imu_data_by_index(sid, k) for k in range(i - 2, i + 3)]
            np.testing.assert_allclose(s.gyro[i], ic.raw_to_rectified_gyro(np.array(d[2].gyro_radsec)), atol=1e-12)
            stamps = np.array([x.capture_timestamp_ns for x in d], dtype=np.float64)
            accel = np.array([ic.raw_to_rectified_accel(np.array(x.accel_msec2)) for x in d])
            at_gyro_instant = [np.interp(stamps[2], stamps - accel_lag_ns, accel[:, k]) for k in range(3)]
            np.testing.assert_allclose(s.accel[i], at_gyro_instant, atol=1e-9)
            assert rec.start_ns + round(s.t[i] * 1e9) == d[2].capture_timestamp_ns + shift_ns
    sid = provider.get_stream_id_from_label("mag0")
    d = provider.get_magnetometer_data_by_index(sid, 1)
    ref = calib.get_magnetometer_calib("mag0").raw_to_rectified(np.array(d.mag_tesla)) * 1e6
    np.testing.assert_allclose(rec.mag.field[1], ref, atol=1e-9)
    sid = provider.get_stream_id_from_label("baro0")
    d = provider.get_barometer_data_by_index(sid, 2)
    assert rec.baro.pressure[2] == pytest.approx(calib.get_barometer_calib("baro0").raw_to_rectified(d.pressure), abs=1e-6)


def test_factory_time_offsets_align_the_two_gen1_imus(gen1_vrs):
    """The documented relation t = stamp - dt_gyro - 0.5 period (imu-right 4.6 ms, imu-left 2.5 ms)
    makes the two gyros agree best at zero lag; on the raw stamps the best lag is about 2.2 ms."""
    rec = _load(str(gen1_vrs))
    shifts = rec.metadata["time_shifts_s"]
    assert shifts["imu-right"] == pytest.approx(-0.00462, abs=2e-5) and shifts["imu-left"] == pytest.approx(-0.00245, abs=2e-5)
    assert shifts["mag0"] == -0.005
    t = rec.imu2.t[(rec.imu2.t > rec.imu.t[0] + 0.02) & (rec.imu2.t < rec.imu.t[-1] - 0.02)]
    w2 = interp_columns(t, rec.imu2.t, rec.imu2.gyro @ rec.imu2.T_B_S[:3, :3].T)
    w1 = rec.imu.gyro @ rec.imu.T_B_S[:3, :3].T
    lags_ms = np.arange(-4.0, 4.01, 0.25)
    rms = [np.sqrt(np.mean(np.sum((interp_columns(t + lag * 1e-3, rec.imu.t, w1) - w2) ** 2, axis=1))) for lag in lags_ms]
    assert abs(lags_ms[int(np.argmin(rms))]) <= 0.25
    raw_lag = shifts["imu-left"] - shifts["imu-right"]
    rms_raw = np.sqrt(np.mean(np.sum((interp_columns(t - raw_lag, rec.imu.t, w1) - w2) ** 2, axis=1)))
    assert min(rms) < 0.7 * rms_raw


def test_imu_valid_times_moves_stamps_and_resamples_accel():
    """Stamps s -> s - dt_gyro - period/2; the accelerometer (valid at s - dt_accel - period/2) is
    interpolated onto those instants: a ramp a(s) = s reads s - (dt_gyro - dt_accel) there."""
    stamps = np.arange(0, 20_000_000, 1_000_000, dtype=np.int64)
    ramp = np.column_stack([stamps * 1e-9] * 3)
    t, accel = imu_valid_times(stamps, ramp, dt_accel=0.003, dt_gyro=0.004, period_s=0.001)
    np.testing.assert_array_equal(t, stamps - 4_500_000)
    np.testing.assert_allclose(accel[1:, 0], stamps[1:] * 1e-9 - 0.001, atol=1e-12)
    t0, a0 = imu_valid_times(stamps[:0], ramp[:0], 0.003, 0.004, 0.001)
    assert len(t0) == 0 and a0.shape == (0, 3)


def test_gen1_magnetic_dip_is_northern_and_field_world_fixed(gen1_vrs):
    """Gen1 mag0 in the device frame turned 180° about y: dip +50..+70° (the former imu-left frame gave
    about -12°), and the field carried back to the first attitude by the gyro stays within 2 µT RMS."""
    rec = _load(str(gen1_vrs))
    field_B = rec.mag.field @ rec.mag.T_B_S[:3, :3].T
    f_B = rec.imu2.accel @ rec.imu2.T_B_S[:3, :3].T
    up = np.array([f_B[np.abs(rec.imu2.t - t) <= 0.05].mean(axis=0) for t in rec.mag.t])
    dip = np.degrees(dip_angle(field_B, up))
    assert 50.0 < np.mean(dip) < 70.0 and np.all(dip > 40.0)
    w = rec.imu2.gyro @ rec.imu2.T_B_S[:3, :3].T
    steps = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) * np.diff(rec.imu2.t)[:, None])
    chain = [Rotation.identity()]
    for r in steps:
        chain.append(chain[-1] * r)
    ok = (rec.mag.t >= rec.imu2.t[0]) & (rec.mag.t <= rec.imu2.t[-1])
    m = Slerp(rec.imu2.t, Rotation.concatenate(chain))(rec.mag.t[ok]).apply(field_B[ok])
    assert np.sqrt(np.mean(np.sum((m - m.mean(axis=0)) ** 2, axis=1))) < 2.0


def test_gen2_imu_temperatures_gen1_baro_temperature(gen1_vrs, gen2_vrs):
    g1, g2 = _load(str(gen1_vrs)), _load(str(gen2_vrs))
    assert g1.imu.temperature is None and 10.0 < np.median(g1.baro.temperature) < 50.0
    assert 10.0 < np.median(g2.imu.temperature) < 50.0 and g2.baro.temperature is None


@pytest.mark.parametrize("content", [b"not a vrs file\n", None])
def test_corrupt_vrs_is_one_line_input_error(tmp_path, gen1_vrs, content):
    bad = tmp_path / "bad.vrs"
    bad.write_bytes(content if content is not None else gen1_vrs.read_bytes()[:3000])
    with pytest.raises(InputError) as err:
        load_any(bad)
    assert "bad.vrs" in str(err.value) and "\n" not in str(err.value)


def test_missing_projectaria_gives_install_hint(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "projectaria_tools", None)
    path = tmp_path / "x.vrs"
    path.write_bytes(b"x")
    with pytest.raises(InputError, match="mario-fg\\[aria\\]") as err:
        load_any(path)
    assert INSTALL_HINT in str(err.value) and "\n" not in str(err.value)


def test_cli_info_and_strapdown_estimate_on_vrs(tmp_path, gen1_vrs, capsys):
    assert main(["info", str(gen1_vrs), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["streams"]["imu"]["name"] == "imu-right" and info["duration_s"] == pytest.approx(0.4, abs=0.01)
    out = tmp_path / "sd.tum"
    assert main(["estimate", str(gen1_vrs), "--method", "strapdown", "--out", str(out)]) == 0
    rows = np.loadtxt(out)
    assert rows.shape[0] == pytest.approx(0.4 * 200, abs=2) and np.all(np.isfinite(rows))
    assert np.linalg.norm(rows[-1, 1:4]) < 0.5
    capsys.readouterr()
    assert main(["estimate", str(gen1_vrs), "--method", "classical", "--keyframe-hz", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "too short" in err and len(err.splitlines()) == 1


def _shifted_mps_csv(src, dst, shift_us: int) -> None:
    """Copy an MPS CSV with ``tracking_timestamp_us`` moved by ``shift_us`` (so it overlaps a VRS)."""
    lines = src.read_text().splitlines()
    col = lines[0].split(",").index("tracking_timestamp_us")
    out = [lines[0]]
    for line in lines[1:]:
        f = line.split(",")
        f[col] = str(int(f[col]) + shift_us)
        out.append(",".join(f))
    dst.write_text("\n".join(out) + "\n")


def test_nymeria_layout_autodetected_with_mps_ground_truth(tmp_path, gen1_vrs, mps_sample, capsys):
    head = tmp_path / "seq" / "recording_head"
    (head / "data").mkdir(parents=True)
    (head / "mps" / "slam").mkdir(parents=True)
    (head / "data" / "motion.vrs").symlink_to(gen1_vrs)
    provider_start_ns = _load(str(gen1_vrs)).start_ns
    first_us = int(open(mps_sample / "closed_loop_trajectory.csv").readlines()[1].split(",")[1])
    shift_us = provider_start_ns // 1000 - first_us - 100_000
    _shifted_mps_csv(mps_sample / "closed_loop_trajectory.csv", head / "mps" / "slam" / "closed_loop_trajectory.csv", shift_us)
    rec = load_any(tmp_path / "seq")
    gt = rec.ground_truth
    assert gt is not None and rec.metadata["ground_truth"]["kind"] == "closed_loop"
    assert gt.t[0] == pytest.approx((first_us + shift_us) * 1e-6 - rec.start_ns * 1e-9, abs=1e-9)
    assert gt.t[0] == pytest.approx(-0.1, abs=1e-3)
    up_of_cpf = rotation_from_wxyz(gt.q).apply([0.0, 1.0, 0.0])
    assert np.median(up_of_cpf[:, 2]) > 0.8
    validate_recording(rec, "nymeria layout")
    est = tmp_path / "est.tum"
    assert main(["estimate", str(tmp_path / "seq"), "--method", "strapdown", "--out", str(est)]) == 0
    assert main(["evaluate", "--est", str(est), "--gt", str(tmp_path / "seq")]) == 0
    assert "matched poses over 0.40 s" in capsys.readouterr().out


def test_aea_layout_and_mismatched_mps_is_an_error(tmp_path, gen1_vrs, mps_sample):
    seq = tmp_path / "loc1_script1_seq1_rec1"
    seq.mkdir()
    (seq / "recording.vrs").symlink_to(gen1_vrs)
    rec = load_any(seq)
    assert rec.ground_truth is None and rec.imu.name == "imu-right"
    (seq / "mps" / "slam").mkdir(parents=True)
    (seq / "mps" / "slam" / "closed_loop_trajectory.csv").symlink_to(mps_sample / "closed_loop_trajectory.csv")
    with pytest.raises(InputError, match="does not overlap") as err:
        load_any(seq)
    assert "\n" not in str(err.value)
