"""mario_fg.pipeline: each sensor set reads exactly its streams, no ground truth unless asked, spec checks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mario_fg.errors import InputError
from mario_fg.pipeline import EstimatorSpec, attitude_source, estimate, sensor_view
from mario_fg.sensors import SENSOR_SETS
from mario_fg.sim import default_recording


@pytest.fixture(scope="module")
def rec():
    return default_recording(duration=6.0, seed=11, scenario="walk")


def scrambled(rec, streams=("imu2", "baro", "mag")):
    """``rec`` with the named auxiliary streams replaced by noise (same times)."""
    rng = np.random.default_rng(0)
    out = {}
    if "imu2" in streams:
        s = rec.imu2
        out["imu2"] = replace(s, gyro=rng.normal(0, 1.0, s.gyro.shape), accel=rng.normal(0, 20.0, s.accel.shape))
    if "baro" in streams:
        out["baro"] = replace(rec.baro, pressure=rec.baro.pressure + rng.normal(0, 300.0, rec.baro.pressure.shape))
    if "mag" in streams:
        out["mag"] = replace(rec.mag, field=rng.normal(0, 60.0, rec.mag.field.shape))
    return replace(rec, **out)


@pytest.mark.parametrize("method", ["strapdown", "classical", "network", "graph-fused"])
def test_base_reads_the_primary_imu_only(rec, method):
    spec = EstimatorSpec(method, "base", "tlio")
    a = estimate(rec, spec).trajectory
    b = estimate(scrambled(rec), spec).trajectory
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.q, b.q)


def test_a_sensor_set_reads_what_it_names(rec):
    spec = EstimatorSpec("classical", "baro")
    ref = estimate(rec, spec).trajectory
    np.testing.assert_array_equal(estimate(scrambled(rec, ("imu2", "mag")), spec).trajectory.p, ref.p)
    assert not np.array_equal(estimate(scrambled(rec, ("baro",)), spec).trajectory.p, ref.p)


def test_reads_follow_the_vocabulary():
    for s in SENSOR_SETS:
        reads = EstimatorSpec("network", s).reads()
        assert "imu" in reads and "pose" not in reads
    assert EstimatorSpec("graph-fused", "base").reads() == {"imu"}
    assert EstimatorSpec("hybrid", "all").reads() == {"imu", "imu2", "baro", "mag"}
    assert EstimatorSpec("strapdown", "all").reads() == {"imu"}


@pytest.mark.parametrize(("method", "sensors"), [("graph-fused", "all"), ("network", "all"), ("network-fused", "mag"), ("hybrid", "all"), ("network-fused", "base")])
def test_every_network_gets_the_primary_imu_attitude_unless_asked(method, sensors):
    spec = EstimatorSpec(method, sensors, "tlio")
    assert attitude_source(spec) == "imu"
    assert attitude_source(replace(spec, attitude="orient")) == "orient"


def test_view_drops_unread_streams_and_truth(rec):
    view = sensor_view(rec, EstimatorSpec("network-fused", "mag"))
    assert view.mag is rec.mag and view.imu2 is None and view.baro is None and view.ground_truth is None


def test_default_reads_no_ground_truth(rec):
    gt = rec.ground_truth
    moved = replace(rec, ground_truth=replace(gt, p=gt.p + 100.0, v=gt.v + 1.0))
    for spec in (EstimatorSpec("classical", "all"), EstimatorSpec("network", "all")):
        np.testing.assert_array_equal(estimate(rec, spec).trajectory.p, estimate(moved, spec).trajectory.p)
    bench = EstimatorSpec("network", "all", init_from_truth=True)
    shift = estimate(moved, bench).trajectory.p - estimate(rec, bench).trajectory.p
    assert np.allclose(shift[0], 100.0)


def test_init_from_truth_starts_at_the_true_state(rec):
    est = estimate(rec, EstimatorSpec("classical", "base", init_from_truth=True))
    assert est.start.rot_sigma is None
    np.testing.assert_allclose(est.trajectory.p[0], rec.ground_truth.p[0], atol=1e-3)


def test_sensor_start_is_level_with_honest_sigmas(rec):
    est = estimate(rec, EstimatorSpec("strapdown", "base"))
    np.testing.assert_array_equal(est.start.p, np.zeros(3))
    assert est.start.vel_sigma is not None and est.start.rot_sigma is not None
    R0 = est.trajectory.q[0]
    up_true = rec.ground_truth.q[0]
    from mario_fg.geometry import rotation_from_wxyz

    tilt = lambda q: rotation_from_wxyz(q).as_matrix()[:, 2, :]  # noqa: E731 - world up seen in the body frame
    angle = np.degrees(np.arccos(np.clip(tilt(R0[None]) @ tilt(up_true[None])[0], -1, 1)))[0]
    assert angle < 3.0


@pytest.mark.parametrize(
    "spec, match",
    [
        (EstimatorSpec("strapdown", "base", imu_rate=True), "IMU-rate output"),
        (EstimatorSpec("network", "base", covariances=True), "covariances"),
        (EstimatorSpec("graph-fused", "all", smoother="fixed-lag"), "smoother"),
        (EstimatorSpec("classical", "pose"), "no analytic factors"),
        (EstimatorSpec("graph-fused", "all", model="tlio-all"), "method 'network' only"),
        (EstimatorSpec("classical", "all", keyframe_hz=float("nan")), "keyframe rate"),
        (EstimatorSpec("classical", "all", lag_s=-1.0), "fixed-lag window"),
        (EstimatorSpec("kalman", "all"), "unknown method"),
        (EstimatorSpec("graph-fused", "all", calibration="/nonexistent/calibration.json"), "calibration file"),
    ],
)
def test_spec_check_names_the_problem(spec, match):
    with pytest.raises(InputError, match=match):
        spec.check()


def test_keyframe_rate_is_the_methods_unless_asked(rec):
    from mario_fg.graph.config import CLASSICAL, GraphConfig

    assert EstimatorSpec("classical", "all").keyframe_rate() == CLASSICAL.keyframe_hz == 5.0
    assert EstimatorSpec("classical", "all", smoother="fixed-lag").keyframe_rate() == 5.0
    assert EstimatorSpec("graph-fused", "all").keyframe_rate() == GraphConfig().keyframe_hz == 10.0
    assert EstimatorSpec("graph-fused", "all", keyframe_hz=4.0).keyframe_rate() == 4.0
    assert EstimatorSpec("classical", "all", graph=replace(CLASSICAL, keyframe_hz=2.0)).keyframe_rate() == 2.0  # a base graph's own rate
    est = estimate(rec, EstimatorSpec("classical", "baro", init_from_truth=True))
    np.testing.assert_allclose(np.diff(est.trajectory.t), 0.2, atol=2e-3)  # keyframes on IMU samples


def test_estimate_reports_stages_and_detections(rec):
    est = estimate(rec, EstimatorSpec("graph-fused", "all", init_from_truth=True))
    assert {"start", "streams", "graph", "learned", "gait", "solve"} <= set(est.timings)
    assert est.solution is not None and len(est.solution.trajectory) == len(est.trajectory)
    assert "mag_rejected_by_field_gate" in est.detections


def test_fixed_lag_from_disk_equals_in_memory_and_reads_no_truth(rec, tmp_path, monkeypatch):
    from mario_fg.data import h5format
    from mario_fg.data.h5format import save_recording
    from mario_fg.data.windows import FileWindows
    from mario_fg.pipeline import estimate_windows

    path = tmp_path / "rec.h5"
    save_recording(rec, path)
    spec = EstimatorSpec("classical", "baro", smoother="fixed-lag", lag_s=2.0)
    in_memory = estimate(rec, spec).trajectory

    def no_truth(*_a, **_k):
        raise AssertionError("ground truth read")

    monkeypatch.setattr(h5format, "read_ground_truth", no_truth)
    seen: list[float] = []
    windowed = estimate_windows(FileWindows(path, ground_truth=False), spec, on_update=seen.append)
    from_disk = windowed.trajectory
    np.testing.assert_allclose(from_disk.p, in_memory.p, atol=1e-6)  # times round-trip the file as int64 ns
    assert len(seen) == len(windowed.update_times_s) == len(from_disk) and np.all(windowed.update_times_s > 0)
    assert estimate(rec, spec).update_times_s.shape == windowed.update_times_s.shape
    with pytest.raises(InputError, match="window by window"):
        estimate_windows(FileWindows(path, ground_truth=False), EstimatorSpec("graph-fused", "all"))


def test_calibration_file_sets_the_learned_factor_noise(rec, tmp_path):
    """A calibration file with a 10^4 larger variance for TLIO's Base network loosens the learned factors:
    the graph-fused Base trajectory moves towards IMU-only dead reckoning; the shipped file is the default."""
    import json

    from mario_fg.graph.learned import CALIBRATION_FILE
    from mario_fg.nets.registry import base_model

    loose = tmp_path / "calibration.json"
    loose.write_text(json.dumps({"models": {base_model("tlio"): {"nees_scale": 1e4, "correlation_s": 0.0}}}))
    spec = EstimatorSpec("graph-fused", "base", init_from_truth=True)
    shipped = estimate(rec, spec).trajectory.p
    explicit = estimate(rec, replace(spec, calibration=str(CALIBRATION_FILE))).trajectory.p
    moved = estimate(rec, replace(spec, calibration=str(loose))).trajectory.p
    np.testing.assert_array_equal(explicit, shipped)
    assert np.max(np.linalg.norm(moved - shipped, axis=1)) > 0.05


@pytest.mark.parametrize(
    "method, sensors, attitude, prefix",
    [("graph-fused", "all", "auto", 30.0), ("network-fused", "all", "auto", 30.0), ("network-fused", "all", "orient", 0.0), ("network-fused", "base", "auto", 30.0)],
)
def test_the_bias_prefix_is_off_for_the_smoothers_attitude(rec, monkeypatch, method, sensors, attitude, prefix):
    """The gyro-bias prefix takes the IMU attitude's heading drift out of the chained guess; the
    orientation smoother's attitude (asked for with ``attitude='orient'``) has none."""
    import mario_fg.graph.smoother as smoother

    seen = []
    solve = smoother.solve_graph
    monkeypatch.setattr(smoother, "solve_graph", lambda rec_, cg, start, config, *a, **k: seen.append(config.bias_prefix_s) or solve(rec_, cg, start, config, *a, **k))
    estimate(rec, EstimatorSpec(method, sensors, "tlio", attitude=attitude))
    assert seen == [prefix]
