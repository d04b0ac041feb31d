"""AHRS attitude priors in the classical graph: placement and effect."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.eval import evaluate_trajectories
from mario_fg.geometry import rotation_from_wxyz
from mario_fg.graph.attitude import attitude_at, attitude_prior_keyframes
from mario_fg.graph.builder import build_graph
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.smoother import solve_batch


@pytest.fixture(scope="module")
def noisy():
    return kinematic_recording(20.0, seed=2, noise=True)


def test_priors_every_second_and_never_on_the_first_keyframe():
    kf_t = np.arange(0.0, 10.01, 0.1)
    ks = attitude_prior_keyframes(kf_t, 1.0)
    assert ks[0] == 10 and np.all(np.diff(ks) == 10) and ks[-1] == 100


def test_attitude_at_follows_truth_on_the_kinematic_recording(noisy):
    t = np.arange(1.0, 19.0, 0.5)
    R = attitude_at(noisy, initial_state(noisy), t)
    gt = noisy.ground_truth
    R_gt = rotation_from_wxyz(gt.q[np.searchsorted(gt.t, t)]).as_matrix()
    angle = np.arccos(np.clip((np.trace(np.transpose(R_gt, (0, 2, 1)) @ R, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert np.degrees(angle).max() < 3.0


def test_attitude_prior_adds_one_factor_per_second_and_keeps_the_estimate(noisy):
    start = initial_state(noisy)
    plain = GraphConfig(sensors=SENSOR_SETS["mag"], attitude_prior=False)
    aided = GraphConfig(sensors=SENSOR_SETS["mag"], attitude_prior=True)
    n_plain, n_aided = build_graph(noisy, start, plain).graph.size(), build_graph(noisy, start, aided).graph.size()
    assert n_aided - n_plain == len(attitude_prior_keyframes(build_graph(noisy, start, plain).kf_t, 1.0))
    gt = ground_truth_trajectory(noisy.ground_truth)
    m = evaluate_trajectories(solve_batch(noisy, aided).trajectory, gt).metrics
    assert m["heading_rmse_deg"] < 2.0 and m["rot_rmse_deg"] < 3.0
