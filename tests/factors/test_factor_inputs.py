"""Constructors reject non-finite or mis-sized measurements (a NaN from a network would
otherwise poison the whole solve)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import (
    body_velocity_factor,
    displacement_factor,
    heading_velocity_factor,
    mag_pose_factor,
    mag_yaw_factor,
    speed_factor,
)

X, Y, V, M = gtsam.symbol("x", 0), gtsam.symbol("x", 1), gtsam.symbol("v", 0), gtsam.symbol("m", 0)
NAN3 = np.array([0.1, np.nan, 0.0])


@pytest.mark.parametrize(
    "build",
    [
        lambda: mag_yaw_factor(X, M, float("nan"), 0.1),
        lambda: mag_yaw_factor(X, M, [0.1, 0.2], 0.1),
        lambda: displacement_factor(X, Y, NAN3, np.ones(3)),
        lambda: displacement_factor(X, Y, np.ones(2), np.ones(3)),
        lambda: body_velocity_factor(X, V, NAN3, np.ones(3)),
        lambda: heading_velocity_factor(X, V, [np.inf, 0.0, 0.0], np.ones(3)),
        lambda: mag_pose_factor(X, NAN3, np.array([0.0, 20.0, -40.0]), 1.0),
        lambda: mag_pose_factor(X, np.ones(3), np.array([0.0, 20.0, -40.0]), 1.0, bias_sensor=NAN3),
        lambda: speed_factor(V, float("nan"), 0.1),
    ],
)
def test_non_finite_or_mis_sized_measurement_is_rejected(build) -> None:
    with pytest.raises(ValueError, match="finite"):
        build()


def test_constructors_copy_their_measurements() -> None:
    d_hat = np.array([1.0, 0.0, 0.0])
    factor = displacement_factor(X, Y, d_hat, np.ones(3))
    d_hat[0] = 5.0
    values = gtsam.Values()
    values.insert(X, gtsam.Pose3(gtsam.Rot3.Rx(-np.pi / 2), np.zeros(3)))
    values.insert(Y, gtsam.Pose3(gtsam.Rot3(), np.array([0.0, 1.0, 0.0])))
    np.testing.assert_allclose(factor.unwhitenedError(values), [0.0, 0.0, 0.0], atol=1e-12)
