"""What the benchmark and reproduction scripts share: provenance, machine facts, peak memory,
thread setup and scoring against the simulated or recorded truth.

Scripts run as ``python scripts/NAME.py``, which puts this folder on ``sys.path``:
``from _common import provenance, score, single_thread``.
"""

from __future__ import annotations

import os
import platform
import resource
import shlex
import subprocess
import sys
import time
from pathlib import Path

from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory
from mario_fg.eval import evaluate_trajectories

ROOT = Path(__file__).resolve().parent.parent


def command_line(argv: list[str] | None = None) -> str:
    """The command that ran this script, as typed from the repository root (``argv``: the
    arguments a ``main(argv)`` was called with, default ``sys.argv[1:]``)."""
    script = Path(sys.argv[0]).resolve()
    try:
        name = str(script.relative_to(ROOT))
    except ValueError:
        name = str(script)
    return " ".join(["python", name, *map(shlex.quote, sys.argv[1:] if argv is None else argv)])


def git_commit() -> str:
    """The repository's HEAD commit (with ``+dirty`` for uncommitted changes), or ``unknown``."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty.strip() else "")


def machine_info() -> dict:
    """CPU count, platform, Python, torch version and the 1-min load average (timings on a busy machine read high)."""
    info = {"cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()}
    if "torch" in sys.modules:
        torch = sys.modules["torch"]
        info |= {"torch": torch.__version__, "torch_threads": torch.get_num_threads()}
    info["loadavg_1min"] = os.getloadavg()[0]
    return info


def provenance(**extra) -> dict:
    """The ``_source`` record of a results file: command, commit, UTC time, machine, plus ``extra`` (seed, data...)."""
    return {"command": command_line(), "commit": git_commit(), "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "machine": machine_info(), **extra}


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB; Linux reports ``ru_maxrss`` in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def single_thread(*_args) -> None:
    """One BLAS / torch thread in this process (timings per core; also a process-pool ``initializer``)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    import torch

    torch.set_num_threads(1)


def load_or_simulate(name: str, duration: float = 300.0, scenario: str = "mixed") -> Recording:
    """A recording file, or ``seed:N``: a fresh simulation of seed N (``duration`` s, ``scenario``),
    the same recording as ``mario-fg simulate --seed N --duration D --scenario S``."""
    if name.startswith("seed:"):
        from mario_fg.sim import default_recording

        return default_recording(duration=duration, seed=int(name[5:]), scenario=scenario)
    from mario_fg.data.h5format import load_recording

    return load_recording(name)


def score(traj: Trajectory, rec: Recording, align: str = "none") -> dict[str, float]:
    """Every trajectory metric of ``traj`` against the recording's ground truth (``mario_fg.eval``)."""
    if rec.ground_truth is None:
        raise ValueError("the recording has no ground truth to score against")
    return evaluate_trajectories(traj, ground_truth_trajectory(rec.ground_truth), align=align).metrics
