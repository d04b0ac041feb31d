"""Blackbird loader on the shared real quadrotor sequences: frames, Vicon consistency, training windows."""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.data.blackbird import load_blackbird
from mario_fg.data.load import load_any
from mario_fg.errors import InputError
from mario_fg.geometry import GRAVITY_W, heading, rot_z, rotation_from_wxyz
from mario_fg.nets.features import RATE_HZ, recording_streams, window
from mario_fg.train.dataset import window_starts


@pytest.fixture
def val(shared_data):
    folder = shared_data / "blackbird" / "val"
    if not folder.is_dir():
        pytest.skip(f"Blackbird data not found at {folder}")
    return folder


def test_val_loads_and_validates(val):
    rec = load_any(val)
    assert rec.imu.name == "blackbird-imu" and len(rec.imu.t) == 3000
    assert rec.imu.rate_hz == pytest.approx(100.0, rel=0.01)
    np.testing.assert_allclose(rec.imu.t, rec.ground_truth.t, atol=1e-6)
    assert np.all(np.diff(rec.ground_truth.t) > 0) and rec.ground_truth.t[0] == 0.0
    first = (val / "stamped_groundtruth_imu.txt").read_text().splitlines()[1].split()[0]
    assert rec.start_ns == int(first.replace(".", "")[:19])


def test_ground_truth_is_z_up_and_consistent_with_the_imu(val):
    rec = load_blackbird(val)
    gt = rec.ground_truth
    a = np.gradient(gt.v, gt.t, axis=0)
    f_w = rotation_from_wxyz(gt.q).apply(rec.imu.accel @ rec.imu.T_B_S[:3, :3].T)
    np.testing.assert_allclose(np.mean(f_w - a, axis=0), -GRAVITY_W, atol=0.15)
    v_fd = np.gradient(gt.p, gt.t, axis=0)
    assert np.median(np.linalg.norm(v_fd - gt.v, axis=1)) < 0.05


def test_flight_frame_is_cpf_like(val):
    """B = +X left, +Y up, +Z forward: a proper rotation of the IMU frame, B +Y near world up,
    B +Z along the (yaw-forward) flight direction, and the gyro in B matching Vicon rates."""
    rec = load_blackbird(val)
    R_B_S = rec.imu.T_B_S[:3, :3]
    np.testing.assert_allclose(R_B_S @ R_B_S.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R_B_S) == pytest.approx(1.0) and np.all(rec.imu.T_B_S[:3, 3] == 0.0)
    R = rotation_from_wxyz(rec.ground_truth.q)
    assert np.median(R.apply([0.0, 1.0, 0.0])[:, 2]) > 0.8
    v = rec.ground_truth.v
    fast = np.linalg.norm(v, axis=1) > 1.0
    fwd = R.apply([0.0, 0.0, 1.0])[fast]
    assert np.mean(np.sum(fwd * v[fast], axis=1) / np.linalg.norm(v[fast], axis=1)) > 0.6
    w_vicon = (R[:-1].inv() * R[1:]).as_rotvec() / np.diff(rec.ground_truth.t)[:, None]
    w_B = rec.imu.gyro @ R_B_S.T
    err = np.median(np.linalg.norm(0.5 * (w_B[1:] + w_B[:-1]) - w_vicon, axis=1))
    assert err < 0.1 * np.median(np.linalg.norm(w_vicon, axis=1))


def test_training_windows_from_blackbird(val):
    """The TLIO training path on Blackbird: 200 Hz streams, (6, 200) windows in the heading frame,
    gravity removed, targets = Vicon displacement over 1 s in the heading frame of the first state."""
    rec = load_blackbird(val)
    st = recording_streams(rec, "gt")
    assert len(st) == int(np.floor(rec.duration * RATE_HZ + 1e-9)) + 1
    np.testing.assert_allclose(st.gyro[::2][:100], (rec.imu.gyro @ rec.imu.T_B_S[:3, :3].T)[:100], atol=0.2)
    starts = window_starts(len(st), "tlio", 200, 200)
    targets, accel_means = [], []
    for s in starts:
        x, y = window(st, "tlio", int(s), 200)
        assert x["imu"].shape == (6, 200) and y.shape == (3,)
        H = rot_z(heading(st.R_gt[s - 1]))
        np.testing.assert_allclose(H @ y, st.p[s + 199] - st.p[s - 1], atol=1e-5)
        targets.append(y)
        accel_means.append(x["imu"][3:].mean(axis=1))
    targets = np.array(targets)
    assert 1.5 < np.mean(np.linalg.norm(targets, axis=1)) < 4.0
    assert np.mean(targets[:, 0]) > 0.5 * np.mean(np.linalg.norm(targets, axis=1))
    assert np.abs(np.mean(accel_means, axis=0)[2]) < 1.0


def test_missing_or_bad_files(tmp_path, val):
    with pytest.raises(InputError, match="data.hdf5"):
        load_blackbird(tmp_path)
    (tmp_path / "data.hdf5").write_bytes(b"not hdf5")
    (tmp_path / "stamped_groundtruth_imu.txt").write_text("1.0 2 3\n")
    with pytest.raises(InputError) as err:
        load_any(tmp_path)
    assert "\n" not in str(err.value)
