"""MPS trajectories and online calibration of the shared real Aria sample (numpy reader)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mario_fg.data.mps import (
    MpsTrajectory,
    ground_truth_from_mps,
    read_mps_trajectory,
    read_online_calibration,
)
from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.eval.association import interpolate
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation
from mario_fg.sim.device import T_DEVICE_CPF, t_device_imu


@pytest.fixture
def closed(mps_sample) -> MpsTrajectory:
    return read_mps_trajectory(mps_sample / "closed_loop_trajectory.csv")


def test_closed_loop_read(closed, mps_sample):
    assert closed.kind == "closed_loop" and len(closed) == 11517
    dt = np.diff(closed.t_ns) * 1e-9
    assert np.all(dt > 0) and 1.0 / np.median(dt) == pytest.approx(1000.0, rel=0.01)
    np.testing.assert_allclose(np.linalg.norm(closed.q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(closed.gravity, np.tile([0.0, 0.0, -9.81], (len(closed), 1)))
    length = np.sum(np.linalg.norm(np.diff(closed.p, axis=0), axis=1))
    summary = json.loads((mps_sample / "summary.json").read_text())
    assert "7.67m" in " ".join(summary["SLAM"]["info"])
    assert length == pytest.approx(7.67, rel=0.05)


def test_velocity_is_rotated_into_the_world(closed):
    dt = np.diff(closed.t_ns)[:, None] * 1e-9
    v_fd = np.diff(closed.p, axis=0) / dt
    v_mid = 0.5 * (closed.v[1:] + closed.v[:-1])
    assert np.median(np.linalg.norm(v_fd - v_mid, axis=1)) < 0.05
    assert np.median(np.linalg.norm(closed.v, axis=1)) > 0.5


def test_open_loop_read(mps_sample, closed):
    ol = read_mps_trajectory(mps_sample / "open_loop_trajectory.csv")
    assert ol.kind == "open_loop"
    np.testing.assert_array_equal(ol.t_ns, closed.t_ns)
    v_fd = np.diff(ol.p, axis=0) / (np.diff(ol.t_ns)[:, None] * 1e-9)
    assert np.median(np.linalg.norm(v_fd - 0.5 * (ol.v[1:] + ol.v[:-1]), axis=1)) < 0.01


def test_matches_projectaria_reader(mps_sample, closed):
    mps = pytest.importorskip("projectaria_tools.core.mps", reason="projectaria-tools not installed")
    ref = mps.read_closed_loop_trajectory(str(mps_sample / "closed_loop_trajectory.csv"))
    for i in (0, 5000, len(closed) - 1):
        T = ref[i].transform_world_device.to_matrix()
        np.testing.assert_allclose(closed.p[i], T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(rotation_from_wxyz(closed.q[i]).as_matrix(), T[:3, :3], atol=1e-8)
        np.testing.assert_allclose(closed.v[i], T[:3, :3] @ ref[i].device_linear_velocity_device, atol=1e-9)
        assert closed.t_ns[i] == int(ref[i].tracking_timestamp.total_seconds() * 1e6 + 0.5) * 1000


def test_trajectory_interpolation(closed):
    full = closed.trajectory(int(closed.t_ns[0]))
    every10 = Trajectory(t=full.t[::10], p=full.p[::10], q=full.q[::10], v=full.v[::10])
    inside = full.t <= every10.t[-1]
    back = interpolate(every10, full.t[inside])
    assert np.abs(back.p - full.p[inside]).max() < 0.005
    dq = rotation_from_wxyz(back.q) * rotation_from_wxyz(full.q[inside]).inv()
    assert np.degrees(dq.magnitude()).max() < 0.5


def test_cpf_ground_truth_is_head_upright_in_z_up_world(closed):
    gt, meta = ground_truth_from_mps(closed, T_DEVICE_CPF, int(closed.t_ns[0]))
    assert meta == {"kind": "closed_loop", "poses": 11517, "gravity_tilt_deg": 0.0, "levelled": False}
    assert gt.t[0] == 0.0
    R = rotation_from_wxyz(gt.q)
    assert np.median(R.apply([0.0, 1.0, 0.0])[:, 2]) > 0.8
    assert np.abs(np.median(R.apply([0.0, 0.0, 1.0])[:, 2])) < 0.5
    np.testing.assert_allclose(np.linalg.norm(gt.p - closed.p, axis=1), np.linalg.norm(T_DEVICE_CPF[:3, 3]), atol=1e-9)
    v_fd = np.diff(gt.p, axis=0) / np.diff(gt.t)[:, None]
    assert np.median(np.linalg.norm(v_fd - 0.5 * (gt.v[1:] + gt.v[:-1]), axis=1)) < 0.05


def test_tilted_gravity_is_levelled(closed):
    tilt = Rotation.from_rotvec([np.radians(10.0), 0.0, 0.0])
    tilted = MpsTrajectory(
        t_ns=closed.t_ns, p=tilt.apply(closed.p), q=wxyz_from_rotation(tilt * rotation_from_wxyz(closed.q)),
        v=tilt.apply(closed.v), omega=closed.omega, gravity=tilt.apply(closed.gravity), quality=closed.quality,
        kind="closed_loop",
    )
    ref, _ = ground_truth_from_mps(closed, T_DEVICE_CPF, 0)
    gt, meta = ground_truth_from_mps(tilted, T_DEVICE_CPF, 0)
    assert meta["levelled"] and meta["gravity_tilt_deg"] == pytest.approx(10.0, abs=1e-6)
    np.testing.assert_allclose(gt.p[:, 2] - gt.p[0, 2], ref.p[:, 2] - ref.p[0, 2], atol=1e-9)


def test_online_calibration(mps_sample):
    cal = read_online_calibration(mps_sample / "online_calibration.jsonl")
    assert set(cal) == {"imu-left", "imu-right"}
    for c in cal.values():
        assert len(c.t_ns) == 122 and np.all(np.diff(c.t_ns) > 0)
        assert np.abs(c.gyro_bias).max() < 0.02 and np.abs(c.accel_bias).max() < 0.5
        assert np.abs(c.accel_time_offset_s).max() < 0.01 and np.abs(c.gyro_time_offset_s).max() < 0.01
        assert c.T_device_imu.shape == (122, 4, 4)
    np.testing.assert_allclose(cal["imu-left"].T_device_imu[0], t_device_imu("imu-left"), atol=1e-12)
    np.testing.assert_allclose(cal["imu-right"].T_device_imu[0], t_device_imu("imu-right"), atol=1e-12)


@pytest.mark.parametrize(
    "body, match",
    [
        ("a,b\n1,2\n", "missing columns"),
        (None, "malformed row"),
        ("reverse", "not strictly increasing"),
    ],
)
def test_bad_csv_is_one_line_input_error(tmp_path, mps_sample, body, match):
    lines = (mps_sample / "closed_loop_trajectory.csv").read_text().splitlines()[:20]
    if body is None:
        lines[5] = lines[5].replace(",", ",x", 4)
        body = "\n".join(lines)
    elif body == "reverse":
        body = "\n".join([lines[0], lines[3], lines[2], lines[1]])
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(body)
    with pytest.raises(InputError, match=match) as err:
        read_mps_trajectory(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_bad_online_calibration_line(tmp_path):
    path = tmp_path / "online_calibration.jsonl"
    path.write_text('{"tracking_timestamp_us": 1}\n')
    with pytest.raises(InputError, match="line 1") as err:
        read_online_calibration(path)
    assert "\n" not in str(err.value)
