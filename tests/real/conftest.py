"""Fixtures for the real-data tests: shared Aria/Blackbird files, skipped with a reason when absent."""

from __future__ import annotations

from pathlib import Path

import pytest

GEN1_VRS = "aria/gen1_aea_recording/recording.vrs"
GEN2_VRS = "aria/gen2_unit_test/aria_gen2_unit_test_sequence_with_bluetooth.vrs"
MPS_SAMPLE = "aria/gen1_mps_sample"


def _need(root: Path, rel: str) -> Path:
    path = root / rel
    if not path.exists():
        pytest.skip(f"real data file {path} not found (set MARIO_FG_DATA)")
    return path


@pytest.fixture
def projectaria():
    """projectaria-tools' core module, or skip: the VRS loader needs the optional extra."""
    return pytest.importorskip("projectaria_tools.core", reason="projectaria-tools not installed (pip install 'mario-fg[aria]')")


@pytest.fixture
def gen1_vrs(shared_data, projectaria) -> Path:
    return _need(shared_data, GEN1_VRS)


@pytest.fixture
def gen2_vrs(shared_data, projectaria) -> Path:
    return _need(shared_data, GEN2_VRS)


@pytest.fixture
def mps_sample(shared_data) -> Path:
    return _need(shared_data, MPS_SAMPLE)
