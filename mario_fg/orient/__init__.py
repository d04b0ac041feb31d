"""Offline orientation estimation (IMU + magnetometer factor graph) and the BROAD metric."""

from mario_fg.orient.config import OrientConfig
from mario_fg.orient.estimator import (
    OrientationResult,
    estimate_orientation,
    smooth_orientation,
)
from mario_fg.orient.metrics import broad_rmse, error_angles

__all__ = [
    "OrientConfig",
    "OrientationResult",
    "broad_rmse",
    "error_angles",
    "estimate_orientation",
    "smooth_orientation",
]
