"""Trajectories (timestamped poses of B in W) and their files: TUM and CSV with a header.

TUM: one pose per line, ``timestamp tx ty tz qx qy qz qw`` (seconds, metres; the format
evo reads), ``#`` comment lines allowed. CSV: header ``t,px,py,pz,qw,qx,qy,qz`` and
optionally ``vx,vy,vz`` (velocity in W, m/s).
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mario_fg.atomic import atomic_path
from mario_fg.data.files import require_input
from mario_fg.errors import InputError

CSV_POSE_COLUMNS = ("t", "px", "py", "pz", "qw", "qx", "qy", "qz")
CSV_VELOCITY_COLUMNS = ("vx", "vy", "vz")


@dataclass
class Trajectory:
    """Poses of the body in the world: ``t`` (N,) s, ``p`` (N,3) m, ``q`` (N,4) wxyz q_W_B, ``v`` (N,3) m/s."""

    t: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    def check(self, source: str) -> None:
        """Raise :class:`InputError` naming ``source`` unless shapes, times and quaternions are sane."""
        n = len(self.t)
        if n == 0:
            raise InputError(f"{source}: trajectory is empty")
        if self.p.shape != (n, 3) or self.q.shape != (n, 4):
            raise InputError(f"{source}: positions {self.p.shape} / quaternions {self.q.shape} do not match {n} timestamps")
        if self.v is not None and self.v.shape != (n, 3):
            raise InputError(f"{source}: velocities {self.v.shape} do not match {n} timestamps")
        for name, x in (("timestamps", self.t), ("positions", self.p), ("quaternions", self.q)):
            if not np.all(np.isfinite(x)):
                row = int(np.flatnonzero(~np.isfinite(x.reshape(n, -1)).all(axis=1))[0])
                raise InputError(f"{source}: {name} contain NaN or Inf (first at pose {row})")
        steps = np.diff(self.t)
        if np.any(steps <= 0):
            row = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InputError(f"{source}: timestamps not strictly increasing at pose {row}")
        qn = np.linalg.norm(self.q, axis=1)
        if np.any(np.abs(qn - 1.0) > 1e-3):
            row = int(np.flatnonzero(np.abs(qn - 1.0) > 1e-3)[0])
            raise InputError(f"{source}: quaternion at pose {row} is not unit length (norm {qn[row]:.4g})")


def _parse_rows(path: Path, text: str, delimiter: str | None) -> np.ndarray:
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = s.split(delimiter) if delimiter else s.split()
        try:
            rows.append([float(x) for x in fields])
        except ValueError:
            raise InputError(f"{path}: line {lineno}: not a number in {s[:60]!r}") from None
        if len(rows[-1]) != len(rows[0]):
            raise InputError(f"{path}: line {lineno}: {len(rows[-1])} columns, expected {len(rows[0])}")
    if not rows:
        return np.empty((0, 0))
    return np.array(rows, dtype=np.float64)


def _read_text(path: str | os.PathLike) -> tuple[Path, str]:
    """The text of ``path`` (UTF-8; a leading byte-order mark is dropped)."""
    p = require_input(path)
    try:
        return p, p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: unreadable ({exc.__class__.__name__})") from None


def read_tum(path: str | os.PathLike) -> Trajectory:
    """Read a TUM trajectory; raise :class:`InputError` on malformed content."""
    p, text = _read_text(path)
    a = _parse_rows(p, text, None)
    if a.shape[0] == 0:
        raise InputError(f"{p}: no poses in TUM file")
    if a.shape[1] != 8:
        raise InputError(f"{p}: TUM lines need 8 columns (timestamp tx ty tz qx qy qz qw), found {a.shape[1]}")
    traj = Trajectory(t=a[:, 0], p=a[:, 1:4], q=a[:, [7, 4, 5, 6]])
    traj.check(str(p))
    return traj


def write_tum(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write ``traj`` as TUM (atomically)."""
    traj.check(str(path))
    a = np.column_stack([traj.t, traj.p, traj.q[:, [1, 2, 3, 0]]])
    buf = io.StringIO()
    buf.write("# timestamp tx ty tz qx qy qz qw\n")
    np.savetxt(buf, a, fmt="%.9f")
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")


def read_csv(path: str | os.PathLike) -> Trajectory:
    """Read a trajectory CSV with the header ``t,px,py,pz,qw,qx,qy,qz[,vx,vy,vz]`` (any column order)."""
    p, text = _read_text(path)
    lines = text.splitlines()
    if not lines:
        raise InputError(f"{p}: empty CSV")
    header = [h.strip() for h in next(csv.reader([lines[0]]))]
    missing = [c for c in CSV_POSE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{p}: CSV header lacks columns {','.join(missing)} (need {','.join(CSV_POSE_COLUMNS)})")
    a = _parse_rows(p, "\n".join(lines[1:]), ",")
    if a.shape[0] == 0:
        raise InputError(f"{p}: no poses in CSV")
    if a.shape[1] != len(header):
        raise InputError(f"{p}: rows have {a.shape[1]} columns, header has {len(header)}")
    col = {name: i for i, name in enumerate(header)}
    v = None
    if all(c in col for c in CSV_VELOCITY_COLUMNS):
        v = a[:, [col[c] for c in CSV_VELOCITY_COLUMNS]]
    traj = Trajectory(
        t=a[:, col["t"]],
        p=a[:, [col["px"], col["py"], col["pz"]]],
        q=a[:, [col["qw"], col["qx"], col["qy"], col["qz"]]],
        v=v,
    )
    traj.check(str(p))
    return traj


def write_csv(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write ``traj`` as CSV with a header (atomically); velocity columns when present."""
    traj.check(str(path))
    cols = list(CSV_POSE_COLUMNS)
    parts = [traj.t[:, None], traj.p, traj.q]
    if traj.v is not None:
        cols += CSV_VELOCITY_COLUMNS
        parts.append(traj.v)
    buf = io.StringIO()
    np.savetxt(buf, np.hstack(parts), fmt="%.9f", delimiter=",", header=",".join(cols), comments="")
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")


def read_trajectory(path: str | os.PathLike) -> Trajectory:
    """Read a trajectory by file type: ``.csv`` as CSV, anything else as TUM."""
    return read_csv(path) if Path(path).suffix.lower() == ".csv" else read_tum(path)


def write_trajectory(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write a trajectory by file type: ``.csv`` as CSV, anything else as TUM."""
    if Path(path).suffix.lower() == ".csv":
        write_csv(path, traj)
    else:
        write_tum(path, traj)


def ground_truth_trajectory(gt) -> Trajectory:
    """The device trajectory of a :class:`~mario_fg.data.recording.GroundTruth`."""
    return Trajectory(t=gt.t, p=gt.p, q=gt.q, v=gt.v)
