"""Shared fixtures for the factor tests: head rotations, values, numerical Jacobians.

Helpers are handed out as fixtures because the suite runs with --import-mode=importlib.
"""

from __future__ import annotations

from collections.abc import Callable

import gtsam
import numpy as np
import pytest

R_LEVEL = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""R_W_B of a level CPF head facing world +X (left -> +Y, up -> +Z, forward -> +X)."""


def rot_axis(axis: int, angle: float) -> np.ndarray:
    """Rotation about the given coordinate axis by ``angle`` rad."""
    return gtsam.Rot3.Expmap(angle * np.eye(3)[axis]).matrix()


def head_rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """R_W_B of a head: heading ``yaw`` (rad, CCW from +X), pitch about the body left axis
    (+X_B; positive looks down), roll about the body forward axis (+Z_B)."""
    return rot_axis(2, yaw) @ R_LEVEL @ rot_axis(0, pitch) @ rot_axis(2, roll)


def random_head_rotations(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Heads at the corners (yaw near +-pi, pitch +-60 deg, roll +-45 deg), random heads in that
    range, and generic rotations whose forward axis is at least ~18 deg from vertical."""
    out = [
        head_rotation(y, p, r)
        for y in (-np.pi + 1e-3, np.pi - 1e-3, 0.3)
        for p in np.radians((-60.0, 60.0))
        for r in np.radians((-45.0, 45.0))
    ]
    while len(out) < n:
        if len(out) % 2:
            out.append(
                head_rotation(
                    rng.uniform(-np.pi, np.pi), np.radians(rng.uniform(-60, 60)), np.radians(rng.uniform(-45, 45))
                )
            )
        else:
            R = gtsam.Rot3.Expmap(rng.normal(size=3) * 2.0).matrix()
            if abs(R[2, 2]) < 0.95:
                out.append(R)
    return out


def pose(R: np.ndarray, p: np.ndarray) -> gtsam.Pose3:
    """gtsam Pose3 from a rotation matrix and a translation."""
    return gtsam.Pose3(gtsam.Rot3(R), np.asarray(p, dtype=np.float64))


def make_values(entries: dict[int, gtsam.Pose3 | np.ndarray | float]) -> gtsam.Values:
    """Values holding Pose3, Vector (numpy) and Double (float) entries."""
    values = gtsam.Values()
    for key, value in entries.items():
        values.insert(key, value)
    return values


def _retract(value: gtsam.Pose3 | np.ndarray | float, delta: np.ndarray) -> gtsam.Pose3 | np.ndarray | float:
    if isinstance(value, gtsam.Pose3):
        return value.retract(delta)
    if isinstance(value, float):
        return value + float(delta[0])
    return value + delta


def _dim(value: gtsam.Pose3 | np.ndarray | float) -> int:
    return 6 if isinstance(value, gtsam.Pose3) else 1 if isinstance(value, float) else len(value)


def numerical_whitened_jacobians(
    factor: gtsam.NonlinearFactor, entries: dict[int, gtsam.Pose3 | np.ndarray | float], h: float = 1e-5
) -> list[np.ndarray]:
    """Central differences of ``factor.whitenedError`` through gtsam's retract, one per factor key."""
    out = []
    for key in factor.keys():
        cols = []
        for i in range(_dim(entries[key])):
            delta = np.zeros(_dim(entries[key]))
            delta[i] = h
            plus = factor.whitenedError(make_values({**entries, key: _retract(entries[key], delta)}))
            minus = factor.whitenedError(make_values({**entries, key: _retract(entries[key], -delta)}))
            cols.append((plus - minus) / (2.0 * h))
        out.append(np.column_stack(cols))
    return out


def assert_jacobians_match(
    factor: gtsam.NonlinearFactor, entries: dict[int, gtsam.Pose3 | np.ndarray | float], rtol: float = 1e-6
) -> None:
    """The whitened Jacobian of ``factor.linearize`` equals the numerical one, key by key."""
    A, _ = factor.linearize(make_values(entries)).jacobian()
    numerical = np.hstack(numerical_whitened_jacobians(factor, entries))
    assert A.shape == numerical.shape
    scale = 1.0 + np.max(np.abs(numerical))
    np.testing.assert_allclose(A, numerical, rtol=0.0, atol=rtol * scale)


@pytest.fixture
def head() -> Callable[..., np.ndarray]:
    """``head_rotation(yaw, pitch=0, roll=0)``."""
    return head_rotation


@pytest.fixture
def heads() -> list[np.ndarray]:
    """60 seeded head rotations from ``random_head_rotations``."""
    return random_head_rotations(np.random.default_rng(20261214), 60)


@pytest.fixture
def check_jacobians() -> Callable[..., None]:
    """``assert_jacobians_match(factor, entries, rtol=1e-6)``."""
    return assert_jacobians_match


@pytest.fixture
def values() -> Callable[[dict], gtsam.Values]:
    """``make_values(entries)``."""
    return make_values


@pytest.fixture
def to_pose() -> Callable[[np.ndarray, np.ndarray], gtsam.Pose3]:
    """``pose(R, p)``."""
    return pose
