"""Time windows of a recording, from memory or read piece by piece from an HDF5 file.

The fixed-lag smoother (:func:`mario_fg.graph.incremental.solve_incremental`) works through a
long recording one window at a time, so it never holds more than a window of samples.
``window(t_a, t_b)`` gives the primary IMU on exactly [t_a, t_b] (the window's keyframes then
sit on the same samples as the whole recording's) and every other stream on
[t_a - ``MARGIN_S``, t_b + ``MARGIN_S``] (interpolation across the window's ends; at least
its two nearest samples when it has a dropout there, so every window keeps every stream). Ground
truth comes along as poses only (no lower body or labels): the estimator's start state is
the true one when it is known (:func:`mario_fg.estimate.strapdown.initial_state`).
:class:`FileWindows` keeps only the timestamps of each stream in memory and reads the
samples of a window with HDF5 slicing.
"""

from __future__ import annotations

import os
import warnings
from typing import Protocol

import numpy as np

from mario_fg.data.h5format import open_recording, read_ground_truth, read_names, read_sensors, read_times
from mario_fg.data.quality import warn_gaps, warn_imu2_clock, warn_saturation, warn_span, warn_stuck
from mario_fg.data.recording import GroundTruth, Recording, require, stream_rows
from mario_fg.data.validation import check_imu_gaps, check_imu_rate, check_times, validate_recording
from mario_fg.errors import InputError

MARGIN_S = 0.5
PROBE_S = 60.0
"""Seconds of samples from the start that :class:`FileWindows` checks on opening."""


class RecordingWindows(Protocol):
    """What the windowed smoother needs: the primary-IMU times and a window reader."""

    imu_t: np.ndarray

    def window(self, t_a: float, t_b: float) -> Recording: ...


def window_rows(times: dict[str, np.ndarray], t_a: float, t_b: float) -> dict[str, slice]:
    """Per stream role, the sample rows of the window [t_a, t_b] (see the module docstring)."""
    rows = {}
    for role, t in times.items():
        margin = 0.0 if role == "imu" else MARGIN_S
        lo, hi = int(np.searchsorted(t, t_a - margin, "left")), int(np.searchsorted(t, t_b + margin, "right"))
        if role != "imu" and hi - lo < 2:  # a stream in a dropout (or over) still gives its nearest samples
            lo = max(0, min(lo, len(t) - 2))
            hi = min(len(t), lo + 2)
        rows[role] = slice(lo, hi)
    return rows


class MemoryWindows:
    """Windows of a recording already in memory (views, no copies)."""

    def __init__(self, rec: Recording):
        self.rec = rec
        self.imu_t = rec.imu.t

    def window(self, t_a: float, t_b: float) -> Recording:
        streams: dict = dict(self.rec.streams())
        gt = self.rec.ground_truth
        if gt is not None:
            streams["ground_truth"] = GroundTruth(t=gt.t, p=gt.p, q=gt.q, v=gt.v)
        rows = window_rows({role: s.t for role, s in streams.items()}, t_a, t_b)
        cut = {
            role: stream_rows(s, rows[role])
            for role, s in streams.items()
        }
        return Recording(start_ns=self.rec.start_ns, metadata=self.rec.metadata, **cut)


class FileWindows:
    """Windows of a mario-fg HDF5 recording, read from disk when asked for.

    On opening, the checks that need the whole recording run on what is in memory: every
    stream's timestamps (monotonic, finite; the primary IMU's rate and longest gap, refused as
    in :func:`mario_fg.data.validation.validate_recording`; gaps and spans warned) and the
    first ``PROBE_S`` seconds of samples (units, dead or bad auxiliary streams, which are then
    left out of every window; saturation, stuck axes, second-IMU clock offset). Each window is
    validated again when read (finite values, spikes), without the degraded-input warnings.
    ``ground_truth=False``: ``/ground_truth`` is never opened (the windows carry no truth);
    ``check=False`` skips the opening checks.
    """

    def __init__(self, path: str | os.PathLike, ground_truth: bool = True, check: bool = True):
        self.path = str(path)
        with open_recording(path) as (f, start_ns, _metadata):
            self.times = read_times(f, self.path, start_ns, ground_truth=ground_truth)
            self.names = read_names(f, self.path, self.times)
        self.imu_t = self.times["imu"]
        if check:
            self._check()

    def _check(self) -> None:
        source = self.path
        for role, t in list(self.times.items()):
            try:
                check_times(t, source, self.names[role])
            except InputError as exc:
                if role in ("imu", "ground_truth"):
                    raise
                warnings.warn(f"{exc}: left out (fix the stream to use it)", stacklevel=3)
                del self.times[role]
        imu = self.names["imu"]
        require(len(self.imu_t) >= 2, source, imu, f"{len(self.imu_t)} sample(s): an IMU stream needs at least 2")
        check_imu_rate(self.imu_t, source, imu)
        check_imu_gaps(self.imu_t, source, imu)
        for role, t in self.times.items():
            if role != "ground_truth":
                warn_gaps(t, source, self.names[role])
            if role not in ("imu", "ground_truth"):
                warn_span(t, self.imu_t, source, self.names[role])
        probe = self.window(float(self.imu_t[0]), float(min(self.imu_t[0] + PROBE_S, self.imu_t[-1])))
        for role in ("imu2", "mag", "baro"):
            if role in self.times and getattr(probe, role) is None:
                del self.times[role]
        for s in (probe.imu, probe.imu2):
            if s is not None:
                warn_saturation(s, source)
                warn_stuck(s, source)
        if probe.imu2 is not None:
            warn_imu2_clock(probe, source)

    def window(self, t_a: float, t_b: float) -> Recording:
        rows = window_rows(self.times, t_a, t_b)
        with open_recording(self.path) as (f, start_ns, metadata):
            rec = read_sensors(f, self.path, start_ns, metadata, rows=rows, roles=tuple(self.times))
            if "ground_truth" in rows:
                rec.ground_truth = read_ground_truth(f, self.path, start_ns, rows["ground_truth"])
        validate_recording(rec, f"{self.path} [{t_a:.1f}, {t_b:.1f}] s", warn=False)
        return rec
