"""Test sequences of the ablation: the simulated benchmark's test split, cropped in time.

The split is the one the shipped weights were trained against (``scripts/train_shipped.py``:
10 subjects x 2 recordings x 150 s, benchmark seed 0, subjects split 6/2/2), so every test
subject is unseen in training. Each sequence is its first ``duration`` seconds (all streams,
truth and lower-body pose cropped to the primary IMU's first sample + ``duration``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mario_fg.data.load import load_any
from mario_fg.data.recording import GroundTruth, LowerBodyPose, Recording
from mario_fg.errors import InputError


@dataclass(frozen=True)
class Sequence:
    """One test sequence: name (the recording's stem), file, crop length in s (0 = whole)."""

    name: str
    path: str
    duration: float = 0.0

    def load(self) -> Recording:
        rec = load_any(self.path)
        return crop_recording(rec, rec.imu.t[0] + self.duration) if self.duration > 0 else rec


def _keep(t: np.ndarray, t_end: float) -> np.ndarray:
    return t <= t_end


def _crop_truth(gt: GroundTruth | None, t_end: float) -> GroundTruth | None:
    if gt is None:
        return None
    k = _keep(gt.t, t_end)
    lb = gt.lower_body
    if lb is not None:
        m = _keep(lb.t, t_end)
        lb = LowerBodyPose(t=lb.t[m], joint_pos=lb.joint_pos[m], joint_rot=lb.joint_rot[m])
    return replace(
        gt, t=gt.t[k], p=gt.p[k], q=gt.q[k], v=None if gt.v is None else gt.v[k], lower_body=lb,
        activity=None if gt.activity is None else gt.activity[k],
    )


def crop_recording(rec: Recording, t_end: float) -> Recording:
    """``rec`` with every stream and the truth cut to samples at times <= ``t_end`` (s)."""
    out = {}
    for role, s in rec.streams().items():
        k = _keep(s.t, t_end)
        if role in ("imu", "imu2"):
            temp = None if s.temperature is None else s.temperature[k]
            out[role] = replace(s, t=s.t[k], gyro=s.gyro[k], accel=s.accel[k], temperature=temp)
        elif role == "mag":
            out[role] = replace(s, t=s.t[k], field=s.field[k])
        else:
            temp = None if s.temperature is None else s.temperature[k]
            out[role] = replace(s, t=s.t[k], pressure=s.pressure[k], temperature=temp)
    return replace(rec, **out, ground_truth=_crop_truth(rec.ground_truth, t_end))


def subject_of(name: str) -> str:
    """The simulated person of a benchmark recording name (``subj007_seed100700_office`` -> ``subj007``)."""
    return name.split("_")[0]


def split_sequences(root: str | Path, count: int = 0, duration: float = 0.0, per_subject: int = 0) -> list[Sequence]:
    """The recordings of ``<root>/test_list.txt``: at most ``per_subject`` per person (0 = all, in
    list order), then the first ``count`` (0 = all), cropped to ``duration`` s."""
    listing = Path(root) / "test_list.txt"
    if not listing.exists():
        raise InputError(f"{listing}: no test split list (expected a benchmark folder from 'mario-fg simulate --benchmark')")
    entries = [line.strip() for line in listing.read_text().splitlines() if line.strip()]
    if per_subject:
        seen: dict[str, int] = {}
        kept = []
        for e in entries:
            who = subject_of(Path(e).name)
            seen[who] = seen.get(who, 0) + 1
            if seen[who] <= per_subject:
                kept.append(e)
        entries = kept
    if count:
        entries = entries[:count]
    seqs = [Sequence(Path(e).name, str(Path(root) / f"{e}.h5"), duration) for e in entries]
    for s in seqs:
        if not Path(s.path).exists():
            raise InputError(f"{listing}: lists {s.name} but {s.path} does not exist")
    return seqs
