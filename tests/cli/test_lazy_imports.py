"""A subcommand imports only what it needs: ``info``, ``evaluate`` and the help of the
estimators load no torch (start-up cost; the figures are in the issue notes, not asserted here)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mario_fg.data.h5format import save_recording
from mario_fg.sim import default_recording


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("lazy") / "rec.h5"
    save_recording(default_recording(duration=3.0, seed=2, scenario="walk"), path)
    return path


@pytest.mark.parametrize("argv", [["info", "{rec}"], ["estimate", "--help"], ["ablate", "--help"], ["train", "--help"]])
def test_subcommand_loads_no_torch(recording_file, argv):
    args = [a.format(rec=recording_file) for a in argv]
    code = (
        "import sys\nfrom mario_fg.cli import main\n"
        f"rc = main({args!r})\n"
        "print('TORCH' if 'torch' in sys.modules else 'NO-TORCH', rc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout.split()
    assert out[-2:] == ["NO-TORCH", "0"], out


def test_the_cli_module_loads_only_the_standard_library_before_its_signal_handlers():
    """Importing ``mario_fg.cli`` (what runs before ``main`` installs the Ctrl-C / SIGTERM handlers)
    loads no other project module than ``mario_fg.errors``, and no numpy."""
    code = "import sys\nimport mario_fg.cli\nprint(sorted(m for m in sys.modules if m.startswith(('mario_fg', 'numpy'))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout.strip()
    assert out == "['mario_fg', 'mario_fg.cli', 'mario_fg.errors']", out
