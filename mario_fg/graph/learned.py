"""Learned measurements in the graph: a displacement network's outputs as displacement factors.

For every keyframe j at least ``window_s`` after the start, the 200-sample window ending at
keyframe j is fed to the network (attitude from the orientation smoother, never ground truth);
its displacement d_hat over the window, in the heading frame of the window's first state
i (the keyframe ``window_s`` earlier), enters as ``factors.displacement_factor(X_i, X_j)``
with the network's diagonal variance exp(2 log sigma). Windows overlap (one per keyframe),
so their errors are correlated; the variance is inflated by the overlap factor
(``window_s * keyframe_hz``) until it is calibrated on validation data (NEES, issue 6).
"""

from __future__ import annotations

import numpy as np
import torch
from gtsam.symbol_shorthand import X

import factors
from mario_fg.data.recording import Recording
from mario_fg.data.resample import common_span
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import NavState
from mario_fg.graph.builder import ClassicalGraph
from mario_fg.nets.models import SENSOR_SETS
from mario_fg.nets.registry import load_checkpoint, load_model
from mario_fg.train.features import RATE_HZ, recording_streams, window

DISPLACEMENT_BACKBONES = ("tlio",)
BATCH = 64


@torch.no_grad()
def _predict(model: torch.nn.Module, st, sensors: str, starts: list[int], length: int, remove_gravity: bool) -> tuple[np.ndarray, np.ndarray]:
    keys = SENSOR_SETS[sensors]
    means, logstds = [], []
    for i in range(0, len(starts), BATCH):
        xs = [window(st, "tlio", s, length, remove_gravity)[0] for s in starts[i : i + BATCH]]
        out = model({k: torch.from_numpy(np.stack([x[k] for x in xs])) for k in keys})
        means.append(out["mean"].numpy())
        logstds.append(out["logstd"].numpy())
    return np.concatenate(means), np.concatenate(logstds)


def add_displacement_factors(
    cg: ClassicalGraph, rec: Recording, start: NavState, model_name: str, keyframe_hz: float, window_s: float = 1.0
) -> int:
    """Add one learned displacement factor per keyframe (see module docstring); returns how many."""
    ckpt = load_checkpoint(model_name)
    arch, sensors = ckpt["config"]["model"]["arch"], ckpt["config"]["model"]["sensors"]
    if arch not in DISPLACEMENT_BACKBONES:
        raise InputError(f"model '{model_name}' is a {arch}; displacement factors need one of {', '.join(DISPLACEMENT_BACKBONES)}")
    orientation = "orient" if rec.mag is not None else "gyro"
    st = recording_streams(rec, orientation, q0=start.q)
    length = int(round(window_s * RATE_HZ))
    lag = int(round(window_s * keyframe_hz))
    grid_t0 = common_span(rec)[0]
    ends = np.rint((cg.kf_t - grid_t0) * RATE_HZ).astype(int)
    pairs = [(j - lag, j) for j in range(lag, len(cg.kf_t)) if ends[j] - length + 1 >= 1 and ends[j] < len(st)]
    if not pairs:
        return 0
    starts = [int(ends[j]) - length + 1 for _, j in pairs]
    mean, logstd = _predict(load_model(model_name), st, sensors, starts, length, bool(ckpt["config"]["data"]["remove_gravity"]))
    variance = np.exp(2.0 * logstd) * lag
    for (i, j), d, var in zip(pairs, mean, variance):
        cg.interval_factors[j - 1].append(cg.graph.size())
        cg.graph.add(factors.displacement_factor(X(i), X(j), d, var))
    return len(pairs)
