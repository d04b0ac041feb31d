"""Metrics against hand-computed examples, a brute-force implementation of the paper's formulas, and evo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.eval import aggregate, evaluate_trajectories, rte_cdf
from mario_fg.eval.alignment import align_yaw, umeyama_se3
from mario_fg.geometry import rot_z, wxyz_from_rotation


def _traj(t, p, rot=None) -> Trajectory:
    q = np.tile([1.0, 0, 0, 0], (len(t), 1)) if rot is None else wxyz_from_rotation(rot)
    return Trajectory(t=np.asarray(t, float), p=np.asarray(p, float), q=q)


def _random_walk(seed: int, n: int = 1500, dt: float = 0.01):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    v = np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0) * dt * 10
    p = np.cumsum(v, axis=0) * dt * 10
    rot = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.02, (n, 3)), axis=0))
    return t, p, rot


def test_hand_example():
    # GT walks 1 m/s along x for 10 s at 1 Hz; the estimate is offset by (0.3, 0.4, 0) then (0, 0, 1.2).
    t = np.arange(11.0)
    gt = np.column_stack([t, 0 * t, 0 * t])
    off = np.zeros((11, 3))
    off[:5] = [0.3, 0.4, 0.0]
    off[5:] = [0.0, 0.0, 1.2]
    ev = evaluate_trajectories(_traj(t, gt + off), _traj(t, gt))
    m = ev.metrics
    assert m["ate"] == pytest.approx(math.sqrt((5 * 0.25 + 6 * 1.44) / 11))
    assert m["ate_h"] == pytest.approx(math.sqrt(5 * 0.25 / 11))
    assert m["ate_v"] == pytest.approx(math.sqrt(6 * 1.44 / 11))
    # 1 s windows: only the step from i=4 to i=5 differs: |(-0.3,-0.4,1.2)| = 1.3.
    assert m["rte_1s"] == pytest.approx(1.3 / 10)
    assert m["rte_1s_rmse"] == pytest.approx(math.sqrt(1.69 / 10))
    # 5 s windows start at 0..5: those starting at 0..4 cross the step.
    assert m["rte_5s"] == pytest.approx(5 * 1.3 / 6)
    assert m["drift_pct"] == pytest.approx(100 * 1.2 / 10)
    assert ev.path_length_m == pytest.approx(10.0)
    assert ev.n_poses == 11


def _brute_force(t, p_est, p_gt, window):
    """The paper's formulas written as plain loops over matching timestamps."""
    sq, sq_h, sq_v = 0.0, 0.0, 0.0
    for a, b in zip(p_est, p_gt):
        d = a - b
        sq += d @ d
        sq_h += d[0] ** 2 + d[1] ** 2
        sq_v += d[2] ** 2
    n = len(t)
    errors = []
    for i in range(n):
        for j in range(i, n):
            if abs(t[j] - t[i] - window) < 1e-6:
                errors.append(np.linalg.norm((p_gt[j] - p_gt[i]) - (p_est[j] - p_est[i])))
    length = sum(np.linalg.norm(p_gt[k + 1] - p_gt[k]) for k in range(n - 1))
    drift = 100 * np.linalg.norm(p_est[-1] - p_gt[-1]) / length
    return math.sqrt(sq / n), math.sqrt(sq_h / n), math.sqrt(sq_v / n), float(np.mean(errors)), drift


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_brute_force_implementation(seed):
    t, p, rot = _random_walk(seed, n=700)
    rng = np.random.default_rng(seed + 10)
    p_est = p + np.cumsum(rng.normal(0, 0.01, p.shape), axis=0)
    ev = evaluate_trajectories(_traj(t, p_est, rot), _traj(t, p, rot))
    a, a_h, a_v, r1, drift = _brute_force(t, p_est, p, 1.0)
    r5 = _brute_force(t, p_est, p, 5.0)[3]
    m = ev.metrics
    assert m["ate"] == pytest.approx(a, rel=1e-12)
    assert m["ate_h"] == pytest.approx(a_h, rel=1e-12)
    assert m["ate_v"] == pytest.approx(a_v, rel=1e-12)
    assert m["rte_1s"] == pytest.approx(r1, rel=1e-12)
    assert m["rte_5s"] == pytest.approx(r5, rel=1e-12)
    assert m["drift_pct"] == pytest.approx(drift, rel=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_se3_ate_equals_evo_ape(seed):
    pytest.importorskip("evo")
    from evo.core import metrics as evo_metrics
    from evo.core.trajectory import PoseTrajectory3D

    t, p, rot = _random_walk(seed)
    truth = Rotation.from_rotvec([0.1, -0.2, 0.7])
    rng = np.random.default_rng(seed)
    p_est = truth.apply(p + rng.normal(0, 0.05, p.shape)) + [3.0, -1.0, 0.5]
    rot_est = truth * rot
    est, gt = _traj(t, p_est, rot_est), _traj(t, p, rot)
    ours = evaluate_trajectories(est, gt, align="se3").metrics["ate"]

    def evo_traj(tr):
        return PoseTrajectory3D(positions_xyz=tr.p, orientations_quat_wxyz=tr.q, timestamps=tr.t)

    e_est, e_gt = evo_traj(est), evo_traj(gt)
    e_est.align(e_gt, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((e_gt, e_est))
    assert abs(ours - ape.get_statistic(evo_metrics.StatisticsType.rmse)) < 1e-9


def test_alignments_recover_known_transforms():
    t, p, _ = _random_walk(5)
    R = Rotation.from_rotvec([0.3, 0.2, -1.0]).as_matrix()
    moved = p @ R.T + [1.0, 2.0, 3.0]
    R_hat, t_hat = umeyama_se3(p, moved)
    np.testing.assert_allclose(R_hat, R, atol=1e-10)
    np.testing.assert_allclose(t_hat, [1, 2, 3], atol=1e-10)
    Rz = rot_z(0.8)
    R_hat, t_hat = align_yaw(p, p @ Rz.T + [4.0, 0, -1.0])
    np.testing.assert_allclose(R_hat, Rz, atol=1e-10)
    np.testing.assert_allclose(t_hat, [4, 0, -1], atol=1e-10)


def test_yaw_alignment_cannot_undo_tilt_but_se3_can():
    t, p, rot = _random_walk(6)
    tilt = Rotation.from_rotvec([0.2, 0.0, 0.5])
    est = _traj(t, tilt.apply(p), tilt * rot)
    gt = _traj(t, p, rot)
    assert evaluate_trajectories(est, gt, "se3").metrics["ate"] < 1e-9
    assert evaluate_trajectories(est, gt, "se3").metrics["rot_rmse_deg"] < 1e-6
    assert evaluate_trajectories(est, gt, "yaw").metrics["ate"] > 1e-3
    assert evaluate_trajectories(est, gt, "none").metrics["ate"] > evaluate_trajectories(est, gt, "yaw").metrics["ate"]


def test_rates_differ_interpolates_the_faster_one():
    t_gt = np.arange(0, 10, 0.001)
    p_gt = np.column_stack([np.sin(t_gt), np.cos(t_gt), 0.1 * t_gt])
    t_est = np.arange(0.05, 9.9, 0.1)
    p_est = np.column_stack([np.sin(t_est), np.cos(t_est), 0.1 * t_est]) + [0.0, 0.0, 0.5]
    ev = evaluate_trajectories(_traj(t_est, p_est), _traj(t_gt, p_gt))
    assert ev.n_poses == len(t_est)
    assert ev.metrics["ate_v"] == pytest.approx(0.5, abs=1e-9)
    assert ev.metrics["ate_h"] < 1e-6


def test_gaps_are_not_bridged_and_bad_pairs_refused():
    t = np.arange(0, 10, 0.01)
    p = np.column_stack([t, 0 * t, 0 * t])
    keep = (t < 4) | (t > 6)
    est = _traj(t[::10], p[::10])
    ev = evaluate_trajectories(est, _traj(t[keep], p[keep]))
    assert ev.n_poses == int(np.sum((t[::10] < 4) | (t[::10] > 6)))
    with pytest.raises(InputError, match="do not overlap"):
        evaluate_trajectories(_traj(t, p), _traj(t + 100, p))
    with pytest.raises(InputError, match="too short"):
        evaluate_trajectories(_traj(t[:1], p[:1]), _traj(t, p))


def test_short_sequence_gives_nan_rte_and_aggregate_ignores_it():
    t = np.arange(0, 3, 0.1)
    p = np.column_stack([t, 0 * t, 0 * t])
    short = evaluate_trajectories(_traj(t, p + 0.1), _traj(t, p))
    assert math.isnan(short.metrics["rte_5s"]) and short.to_json()["rte_5s"] is None
    t2 = np.arange(0, 10, 0.1)
    p2 = np.column_stack([t2, 0 * t2, 0 * t2])
    long = evaluate_trajectories(_traj(t2, p2 + 0.3), _traj(t2, p2))
    agg = aggregate([short, long])
    assert agg["ate"]["mean"] == pytest.approx(np.mean([short.metrics["ate"], long.metrics["ate"]]))
    assert agg["ate"]["std"] == pytest.approx(np.std([short.metrics["ate"], long.metrics["ate"]]))
    assert agg["rte_5s"]["n"] == 1 and agg["ate"]["n"] == 2


def test_rte_cdf_is_monotone_and_ends_at_one():
    t, p, _ = _random_walk(7)
    ev = evaluate_trajectories(_traj(t, p + np.random.default_rng(0).normal(0, 0.1, p.shape)), _traj(t, p))
    x, y = rte_cdf(ev.rte_errors["rte_5s"])
    assert np.all(np.diff(x) >= 0) and y[-1] == 1.0 and len(x) == len(t) - 500


LEVEL_CPF = Rotation.from_matrix(np.column_stack([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]))
"""CPF (x left, y up, z forward) level and facing world +X."""


def test_heading_rmse_sees_yaw_only_and_wraps():
    t = np.arange(0.0, 4.0, 0.5)
    gt_rot = Rotation.from_euler("z", np.full((len(t), 1), 3.1)) * LEVEL_CPF
    p = np.zeros((len(t), 3))
    yawed = Rotation.from_euler("z", np.where(np.arange(len(t)) % 2 == 0, 0.1, -0.1)[:, None]) * gt_rot
    gt, est = _traj(t, p, gt_rot), _traj(t, p, yawed)
    assert evaluate_trajectories(est, gt).metrics["heading_rmse_deg"] == pytest.approx(np.degrees(0.1), rel=1e-9)
    pitched = gt_rot * Rotation.from_euler("x", np.full((len(t), 1), 0.3))
    assert evaluate_trajectories(_traj(t, p, pitched), gt).metrics["heading_rmse_deg"] < 1e-9
