"""The orientation smoother on synthetic trials: exact recovery, disturbance rejection."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mario_fg.orient import (
    OrientConfig,
    broad_rmse,
    estimate_orientation,
    smooth_orientation,
)
from mario_fg.orient.integration import (
    dead_reckon,
    interpolate_samples,
    interval_deltas,
    keyframe_indices,
)
from mario_fg.orient.metrics import error_angles


def test_keyframe_indices_cover_the_last_sample():
    np.testing.assert_array_equal(keyframe_indices(10, 4), [0, 4, 8, 9])
    np.testing.assert_array_equal(keyframe_indices(9, 4), [0, 4, 8])


def test_interpolation_reproduces_gyro_integration(synthetic_trial):
    tr = synthetic_trial(duration_s=5.0, gyro_bias=(0.0, 0.0, 0.0))
    dt = np.append(np.diff(tr["t"]), 0.0)
    idx = keyframe_indices(len(tr["t"]), 7)
    D = interval_deltas(tr["gyr"], dt, idx, np.zeros(3))
    R0 = Rotation.from_quat(tr["q_true"][0, [1, 2, 3, 0]]).as_matrix()
    rot = interpolate_samples(dead_reckon(R0, D, idx), D, idx)
    err = np.degrees(error_angles(rot.as_quat()[:, [3, 0, 1, 2]], tr["q_true"])[0])
    assert err.max() < 1e-6


@pytest.mark.parametrize("still_s", [3.0, 0.0])
def test_noise_free_recovery(synthetic_trial, still_s):
    # without the initial rest the gyro bias (and the drift of the initial dead reckoning,
    # tens of degrees) must come from the graph
    tr = synthetic_trial(still_s=still_s)
    q = estimate_orientation(tr["t"], tr["gyr"], tr["acc"], tr["mag"])
    assert q.shape == (len(tr["t"]), 4)
    total = np.degrees(error_angles(q, tr["q_true"])[0])
    assert total.max() < 0.1


def test_noise_free_recovery_with_direction_factor(synthetic_trial):
    tr = synthetic_trial()
    q = estimate_orientation(tr["t"], tr["gyr"], tr["acc"], tr["mag"], OrientConfig(mag_model="direction"))
    assert np.degrees(error_angles(q, tr["q_true"])[0]).max() < 0.1


def test_config_rejects_unknown_model():
    with pytest.raises(ValueError, match="mag_model"):
        OrientConfig(mag_model="compass")


def test_magnetic_disturbance_is_rejected(synthetic_trial):
    tr = synthetic_trial(duration_s=40.0, noise=1.0, seed=3)
    t = tr["t"]
    disturbed = (t > 15.0) & (t < 22.0)
    # a magnet fixed in the world near the sensor: +20 µT towards world east
    rot = Rotation.from_quat(tr["q_true"][:, [1, 2, 3, 0]])
    mag = tr["mag"].copy()
    mag[disturbed] += rot[disturbed].inv().apply(np.array([20.0, 0.0, 0.0]))
    h = rot.apply(mag)
    raw_heading_dev = np.degrees(np.abs(np.arctan2(-h[:, 0], h[:, 1])))
    assert raw_heading_dev[disturbed].max() > 40.0

    res = smooth_orientation(t, tr["gyr"], tr["acc"], mag)
    heading = np.degrees(error_angles(res.quat_wxyz, tr["q_true"])[1])
    assert heading.max() < 1.0
    kf_t = t[res.keyframe_index[:-1]]
    assert not res.mag_used[(kf_t > 15.5) & (kf_t < 21.5)].any()
    assert res.mag_used[(kf_t < 14.0) | (kf_t > 23.0)].mean() > 0.9


def test_real_broad_slice(shared_data):
    from mario_fg.data.broad import load_broad_trial

    path = shared_data / "broad" / "02_undisturbed_slow_rotation_B.hdf5"
    if not path.is_file():
        pytest.skip(f"BROAD data not found at {path}")
    tr = load_broad_trial(path)
    n = int(70 * tr.rate_hz)
    q = estimate_orientation(tr.t[:n], tr.gyr[:n], tr.acc[:n], tr.mag[:n])
    m = broad_rmse(q, tr.opt_quat[:n], tr.movement[:n])
    assert m["total"] < 1.5
    assert m["inclination"] < 1.0


def test_worn_head_walk_keeps_tilt_despite_brief_near_stills():
    """Regression: 0.27 s of head sway under the rest threshold once gave a bias 0.02 rad/s off,
    locked in by the rest prior, and the tilt diverged to 180 deg on this simulated walk."""
    from mario_fg.data.resample import resample
    from mario_fg.geometry import rotation_from_wxyz
    from mario_fg.orient import estimate_orientation
    from mario_fg.sim import SimConfig, simulate_recording

    rec = simulate_recording(SimConfig(scenario="walk", duration=150.0, seed=801, subject_id=8))
    rs = resample(rec, 200.0)
    q = estimate_orientation(rs.t, rs.imu.gyro, rs.imu.accel, rs.mag)
    up = rotation_from_wxyz(q).inv().apply([0.0, 0.0, 1.0])
    up_true = rotation_from_wxyz(rs.gt_q).inv().apply([0.0, 0.0, 1.0])
    tilt_deg = np.degrees(np.arccos(np.clip(np.sum(up * up_true, axis=1), -1.0, 1.0)))
    assert np.percentile(tilt_deg, 99) < 3.0
