"""Shared fixtures."""

from __future__ import annotations

import pytest
from synthetic import make_recording

from mario_fg.data import Recording
from mario_fg.paths import data_root


@pytest.fixture
def recording() -> Recording:
    return make_recording()


@pytest.fixture
def shared_data():
    """The real-data folder, or skip with the reason when it is absent."""
    root = data_root()
    if not root.is_dir():
        pytest.skip(f"real data not found at {root} (set MARIO_FG_DATA)")
    return root
