"""Heading of a body rotation: values, right-perturbation Jacobian, batching, heading frame."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from factors import heading, heading_frame, heading_jacobian
from mario_fg.geometry import heading as geometry_heading

E_Z = np.array([0.0, 0.0, 1.0])


def test_level_head_headings(head) -> None:
    assert (head(0.0) @ E_Z) == pytest.approx([1.0, 0.0, 0.0])
    assert heading(head(0.0)) == pytest.approx(0.0)
    assert heading(head(np.pi / 2)) == pytest.approx(np.pi / 2)
    assert heading(head(np.radians(-120.0))) == pytest.approx(np.radians(-120.0))


@pytest.mark.parametrize("pitch_deg, roll_deg", [(60.0, 0.0), (-60.0, 45.0), (30.0, -45.0)])
def test_pitch_and_roll_leave_heading_unchanged(head, pitch_deg: float, roll_deg: float) -> None:
    R = head(np.radians(30.0), np.radians(pitch_deg), np.radians(roll_deg))
    assert heading(R) == pytest.approx(np.radians(30.0), abs=1e-12)


def test_positive_pitch_looks_down(head) -> None:
    assert (head(0.3, np.radians(40.0)) @ E_Z)[2] == pytest.approx(-np.sin(np.radians(40.0)))


def test_agrees_with_mario_fg_geometry(heads) -> None:
    Rs = np.array(heads)
    np.testing.assert_allclose(heading(Rs), geometry_heading(Rs), atol=1e-15)


def test_jacobian_matches_central_differences_on_so3(heads) -> None:
    h = 1e-6
    for R in heads:
        rot = gtsam.Rot3(R)
        numerical = np.array(
            [
                (heading(rot.retract(h * e).matrix()) - heading(rot.retract(-h * e).matrix())) / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(
            heading_jacobian(R), numerical, rtol=0.0, atol=1e-6 * (1.0 + np.abs(numerical).max())
        )


def test_jacobian_sees_only_rotation_about_world_vertical(heads) -> None:
    """A rotation about world Z (body direction R^T e_z) changes heading one-for-one; a rotation
    about the forward axis does not change it at all."""
    for R in heads:
        J = heading_jacobian(R)
        assert pytest.approx(1.0, abs=1e-12) == J @ (R.T @ E_Z)
        assert pytest.approx(0.0, abs=1e-12) == J @ E_Z


def test_batched_equals_loop(heads) -> None:
    Rs = np.array(heads[:30]).reshape(5, 6, 3, 3)
    J = heading_jacobian(Rs)
    theta = heading(Rs)
    assert J.shape == (5, 6, 3) and theta.shape == (5, 6)
    for idx in np.ndindex(5, 6):
        np.testing.assert_array_equal(J[idx], heading_jacobian(Rs[idx]))
        assert theta[idx] == heading(Rs[idx])


def test_heading_frame_x_axis_is_horizontal_forward(heads) -> None:
    for R in heads:
        H = heading_frame(R)
        f = R @ E_Z
        np.testing.assert_allclose(H[:, 0], np.array([f[0], f[1], 0.0]) / np.hypot(f[0], f[1]), atol=1e-12)
        np.testing.assert_array_equal(H[:, 2], E_Z)


def test_vertical_forward_axis_gives_finite_jacobian(head) -> None:
    R_up = head(0.0, np.radians(-90.0))
    assert (R_up @ E_Z) == pytest.approx(E_Z, abs=1e-12)
    assert np.all(np.isfinite(heading_jacobian(R_up)))
