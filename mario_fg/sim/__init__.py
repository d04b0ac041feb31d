"""Simulator of a person wearing Aria-like dual-IMU glasses, with lower-body pose truth.

Entry points: :func:`simulate_recording` / :func:`default_recording` (a
:class:`~mario_fg.data.recording.Recording`), :func:`simulate` (the recording plus the
internal body motion and device trajectory), :class:`SimConfig` (all settings).
"""

from mario_fg.sim.config import SCENARIOS, SimConfig
from mario_fg.sim.simulate import (
    Simulation,
    default_recording,
    simulate,
    simulate_recording,
)

__all__ = ["SCENARIOS", "SimConfig", "Simulation", "default_recording", "simulate", "simulate_recording"]
