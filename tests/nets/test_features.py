"""Window inputs and targets: frames, yaw augmentation, gravity switch, cache."""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.geometry import heading, rot_z
from mario_fg.nets.features import Augment, window
from mario_fg.train.dataset import WindowDataset, cached_streams, split_files


def test_tlio_target_is_displacement_in_first_heading_frame(tiny_streams) -> None:
    st = tiny_streams[0]
    s, n = 500, 200
    _, d = window(st, "tlio", s, n)
    expect = rot_z(heading(st.R_gt[s - 1])).T @ (st.p[s + n - 1] - st.p[s - 1])
    assert np.allclose(d, expect, atol=1e-5)


def test_walking_moves_forward_in_heading_and_body_frames(tiny_streams) -> None:
    """Heading frame x = forward: a walk's 1 s displacements point along +x; AirIO's along body +Z."""
    st = tiny_streams[0]
    d = np.array([window(st, "tlio", s, 200)[1] for s in range(400, len(st) - 200, 200)])
    assert np.median(d[:, 0]) > 0.3 and np.median(np.abs(d[:, 1])) < 0.5 * np.median(d[:, 0])
    v = window(st, "airio", len(st) - 1000, 1000)[1]
    assert np.median(v[:, 2]) > 0.3


def test_yaw_augmentation_rotates_inputs_and_target_together(tiny_streams) -> None:
    st = tiny_streams[0]
    aug = Augment(yaw_range=np.pi, accel_bias=0.0, gyro_bias=0.0, tilt_deg=0.0)
    rng = np.random.default_rng(5)
    ref = np.random.default_rng(5)
    ref.uniform(0, 0, (2, 3)), ref.uniform(0, 0, (2, 3))
    yaw = ref.uniform(-np.pi, np.pi)
    x0, y0 = window(st, "ronin", 300, 200)
    x1, y1 = window(st, "ronin", 300, 200, rng=rng, aug=aug)
    R = rot_z(yaw)
    assert np.allclose(x1["imu"][3:], R @ x0["imu"][3:], atol=1e-4)
    assert np.allclose(y1, R @ y0, atol=1e-5)
    assert np.allclose(x1["pose"], x0["pose"])


def test_gravity_switch(tiny_streams) -> None:
    st = tiny_streams[0]
    with_g, _ = window(st, "tlio", 300, 200, remove_gravity=False)
    without, _ = window(st, "tlio", 300, 200, remove_gravity=True)
    assert abs(with_g["imu"][5].mean() - 9.81) < 0.3 and abs(without["imu"][5].mean()) < 0.3


def test_dataset_is_deterministic_per_epoch(tiny_streams) -> None:
    ds = WindowDataset(tiny_streams, "tlio", "all", 200, 50, augment=Augment(), seed=1)
    a = ds[3][0]["imu"]
    assert np.array_equal(a, ds[3][0]["imu"])
    ds.set_epoch(1)
    assert not np.array_equal(a, ds[3][0]["imu"])
    assert set(ds[0][0]) == {"imu", "imu2", "baro", "mag", "pose"}


def test_decoupled_dataset_keeps_the_primary_imu_and_target_and_swaps_every_other_stream(tiny_streams) -> None:
    aligned = WindowDataset(tiny_streams, "tlio", "all", 200, 50)
    control = WindowDataset(tiny_streams, "tlio", "all", 200, 50, decoupled=True)
    n = len(aligned)
    i, j = 1, (1 + n // 2) % n
    (x, y), (xc, yc) = aligned[i], control[i]
    assert np.array_equal(xc["imu"], x["imu"]) and np.array_equal(yc, y)
    for k in ("imu2", "baro", "mag", "pose"):
        assert np.array_equal(xc[k], aligned[j][0][k]) and not np.array_equal(xc[k], x[k])


def test_streams_cache_round_trip(tiny_bench, tmp_path) -> None:
    f = split_files(tiny_bench, "val")[0]
    a = cached_streams(f, "gyro", tmp_path)
    assert len([d for d in (tmp_path / "streams").iterdir() if (d / "done").exists()]) == 1
    b = cached_streams(f, "gyro", tmp_path)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.p, b.p)
    assert isinstance(b.R, np.memmap) and b.R.dtype == np.float32 and b.p.dtype == np.float64


def test_gait_targets_planted_foot_moves_with_minus_the_head(tiny_streams) -> None:
    from mario_fg.geometry import heading, rot_z
    from mario_fg.nets.features import FEET, gait_targets

    st = tiny_streams[0]
    idx = np.arange(1, len(st) - 1)
    rel, contact = gait_targets(st, idx)
    assert rel.shape == (len(idx), 2, 3) and contact.shape == (len(idx), 2)
    assert 0.2 < contact.mean() < 0.95  # walking: feet alternate between stance and swing
    v_H = np.einsum("lji,lj->li", rot_z(heading(st.R_gt[idx])), st.v[idx])
    planted = contact > 0.5
    err = rel + v_H[:, None, :]  # a planted foot's velocity relative to the head is -v_head
    foot_speed = np.linalg.norm(np.gradient(np.asarray(st.joint_pos[:, FEET]), axis=0) * 200.0, axis=-1)[idx]
    assert np.linalg.norm(err[planted], axis=-1).max() <= 0.1 + 1e-6
    assert np.all(foot_speed[~planted] > 0.05)


def test_inference_windows_have_the_training_inputs_and_no_target(tiny_streams) -> None:
    """``targets=False`` (estimation) skips the targets, which read the truth fields, and changes no input."""
    st = tiny_streams[0]
    for arch in ("tlio", "eqnio", "ronin", "airio", "posenet"):
        x_train, y_train = window(st, arch, 5, 200)
        x_blind, y_blind = window(st, arch, 5, 200, targets=False)
        assert y_blind is None and y_train is not None
        assert x_blind.keys() == x_train.keys()
        for key in x_train:
            np.testing.assert_array_equal(x_blind[key], x_train[key])


def test_windows_of_several_starts_are_the_single_windows_stacked(tiny_streams) -> None:
    st = tiny_streams[0]
    starts = np.array([1, 7, 60, len(st) - 200])
    for arch in ("tlio", "eqnio", "ronin", "airio", "posenet"):
        batch, target = window(st, arch, starts, 200, targets=False)
        assert target is None
        for i, s in enumerate(starts):
            single = window(st, arch, int(s), 200, targets=False)[0]
            for key in single:
                assert batch[key].shape == (len(starts),) + single[key].shape
                np.testing.assert_allclose(batch[key][i], single[key], atol=1e-6)
    with pytest.raises(ValueError, match="inference"):
        window(st, "tlio", starts, 200)


def test_rodrigues_is_scipys_exp():
    from scipy.spatial.transform import Rotation

    from mario_fg.nets.features import _rodrigues

    for w in ([0.0, 0.0, 0.0], [1e-9, -2e-9, 3e-9], [0.01, -0.02, 0.3], [2.0, -1.0, 0.5]):
        np.testing.assert_allclose(_rodrigues(np.array(w)), Rotation.from_rotvec(w).as_matrix(), atol=1e-15)


def test_imu_attitude_finds_the_tilt_of_a_still_head_and_its_gyro_bias():
    from scipy.spatial.transform import Rotation

    from mario_fg.nets.features import imu_attitude

    t = np.arange(0.0, 60.0, 0.005)
    R0 = Rotation.from_euler("xy", [10.0, -5.0], degrees=True).as_matrix()  # true attitude, held still
    accel = np.tile(R0.T @ np.array([0.0, 0.0, 9.81]), (len(t), 1))
    gyro = np.tile([0.002, -0.001, 0.0], (len(t), 1))  # pure bias
    R = imu_attitude(t, gyro, accel, np.array([1.0, 0.0, 0.0, 0.0]))  # started level: 11 deg off
    up_true, up_est = R0.T @ [0.0, 0.0, 1.0], R[-1].T @ [0.0, 0.0, 1.0]
    assert np.degrees(np.arccos(np.clip(up_true @ up_est, -1.0, 1.0))) < 0.5
    assert np.degrees(np.arccos(np.clip(R[0].T[2] @ up_true, -1.0, 1.0))) > 10.0
