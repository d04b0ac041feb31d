"""The time-ordered fixed-lag smoother against gtsam's IncrementalFixedLagSmoother."""

from __future__ import annotations

import re
import warnings

import gtsam
import numpy as np
import pytest
from synthetic import kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories
from mario_fg.graph import incremental
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.fixed_lag import TimeOrderedFixedLag


@pytest.fixture(scope="module")
def noisy():
    return kinematic_recording(30.0, seed=1, noise=True)


def _solve(rec, sensors, lag_s, relin_window_s, engine="time-ordered", monkeypatch=None, factory=None):
    config = GraphConfig(sensors=SENSOR_SETS[sensors], attitude_prior=False)
    if factory is not None:
        monkeypatch.setitem(incremental.FIXED_LAG_ENGINES, engine, factory)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return incremental.solve_incremental(rec, config, "fixed-lag", lag_s, relin_window_s=relin_window_s, engine=engine)


def test_relinearising_the_whole_lag_is_gtsams_fixed_lag_smoother(noisy):
    """Same factors, same relinearisation: only the elimination order differs, so the estimates agree
    to round-off (the magnetometer's shared states included)."""
    ours = _solve(noisy, "all", 3.0, None)
    theirs = _solve(noisy, "all", 3.0, None, engine="gtsam")
    np.testing.assert_array_equal(ours.trajectory.t, theirs.trajectory.t)
    assert np.max(np.linalg.norm(ours.trajectory.p - theirs.trajectory.p, axis=1)) < 1e-4


@pytest.mark.parametrize("sensors", ["base", "baro", "mag", "sec-imu", "all"])
def test_short_relinearisation_window_keeps_the_whole_lag_answer(noisy, sensors):
    """Relinearising the newest 1 s of a 4-s lag (3 to 5 states per keyframe, with and without the
    shared states): every keyframe estimated and no less accurate than relinearising the whole lag
    (measured, ATE m whole / 1 s: base 16.29 / 16.29, baro 12.67 / 4.96, mag 13.55 / 13.22,
    sec-imu 8.14 / 8.14, all 6.89 / 2.94; this recording drifts, so the answers differ by metres)."""
    whole = _solve(noisy, sensors, 4.0, None)
    short = _solve(noisy, sensors, 4.0, 1.0)
    np.testing.assert_array_equal(short.trajectory.t, whole.trajectory.t)
    gt = ground_truth_trajectory(noisy.ground_truth)
    ate_whole, ate_short = (evaluate_trajectories(r.trajectory, gt).metrics["ate"] for r in (whole, short))
    assert np.all(np.isfinite(short.trajectory.p))
    assert ate_short <= 1.05 * ate_whole + 0.05, (ate_short, ate_whole)


def _time_ordered(isam: gtsam.ISAM2, path) -> bool:
    """Whether no clique of the Bayes tree holds a newer keyframe's state than its parent's oldest."""
    isam.saveGraph(str(path))
    text = path.read_text()
    labels = dict(re.findall(r'(\d+)\[label="([^"]*)"\]', text))

    def keyframes(clique: str) -> list[int]:
        frontals = labels[clique].split(" : ")[0].split(",")
        return [int(m.group(2)) for m in (re.match(r"\s*([a-z])(\d+)", f) for f in frontals) if m and m.group(1) not in "mi"]

    return all(
        not (keyframes(parent) and keyframes(child)) or max(keyframes(child)) <= min(keyframes(parent))
        for parent, child in re.findall(r"(\d+)->(\d+)", text)
    )


def _checked_engine(ordered: list[bool] | None, tmp_path, engines: list[TimeOrderedFixedLag] | None = None):
    """An engine factory that collects its engines in ``engines`` and whose engines append to
    ``ordered``, after every update, whether the tree is in time order (no check with None)."""

    def make(*args):
        engine = TimeOrderedFixedLag(*args)
        if ordered is not None:
            update = engine.update

            def update_and_check(*update_args):
                update(*update_args)
                ordered.append(_time_ordered(engine.isam, tmp_path / "tree.dot"))

            engine.update = update_and_check
        if engines is not None:
            engines.append(engine)
        return engine

    return make


def test_window_holds_the_lag_and_the_shared_states(noisy, monkeypatch, tmp_path):
    lag_s = 2.0
    engines: list[TimeOrderedFixedLag] = []
    _solve(noisy, "all", lag_s, incremental.RELIN_WINDOW_S, monkeypatch=monkeypatch, factory=_checked_engine(None, tmp_path, engines))
    config = GraphConfig()
    estimate = engines[-1].calculateEstimate()
    poses = [key for key in estimate.keys() if chr(gtsam.Symbol(key).chr()) == "x"]
    assert len(poses) == round(lag_s * config.keyframe_hz) + 1
    assert all(estimate.exists(key) for key in engines[-1].shared) and len(engines[-1].shared) == 2


def test_isams_own_batch_order_is_put_back_in_time_order(noisy, monkeypatch, tmp_path):
    """With FULL_SHARE out of reach, relinearisation steps of 3 s in a 4-s lag affect most of the
    window and fall to ISAM2's batch order with a partial set of groups. The smoother re-eliminates
    the window in time order before it marginalises (without that, marginalisation crashed the
    process): after every update the Bayes tree is in time order again, and every keyframe is
    estimated. (The answer differs from the default path's by round-off, which this drifting
    recording amplifies through the relinearisation threshold: ATE 5.83 against 6.15 m.)"""
    from mario_fg.graph import fixed_lag

    engines: list[TimeOrderedFixedLag] = []
    ordered: list[bool] = []
    checked = _checked_engine(ordered, tmp_path, engines)
    default = _solve(noisy, "all", 4.0, 3.0)
    monkeypatch.setattr(fixed_lag, "FULL_SHARE", 2.0)
    forced = _solve(noisy, "all", 4.0, 3.0, monkeypatch=monkeypatch, factory=checked)
    assert sum(e.reorders for e in engines) > 0
    assert ordered and all(ordered)
    np.testing.assert_array_equal(forced.trajectory.t, default.trajectory.t)
    assert np.all(np.isfinite(forced.trajectory.p))


def test_default_updates_keep_the_tree_in_time_order(noisy, monkeypatch, tmp_path):
    """The invariant itself, after every update of the default smoother (a 2-s lag so that the
    window marginalises from the 11th update on)."""
    ordered: list[bool] = []
    checked = _checked_engine(ordered, tmp_path)
    _solve(noisy, "all", 2.0, incremental.RELIN_WINDOW_S, monkeypatch=monkeypatch, factory=checked)
    assert len(ordered) > 100 and all(ordered)


def test_shared_states_without_factors_yet(noisy, monkeypatch, tmp_path):
    """A magnetometer that starts 2 s late: psi0 and the hard iron exist from the first keyframe
    but no factor holds them yet, and ISAM2 knows only variables that some factor involves (the
    groups named them and the update failed with 'map::at' on a fresh office recording)."""
    from dataclasses import replace

    late = noisy.mag.t >= noisy.mag.t[0] + 2.0
    rec = replace(noisy, mag=replace(noisy.mag, t=noisy.mag.t[late], field=noisy.mag.field[late]))
    ordered: list[bool] = []
    checked = _checked_engine(ordered, tmp_path)
    result = _solve(rec, "all", 2.0, incremental.RELIN_WINDOW_S, monkeypatch=monkeypatch, factory=checked)
    assert len(result.trajectory) == len(_solve(noisy, "all", 2.0, incremental.RELIN_WINDOW_S).trajectory)
    assert all(ordered) and np.all(np.isfinite(result.trajectory.p))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason="the fixed lag loses the heading on this walk (docs/graph.md: the marginal formed while heading and hard iron are inseparable)")
def test_fixed_lag_keeps_the_heading_on_a_walk_that_barely_turns():
    """Fresh walk, seed 9917, 300 s, sensor start, no truth: the batch graph and ISAM2 hold the heading
    (RMSE 0.85 / 0.80 deg, yaw-aligned), every fixed-lag setting measured lost it (41-99 deg). Passes
    once the fixed lag keeps it within 5 deg."""
    from dataclasses import replace

    from mario_fg import pipeline
    from mario_fg.sim import SimConfig, simulate_recording

    rec = simulate_recording(SimConfig(duration=300.0, seed=9917, scenario="walk"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = pipeline.estimate(replace(rec, ground_truth=None), pipeline.EstimatorSpec(method="classical", sensors="all", smoother="fixed-lag"))
    metrics = evaluate_trajectories(est.trajectory, ground_truth_trajectory(rec.ground_truth), align="yaw").metrics
    assert metrics["heading_rmse_deg"] < 5.0, metrics["heading_rmse_deg"]
