"""Fixtures of the network tests: a tiny simulated benchmark and its streams (session scope)."""

from __future__ import annotations

import pytest
import torch

from mario_fg.sim.benchmark import BenchmarkSpec, generate_benchmark
from mario_fg.train.dataset import cached_streams, split_files


@pytest.fixture(scope="session")
def tiny_bench(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    generate_benchmark(root, BenchmarkSpec(subjects=3, recordings_per_subject=1, duration=20.0, scenarios=("walk",), seed=3), progress=False)
    return root


@pytest.fixture(scope="session")
def tiny_streams(tiny_bench, tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    return [cached_streams(f, "gt", cache) for f in split_files(tiny_bench, "train")]


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
