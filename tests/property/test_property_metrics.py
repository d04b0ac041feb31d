"""Property tests of the trajectory metrics (:func:`mario_fg.eval.evaluate_trajectories`)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mario_fg.data.trajectory import Trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.geometry import rotation_from_wxyz, wxyz_from_rotation

SETTINGS = settings(max_examples=25, derandomize=True, database=None, deadline=None)


def _walk(seed: int, n: int, rate: float) -> Trajectory:
    """A random smooth-ish walk: random-walk velocity, random-walk rotation vector."""
    rng = np.random.default_rng(seed)
    t = 10.0 + np.arange(n) / rate
    v = np.cumsum(rng.normal(0, 0.3, (n, 3)), axis=0) / np.sqrt(rate)
    p = np.cumsum(v, axis=0) / rate + rng.normal(0, 5, 3)
    q = wxyz_from_rotation(Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)))
    return Trajectory(t=t, p=p, q=q)


def _noisy(traj: Trajectory, seed: int, sigma: float) -> Trajectory:
    rng = np.random.default_rng(seed)
    dq = Rotation.from_rotvec(rng.normal(0, sigma, (len(traj), 3)))
    q = wxyz_from_rotation(rotation_from_wxyz(traj.q) * dq)
    return Trajectory(t=traj.t.copy(), p=traj.p + rng.normal(0, sigma, traj.p.shape), q=q)


def _moved(traj: Trajectory, R: Rotation, t: np.ndarray) -> Trajectory:
    """The same trajectory seen from another world frame: p -> R p + t, q -> R q."""
    return Trajectory(t=traj.t, p=R.apply(traj.p) + t, q=wxyz_from_rotation(R * rotation_from_wxyz(traj.q)))


pairs = st.builds(
    lambda seed, n, sigma: (_walk(seed, n, 20.0), _noisy(_walk(seed, n, 20.0), seed + 1, sigma)),
    st.integers(0, 10**6),
    st.integers(30, 300),
    st.floats(0.0, 2.0),
)
rigid = st.builds(
    lambda rv, t: (Rotation.from_rotvec(rv), np.asarray(t)),
    st.lists(st.floats(-3, 3), min_size=3, max_size=3),
    st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
)


@SETTINGS
@given(seed=st.integers(0, 10**6), n=st.integers(2, 300), align=st.sampled_from(["none", "se3", "yaw"]))
def test_identical_trajectories_score_zero(seed, n, align):
    traj = _walk(seed, n, 20.0)
    m = evaluate_trajectories(traj, traj, align=align).metrics
    for key in ("ate", "ate_h", "ate_v", "drift_pct"):
        assert m[key] < 1e-6
    for key in ("rte_1s", "rte_5s", "rot_rmse_deg"):
        assert np.isnan(m[key]) or m[key] < 1e-5


@SETTINGS
@given(pair=pairs, move=rigid)
def test_se3_ate_is_invariant_to_a_rigid_transform_of_the_estimate(pair, move):
    gt, est = pair
    a = evaluate_trajectories(est, gt, align="se3").metrics
    b = evaluate_trajectories(_moved(est, *move), gt, align="se3").metrics
    assert abs(a["ate"] - b["ate"]) <= 1e-6 * (1 + a["ate"])
    for key in ("rte_1s", "rot_rmse_deg"):
        assert np.isnan(a[key]) and np.isnan(b[key]) or abs(a[key] - b[key]) <= 1e-5 * (1 + a[key])


@SETTINGS
@given(pair=pairs, move=rigid)
def test_unaligned_metrics_are_invariant_to_moving_both_trajectories(pair, move):
    gt, est = pair
    a = evaluate_trajectories(est, gt).metrics
    b = evaluate_trajectories(_moved(est, *move), _moved(gt, *move)).metrics
    for key in ("ate", "rte_1s", "drift_pct", "rot_rmse_deg"):
        assert np.isnan(a[key]) and np.isnan(b[key]) or abs(a[key] - b[key]) <= 1e-6 * (1 + a[key])


@SETTINGS
@given(pair=pairs)
def test_errors_are_non_negative_split_and_symmetric(pair):
    gt, est = pair
    ev = evaluate_trajectories(est, gt)
    m = ev.metrics
    assert all(np.all(e >= 0) for e in ev.rte_errors.values())
    assert m["ate"] >= 0 and m["drift_pct"] >= 0 and m["rot_rmse_deg"] >= 0
    assert abs(m["ate"] ** 2 - m["ate_h"] ** 2 - m["ate_v"] ** 2) <= 1e-9 * (1 + m["ate"] ** 2)
    swapped = evaluate_trajectories(gt, est).metrics  # same timestamps: the roles are symmetric
    for key in ("ate", "ate_h", "ate_v", "rte_1s", "rte_5s", "rot_rmse_deg"):
        assert np.isnan(m[key]) and np.isnan(swapped[key]) or abs(m[key] - swapped[key]) <= 1e-9 * (1 + m[key])


@SETTINGS
@given(seed=st.integers(0, 10**6), n=st.integers(40, 200), offset=st.lists(st.floats(-50, 50), min_size=3, max_size=3))
def test_a_constant_offset_is_the_unaligned_ate_and_vanishes_under_alignment(seed, n, offset):
    gt = _walk(seed, n, 20.0)
    est = Trajectory(t=gt.t, p=gt.p + offset, q=gt.q)
    m = evaluate_trajectories(est, gt).metrics
    assert abs(m["ate"] - np.linalg.norm(offset)) <= 1e-9 * (1 + np.linalg.norm(offset))
    assert evaluate_trajectories(est, gt, align="se3").metrics["ate"] < 1e-6
    assert np.isnan(m["rte_1s"]) or m["rte_1s"] < 1e-9  # RTE sees displacements only
