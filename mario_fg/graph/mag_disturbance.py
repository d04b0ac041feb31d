"""Magnetometer disturbance model: field-heading rows weighted by the place they were taken.

Indoor field disturbances (steel, electronics) bend the measured azimuth by an error that
depends on where the head is, not on when: on the protocol's train split the azimuth error
of the magnetometer samples within 20 deg of north is 2.9 deg (std of the 1-m cell means),
correlated 0.52 / 0.25 / 0.06 over 0.5 / 1 / 2 m of horizontal path and 0.80 between
samples 20 s apart while the head stays within 0.3 m; the scatter inside a cell is 1.8 deg
(``scripts/calibrate_mag_disturbance.py``, results/mag_disturbance.md). Treating 10-Hz
samples as independent lets a minute spent sitting beside a disturbance (600 samples)
outweigh the gyro and turn the whole trajectory.

Model: space is cut into grid cells of ``GraphConfig.mag_cell_m``; the n_c samples taken in
a cell share one disturbance d_c ~ N(0, sigma_d^2) on top of white noise sigma_w. Each of
them gets sigma_i^2 = sigma_w^2 + n_c sigma_d^2, so that the cell carries the information
of one measurement of variance sigma_d^2 + sigma_w^2 / n_c about a constant heading (the
shared error is not a state: no variables are added). At walking speed (about 8 samples per
metre) this gives 0.14 rad per sample, the per-sample sigma the graph used before. The
positions come from the initial guess (no ground truth), averaged over 1-s bins so that
keyframe jitter and head sway do not scatter a seat over many cells.
"""

from __future__ import annotations

import numpy as np
from gtsam import Symbol

from mario_fg.graph.builder import ClassicalGraph
from mario_fg.graph.config import GraphConfig

PLACE_STEP_S = 1.0
"""Bins (s) whose mean position places a keyframe in a cell."""


def place_cells(kf_t: np.ndarray, kf_p: np.ndarray, cell_m: float, step_s: float = PLACE_STEP_S) -> np.ndarray:
    """Cell index (n,) of each keyframe: the grid square of ``cell_m`` (horizontal, and the same
    height band) that holds the mean position of the keyframe's ``step_s`` bin. Swaying about one
    seat stays in one or a few cells however long the path it traces."""
    if cell_m <= 0.0 or not np.isfinite(cell_m):
        raise ValueError(f"mag_cell_m must be positive and finite, got {cell_m}")
    bins = np.floor((kf_t - kf_t[0]) / step_s).astype(np.int64)
    count = np.bincount(bins)
    mean = np.column_stack([np.bincount(bins, kf_p[:, i]) for i in range(3)]) / np.maximum(count, 1)[:, None]
    grid = np.floor(mean[bins] / cell_m).astype(np.int64)
    return np.unique(grid, axis=0, return_inverse=True)[1].reshape(-1)


def cell_sigmas(cells: np.ndarray, white_sigma: float, disturbance_sigma: float) -> np.ndarray:
    """Per-sample sigma (rad) sqrt(sigma_w^2 + n_c sigma_d^2) of samples in cells ``cells`` (ints),
    n_c the number of samples in the sample's cell."""
    _, inverse, counts = np.unique(np.asarray(cells), return_inverse=True, return_counts=True)
    return np.sqrt(white_sigma**2 + counts[inverse] * disturbance_sigma**2)


def weight_mag_by_place(cg: ClassicalGraph, kf_p: np.ndarray, config: GraphConfig) -> None:
    """Set the sigma of every magnetometer field-heading row of ``cg`` from the cells
    (:func:`place_cells`) of the keyframe positions ``kf_p`` (n,3) m in W (:func:`cell_sigmas`);
    no-op without such rows or with ``config.mag_cell_m`` None."""
    keys = cg.batches.rows("mag_field_heading")[0]
    if config.mag_cell_m is None or not len(keys):
        return
    cells = place_cells(cg.kf_t, kf_p, config.mag_cell_m)
    k = np.array([Symbol(int(key)).index() for key in keys[:, 0]])
    sigmas = cell_sigmas(cells[k], config.mag_white_sigma_rad, config.mag_disturbance_sigma_rad)
    cg.batches.set_sigmas("mag_field_heading", cg.graph, sigmas)
