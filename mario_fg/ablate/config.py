"""Configuration of the ablation grid (``mario-fg ablate``)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from mario_fg.train.config import DataConfig

SENSOR_ORDER: tuple[str, ...] = ("base", "pose", "sec-imu", "baro", "mag", "all")
"""Table 1's columns: Base, +Pose, +sec. IMU, +Baro, +Mag, +All."""
VARIANTS: tuple[str, ...] = ("network", "network-fused", "graph-fused", "hybrid")
BACKBONE_ORDER: tuple[str, ...] = ("tlio", "airio", "ronin", "eqnio")
ABLATION_MODELS: tuple[str, ...] = ("tlio-all-early", "tlio-all-xattn", "tlio-all-gravity")
"""TLIO +All trained with early-concat / cross-attention fusion, and with gravity left in the accelerometer input."""
BENCHMARK = DataConfig(root="protocol")
"""The simulated benchmark the shipped weights are trained on (``scripts/train_shipped.py``'s DATA): the
benchmark protocol (``train.dataset.PROTOCOL_ROOT``, ``mario_fg.sim.benchmark.PROTOCOL``: its test split
holds unseen subjects)."""


@dataclass
class AblateConfig:
    """The grid: ``variants`` x ``backbones`` x ``sensor_sets`` (Table 1), plus the fusion and
    gravity ablation models run with ``ablation_methods``, on the first ``sequences`` (0 = all)
    test recordings of ``root`` (at most ``per_subject`` per simulated person, 0 = all) (empty: the simulated benchmark of :data:`BENCHMARK`), whole
    (``duration`` 0, the default: heading and vertical drift only grow large after minutes, and
    30 s crops of 19-49 m of path could not resolve a 30-40 % effect) or cropped to ``duration``
    s; graphs with keyframes at ``keyframe_hz``. ``init_from_truth`` (the default, the benchmark protocol):
    every estimator starts at the true initial state and is scored without alignment; off, it starts
    from the sensors (no ground truth read) and is scored after the yaw + translation alignment
    (``eval.alignment``, mode ``yaw``), as ``mario-fg demo`` does.

    ``backend``: ``process`` (a process pool of ``workers``), ``serial`` or ``ray``.
    ``cache_dir``: per-cell results (empty: ``<mario-fg cache>/ablate``); ``refresh``: recompute
    cached cells computed with another estimator source version; ``compute`` False: tables from
    the cache only (missing cells ``pending``). ``out``: report stem
    (``.md`` and ``.json`` are written), ``figures``: folder of the figures.
    """

    variants: tuple[str, ...] = VARIANTS
    backbones: tuple[str, ...] = BACKBONE_ORDER
    sensor_sets: tuple[str, ...] = SENSOR_ORDER
    ablation_models: tuple[str, ...] = ABLATION_MODELS
    ablation_methods: tuple[str, ...] = ("network", "network-fused")
    root: str = ""
    sequences: int = 0
    per_subject: int = 0
    duration: float = 0.0
    keyframe_hz: float = 10.0
    init_from_truth: bool = True
    backend: str = "process"
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    cache_dir: str = ""
    out: str = "results/ablation_tables"
    figures: str = "results/figures"
    refresh: bool = False
    compute: bool = True
    progress: bool = True
