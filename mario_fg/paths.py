"""Where the project's shared real data lives."""

from __future__ import annotations

import os
from pathlib import Path

DATA_ENV_VAR = "MARIO_FG_DATA"
"""Environment variable that overrides the data folder."""


def data_root() -> Path:
    """The shared data folder: ``$MARIO_FG_DATA`` if set, else ``../shared/data`` from the repo root."""
    env = os.environ.get(DATA_ENV_VAR)
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parent.parent.parent / "shared" / "data"
