"""Simulated recordings as data: determinism, file round trips, exports, sensor models, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.data.h5format import load_recording, save_recording
from mario_fg.data.tlio import load_tlio
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.geometry import heading, rotation_from_wxyz
from mario_fg.sim import SimConfig, default_recording, simulate, simulate_recording
from mario_fg.sim.activities import make_schedule
from mario_fg.sim.benchmark import split_subjects
from mario_fg.sim.config import ImuConfig
from mario_fg.sim.magnetometer import earth_field
from mario_fg.sim.person import sample_subject


@pytest.fixture(scope="module")
def short():
    return simulate_recording(SimConfig(scenario="mixed", duration=30.0, seed=7))


def _arrays(rec):
    out = [rec.imu.gyro, rec.imu.accel, rec.imu2.accel, rec.mag.field, rec.baro.pressure, rec.ground_truth.p]
    return out + [rec.ground_truth.lower_body.joint_pos]


def test_deterministic_per_seed(short):
    again = simulate_recording(SimConfig(scenario="mixed", duration=30.0, seed=7))
    for a, b in zip(_arrays(short), _arrays(again), strict=True):
        np.testing.assert_array_equal(a, b)
    other = simulate_recording(SimConfig(scenario="mixed", duration=30.0, seed=8))
    assert not np.allclose(short.ground_truth.p[-1], other.ground_truth.p[-1])


def test_default_recording_loads_and_round_trips(tmp_path):
    rec = default_recording()
    assert rec.duration == pytest.approx(60.0, abs=0.01)
    path = tmp_path / "default.h5"
    save_recording(rec, path)
    back = load_recording(path)
    for a, b in zip(_arrays(rec), _arrays(back), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(back.imu.t, rec.imu.t, atol=1e-9)
    assert back.metadata["scenario"] == "walk" and back.metadata["seed"] == 0
    assert back.metadata["subject"]["height"] == rec.metadata["subject"]["height"]
    assert back.ground_truth.activity_names == rec.ground_truth.activity_names
    assert back.imu.name == "imu-right" and back.imu2.name == "imu-left"
    assert back.mag.name == "mag0" and back.baro.name == "baro0"


def test_native_rates_and_units(short):
    assert short.imu.rate_hz == pytest.approx(1000.0, rel=1e-3)
    assert short.imu2.rate_hz == pytest.approx(800.0, rel=1e-3)
    assert short.mag.rate_hz == pytest.approx(10.0, rel=1e-3)
    assert short.baro.rate_hz == pytest.approx(50.0, rel=1e-3)
    gt = short.ground_truth
    assert 1.0 / np.median(np.diff(gt.t)) == pytest.approx(1000.0, rel=1e-6)
    assert 1.0 / np.median(np.diff(gt.lower_body.t)) >= 60.0
    validate_recording(short, "sim")


def test_noise_matches_configuration():
    cfg = SimConfig(scenario="office", duration=20.0, seed=3)
    noisy = simulate(cfg).recording
    ideal = simulate(SimConfig(scenario="office", duration=20.0, seed=3, noise_free=True))
    imu = noisy.imu
    # the white-noise part: high-pass by differencing, std of differences = sqrt(2) sigma
    sigma_g = cfg.imu.gyro_noise_density * np.sqrt(cfg.imu.rate_hz)
    residual = imu.gyro - ideal.trajectory.evaluate(imu.t).omega @ imu.T_B_S[:3, :3]
    d = np.diff(residual, axis=0)
    assert np.std(d) / np.sqrt(2) == pytest.approx(sigma_g, rel=0.2)
    bias = noisy.metadata["sensor_errors"]["imu-right"]["gyro_bias"]
    np.testing.assert_allclose(np.mean(residual, axis=0), bias, atol=0.01 * np.abs(bias).max() + 2e-3)


def test_magnetometer_noise_free_measures_earth_field():
    sim = simulate(SimConfig(scenario="walk", duration=30.0, seed=4, noise_free=True))
    mag = sim.recording.mag
    cfg = SimConfig()
    np.testing.assert_allclose(np.linalg.norm(mag.field, axis=1), cfg.site.field_strength_ut, rtol=1e-9)
    _, R_w_b = sim.trajectory.pose(mag.t)
    b_w = np.einsum("nij,nj->ni", R_w_b @ mag.T_B_S[:3, :3], mag.field)
    np.testing.assert_allclose(b_w, np.tile(earth_field(cfg.site), (len(mag.t), 1)), atol=1e-9)
    # dip: inclination below the horizon; horizontal part points to magnetic north
    inc = np.degrees(np.arctan2(-b_w[:, 2], np.linalg.norm(b_w[:, :2], axis=1)))
    np.testing.assert_allclose(inc, cfg.site.inclination_deg, atol=1e-9)
    az = np.degrees(np.arctan2(b_w[:, 1], b_w[:, 0]))
    np.testing.assert_allclose(az, cfg.site.north_yaw_deg - cfg.site.declination_deg, atol=1e-9)


def test_magnetometer_disturbances_and_iron_change_the_field(short):
    norm = np.linalg.norm(short.mag.field, axis=1)
    assert np.ptp(norm) > 2.0, "indoor disturbances and hard iron must show in the field norm"
    assert short.metadata["sensor_errors"]["mag0"]["dipoles"] >= 1


def test_barometer_noise_level():
    sim = simulate(SimConfig(scenario="office", duration=60.0, seed=5))
    baro = sim.recording.baro
    d = np.diff(baro.pressure)
    assert np.median(np.abs(d)) / (0.6745 * np.sqrt(2)) == pytest.approx(SimConfig().baro.noise_std, rel=0.25)
    assert baro.temperature is not None and np.all(np.diff(baro.temperature[::50]) > -0.1)


def test_ground_truth_quaternion_and_heading_consistent(short):
    gt = short.ground_truth
    R = rotation_from_wxyz(gt.q).as_matrix()
    np.testing.assert_allclose(np.linalg.norm(gt.q, axis=1), 1.0, atol=1e-12)
    dp = np.gradient(gt.p, gt.t, axis=0)
    np.testing.assert_allclose(dp[1:-1], gt.v[1:-1], atol=2e-3)
    assert np.all(np.isfinite(heading(R)))


def test_subjects_vary_and_splits_are_disjoint():
    heights = [sample_subject(i).height for i in range(20)]
    assert np.std(heights) > 0.03
    assert sample_subject(3) == sample_subject(3)
    splits = split_subjects(20, (0.7, 0.15, 0.15), seed=1)
    ids = splits["train"] + splits["val"] + splits["test"]
    assert sorted(ids) == list(range(20))
    assert len(splits["val"]) == 3 and len(splits["test"]) == 3


def test_schedules_cover_the_activities():
    s = sample_subject(0)
    acts = {seg.activity for seg in make_schedule("mixed", 1200.0, s, np.random.default_rng(0))}
    assert {"walk", "sit", "stairs_up", "stairs_down", "jog", "turn", "side_step"} <= acts
    sched = make_schedule("office", 300.0, s, np.random.default_rng(1))
    assert sum(seg.duration for seg in sched) == pytest.approx(300.0)
    with pytest.raises(InputError):
        make_schedule("dance", 10.0, s, np.random.default_rng(0))


def test_tlio_export_round_trip(tmp_path):
    from mario_fg.data.tlio import export_tlio

    short = simulate_recording(SimConfig(scenario="walk", duration=30.0, seed=7, noise_free=True))
    folder = export_tlio(short, tmp_path / "seq", rate_hz=200.0)
    seq = load_tlio(folder)
    desc = json.loads((folder / "imu0_resampled_description.json").read_text())
    assert len(desc["columns_name(width)"]) == 6
    assert seq.t.shape[0] == pytest.approx(200 * 30, abs=3)
    assert np.median(np.diff(seq.t)) == pytest.approx(0.005, abs=1e-9)
    np.testing.assert_allclose(np.linalg.norm(seq.q_xyzw, axis=1), 1.0, atol=1e-9)
    # world-frame specific force minus gravity integrates to the exported velocity
    a = seq.accel_w - np.array([0.0, 0.0, 9.81])
    v = seq.v[0] + np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (a[1:] + a[:-1]) * 0.005, axis=0)])
    assert np.abs(v[:400] - seq.v[:400]).max() < 0.01
    p = seq.p[0] + np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.005, axis=0)])
    assert np.abs(p[:400] - seq.p[:400]).max() < 0.01
    T = np.asarray(seq.calibration["T_B_Device"])
    np.testing.assert_allclose(T, short.imu.T_B_S)
    with pytest.raises(InputError):
        load_tlio(tmp_path / "missing")


def test_virtual_sensors_on_real_mps_trajectory(shared_data):
    from mario_fg.sim.device import T_DEVICE_CPF
    from mario_fg.sim.virtual import mps_cpf_poses, virtual_recording_from_mps

    csv = shared_data / "aria" / "gen1_mps_sample" / "closed_loop_trajectory.csv"
    if not csv.is_file():
        pytest.skip(f"{csv} not found")
    rec = virtual_recording_from_mps(csv, SimConfig(noise_free=True))
    validate_recording(rec, "virtual")
    t, p, R = mps_cpf_poses(csv)
    assert rec.duration == pytest.approx(t[-1], abs=0.02)
    gt = rec.ground_truth
    k = np.searchsorted(t, gt.t[::100])
    assert np.abs(gt.p[::100] - p[k]).max() < 0.01
    # the virtual gyro agrees with the MPS angular velocity (device frame, same real motion)
    rows = np.genfromtxt(csv, delimiter=",", names=True, usecols=(1, 13, 14, 15))
    w_dev = np.column_stack(
        [rows["angular_velocity_x_device"], rows["angular_velocity_y_device"], rows["angular_velocity_z_device"]]
    )
    t_mps = (rows["tracking_timestamp_us"] - rows["tracking_timestamp_us"][0]) * 1e-6
    imu = rec.imu
    w_b = imu.gyro @ imu.T_B_S[:3, :3].T
    w_d = w_b @ T_DEVICE_CPF[:3, :3].T
    ref = np.column_stack([np.interp(imu.t, t_mps, w_dev[:, i]) for i in range(3)])
    inner = (imu.t > 0.5) & (imu.t < imu.t[-1] - 0.5)
    assert np.median(np.linalg.norm(w_d[inner] - ref[inner], axis=1)) < 0.05
    assert np.median(np.linalg.norm(ref[inner], axis=1)) > 0.2


def test_cli_simulate_with_exports(tmp_path):
    out = tmp_path / "r.h5"
    tum = tmp_path / "gt.tum"
    rc = main(
        [
            "simulate",
            "--scenario",
            "stairs",
            "--duration",
            "20",
            "--seed",
            "3",
            "--out",
            str(out),
            "--tum",
            str(tum),
            "--tlio",
            str(tmp_path / "tlio"),
            "--plot",
            str(tmp_path / "p.png"),
        ]
    )
    assert rc == 0
    rec = load_recording(out)
    assert rec.metadata["scenario"] == "stairs"
    from mario_fg.data.trajectory import read_tum

    traj = read_tum(tum)
    np.testing.assert_allclose(traj.p, rec.ground_truth.p, atol=1e-8)
    assert (tmp_path / "tlio" / "imu0_resampled.npy").is_file()
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_cli_bad_arguments_are_one_line_errors(tmp_path, capsys):
    assert main(["simulate", "--scenario", "dance", "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown scenario" in err
    assert main(["simulate", "--duration", "-5", "--out", str(tmp_path / "x.h5")]) == 2
    assert main(["simulate", "--scenario", "walk"]) == 2
    assert not (tmp_path / "x.h5").exists()


def test_cli_benchmark_splits_by_subject(tmp_path):
    rc = main(
        ["simulate", "--benchmark", str(tmp_path / "b"), "--subjects", "3", "--per-subject", "1", "--duration", "5"]
    )
    assert rc == 0
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    by_split = {s: {r["subject"] for r in manifest["recordings"] if r["split"] == s} for s in ("train", "val", "test")}
    assert sum(len(v) for v in by_split.values()) == 3
    assert not (by_split["train"] & by_split["test"]) and not (by_split["val"] & by_split["test"])
    for line in (tmp_path / "b" / "test_list.txt").read_text().split():
        load_recording(tmp_path / "b" / f"{line}.h5")


def test_time_offset_and_saturation_follow_the_model():
    quiet = dict(
        gyro_noise_density=0.0,
        accel_noise_density=0.0,
        gyro_bias_random_walk=0.0,
        accel_bias_random_walk=0.0,
        gyro_turn_on_bias_std=0.0,
        accel_turn_on_bias_std=0.0,
        scale_error_std=0.0,
        misalignment_std=0.0,
        clock_jitter_s=0.0,
        time_offset_std=0.004,
        accel_range=12.0,
    )
    cfg = SimConfig(scenario="walk", duration=30.0, seed=2, imu=ImuConfig(**quiet))
    sim = simulate(cfg)
    imu = sim.recording.imu
    offset = sim.recording.metadata["sensor_errors"]["imu-right"]["time_offset"]
    assert abs(offset) > 1e-4
    inner = (imu.t > 0.1) & (imu.t < 29.9)
    gyro_at = {d: sim.trajectory.evaluate(imu.t[inner] - d).omega @ imu.T_B_S[:3, :3] for d in (offset, 0.0)}
    np.testing.assert_allclose(imu.gyro[inner], gyro_at[offset], atol=1e-9)
    assert np.abs(imu.gyro[inner] - gyro_at[0.0]).max() > 1e-3
    assert np.abs(imu.accel).max() == pytest.approx(12.0)
