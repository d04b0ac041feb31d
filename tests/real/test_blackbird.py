"""Blackbird loader on the shared real quadrotor sequences, and a preintegration sanity check."""

from __future__ import annotations

import numpy as np
import pytest

from mario_fg.data.blackbird import load_blackbird
from mario_fg.data.load import load_any
from mario_fg.errors import InputError
from mario_fg.geometry import GRAVITY_W, rotation_from_wxyz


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
    f_w = rotation_from_wxyz(gt.q).apply(rec.imu.accel)
    np.testing.assert_allclose(np.mean(f_w - a, axis=0), -GRAVITY_W, atol=0.15)
    v_fd = np.gradient(gt.p, gt.t, axis=0)
    assert np.median(np.linalg.norm(v_fd - gt.v, axis=1)) < 0.05


def test_missing_or_bad_files(tmp_path, val):
    with pytest.raises(InputError, match="data.hdf5"):
        load_blackbird(tmp_path)
    (tmp_path / "data.hdf5").write_bytes(b"not hdf5")
    (tmp_path / "stamped_groundtruth_imu.txt").write_text("1.0 2 3\n")
    with pytest.raises(InputError) as err:
        load_any(tmp_path)
    assert "\n" not in str(err.value)
