"""The path-cell weighting of the magnetometer rows (``graph.mag_disturbance``)."""

from __future__ import annotations

from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import X
from synthetic import kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.geometry import rotation_from_wxyz
from mario_fg.graph.builder import HARD_IRON_KEY, PSI0_KEY, build_graph
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.mag_disturbance import cell_sigmas, place_cells, weight_mag_by_place


def test_cell_sigmas_by_hand():
    s = cell_sigmas(np.array([4, 4, 4, 7, 2, 2]), 0.03, 0.05)
    n = np.array([3, 3, 3, 1, 2, 2])
    np.testing.assert_allclose(s, np.sqrt(0.03**2 + n * 0.05**2))
    # the cell's information about a constant heading is that of one sample of variance sd^2 + sw^2 / n
    assert np.sum(1.0 / s[:3] ** 2) == pytest.approx(1.0 / (0.05**2 + 0.03**2 / 3))


def test_a_swaying_seat_stays_in_few_cells_a_slow_walk_crosses_one_per_metre():
    t = np.arange(0.0, 60.0, 0.1)
    line = np.column_stack([0.5 * t, np.zeros_like(t), np.full_like(t, 1.6)])  # 30 m at 0.5 m/s
    assert len(np.unique(place_cells(t, line, 1.0))) == pytest.approx(30, abs=1)
    # 60 s in place: 3-cm sway plus 1-cm keyframe jitter, about 20 m of traced path, 1-4 cells
    rng = np.random.default_rng(0)
    seat = np.array([0.5, 0.5, 1.2]) + 0.03 * np.column_stack([np.sin(1.3 * t), np.cos(0.7 * t), np.zeros_like(t)])
    seat += rng.normal(0.0, 0.01, seat.shape)
    assert np.sum(np.linalg.norm(np.diff(seat[:, :2], axis=0), axis=1)) > 10.0
    assert len(np.unique(place_cells(t, seat, 1.0))) <= 4
    with pytest.raises(ValueError, match="mag_cell_m"):
        place_cells(t, seat, 0.0)


@pytest.fixture(scope="module")
def walk():
    rec = kinematic_recording(duration=12.0)
    return rec, initial_state(rec), ground_truth_trajectory(rec.ground_truth)


def test_rows_in_place_share_one_cell_and_graph_and_batches_agree(walk):
    rec, start, gt = walk
    config = GraphConfig(sensors=SENSOR_SETS["all"])
    cg = build_graph(rec, start, config)
    n = len(cg.kf_t)
    # the first half walked at the true positions, the second half at one place (one cell)
    p = gt.p[np.searchsorted(gt.t, cg.kf_t)].copy()
    p[n // 2 :] = p[n // 2]
    weight_mag_by_place(cg, p, config)
    keys, _, W = cg.batches.rows("mag_field_heading")
    k = np.array([gtsam.Symbol(int(key)).index() for key in keys[:, 0]])
    still = k > n // 2 + 1
    sigma = 1.0 / W[:, 0, 0]
    in_last_cell = np.isclose(sigma, sigma[-1])  # the rows in place and those walked in the same cell
    assert in_last_cell[still].all() and in_last_cell.sum() < still.sum() + 25
    expected = np.sqrt(config.mag_white_sigma_rad**2 + in_last_cell.sum() * config.mag_disturbance_sigma_rad**2)
    assert sigma[-1] == pytest.approx(expected)
    assert sigma[~in_last_cell].max() < 0.5 * expected
    # the per-factor copies in the graph carry the same sigma as the batched rows: same total error
    values = _values_at(cg, gt)
    per_factor = sum(cg.graph.at(i).error(values) for i in cg.batches.indices)
    assert per_factor == pytest.approx(cg.batches.bind(values).error(values), rel=1e-9)
    # off: sigmas untouched
    cg2 = build_graph(rec, start, replace(config, mag_cell_m=None))
    weight_mag_by_place(cg2, p, replace(config, mag_cell_m=None))
    np.testing.assert_allclose(1.0 / cg2.batches.rows("mag_field_heading")[2][:, 0, 0], config.mag_sigma_rad)


def _values_at(cg, gt) -> gtsam.Values:
    """Poses at the truth, north at azimuth pi/2 (tests.synthetic), no hard iron."""
    values = gtsam.Values()
    idx = np.searchsorted(gt.t, cg.kf_t)
    R = rotation_from_wxyz(gt.q[idx]).as_matrix()
    for k, i in enumerate(idx):
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(R[k]), gt.p[i]))
    values.insert(PSI0_KEY, np.pi / 2)
    values.insert(HARD_IRON_KEY, np.zeros(3))
    return values
