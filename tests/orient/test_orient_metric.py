"""BROAD metric: hand examples, movement mask, NaN reference samples."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mario_fg.orient import broad_rmse


def _wxyz(r: Rotation) -> np.ndarray:
    return r.as_quat()[..., [3, 0, 1, 2]]


def test_pure_heading_error():
    ref = Rotation.from_euler("ZYX", [[0.3, 0.2, -0.1], [1.0, -0.4, 0.5]])
    est = Rotation.from_euler("z", 10, degrees=True) * ref
    m = broad_rmse(_wxyz(est), _wxyz(ref))
    assert m["total"] == pytest.approx(10.0)
    assert m["heading"] == pytest.approx(10.0)
    assert m["inclination"] == pytest.approx(0.0, abs=1e-6)


def test_pure_inclination_error():
    ref = Rotation.from_euler("ZYX", [[0.3, 0.2, -0.1]])
    est = Rotation.from_euler("x", 5, degrees=True) * ref
    m = broad_rmse(_wxyz(est), _wxyz(ref))
    assert m["total"] == pytest.approx(5.0)
    assert m["heading"] == pytest.approx(0.0, abs=1e-6)
    assert m["inclination"] == pytest.approx(5.0)


def test_movement_mask_and_nan_reference():
    ref = Rotation.identity(4)
    est = Rotation.from_euler("z", np.array([[3.0], [4.0], [50.0], [60.0]]), degrees=True)
    q_ref = _wxyz(ref)
    q_ref[1] = np.nan
    m = broad_rmse(_wxyz(est), q_ref, movement=np.array([True, True, False, True]))
    assert m["heading"] == pytest.approx(np.sqrt((3.0**2 + 60.0**2) / 2))
    with pytest.raises(ValueError):
        broad_rmse(_wxyz(est), q_ref, movement=np.array([False, True, False, False]))
