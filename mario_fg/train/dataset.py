"""Window datasets over cached per-recording streams.

Streams are computed once per (recording, orientation source) and cached as memory-mapped ``.npy`` under the
cache folder (``DataConfig.cache_dir``, default ``~/.cache/mario-fg``), keyed by the recording
file's path, size and modification time. The simulated benchmark is generated there too.
Augmentation is drawn from ``numpy.random.default_rng([seed, epoch, index])``, so a window's
content depends only on (seed, epoch, index): identical for any worker layout and on resume.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from mario_fg.data.h5format import load_recording
from mario_fg.nets.features import BIAS_GAIN, IMU_ATT_STEP, TILT_GAIN, TILT_TAU_S, Streams, recording_streams, window
from mario_fg.nets.models import SENSOR_SETS
from mario_fg.orient import OrientConfig
from mario_fg.train.config import DataConfig

STREAMS_VERSION = 2
PROTOCOL_ROOT = "protocol"
"""``DataConfig.root`` value naming the benchmark protocol."""


def benchmark_root(cfg: DataConfig, progress: bool = True) -> Path:
    """The recordings folder: ``cfg.root`` (``protocol``: the benchmark protocol, ``mario_fg.sim.benchmark.PROTOCOL``),
    or the simulated benchmark described by ``cfg.sim_*`` (generated into the cache on first use)."""
    from mario_fg.sim.benchmark import BenchmarkSpec, ensure_benchmark, protocol_root, spec_key

    if cfg.root == PROTOCOL_ROOT:
        return protocol_root(cfg.resolved_cache(), progress)
    if cfg.root:
        return Path(cfg.root).expanduser()
    spec = BenchmarkSpec(subjects=cfg.sim_subjects, recordings_per_subject=cfg.sim_recordings_per_subject, duration=cfg.sim_duration, seed=cfg.sim_seed)
    return ensure_benchmark(cfg.resolved_cache() / f"sim-benchmark-{spec_key(spec)}", spec, progress)


def split_files(root: Path, split: str) -> list[Path]:
    """Recording files listed in ``<root>/<split>_list.txt``."""
    lines = (root / f"{split}_list.txt").read_text().split()
    return [root / (x if x.endswith(".h5") else x + ".h5") for x in lines]


FLOAT32_FIELDS = frozenset({"gyro", "accel", "gyro2", "accel2", "baro_vz", "mag_heading", "R", "R_gt", "joint_pos", "joint_rot"})
"""Stream fields cached as float32 (inputs and rotations); positions and velocities stay float64."""


def cached_streams(path: Path, orientation: str, cache_dir: Path) -> Streams:
    """Streams of the recording at ``path`` with attitudes from ``orientation``, cached on disk and memory-mapped.

    One folder per (recording, attitude source) with a ``.npy`` file per field (read with
    ``mmap_mode="r"``, so many training processes share the pages). The cache key covers the file,
    the attitude source, the stream layout version and the estimator's settings (``orient``:
    :class:`OrientConfig`; ``imu``: the complementary filter's gains), so a changed default recomputes.
    """
    st = path.stat()
    estimator = {"orient": repr(OrientConfig()), "imu": repr((TILT_GAIN, BIAS_GAIN, TILT_TAU_S, IMU_ATT_STEP))}.get(orientation, "")
    ident = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|{orientation}|{STREAMS_VERSION}|{estimator}"
    key = hashlib.sha1(ident.encode()).hexdigest()[:16]
    d = cache_dir / "streams" / f"{path.stem}-{orientation}-{key}"
    fields = list(Streams.__dataclass_fields__)
    if not (d / "done").exists():
        s = recording_streams(load_recording(path), orientation)
        tmp = d.with_name(d.name + f".tmp{os.getpid()}")
        tmp.mkdir(parents=True, exist_ok=True)
        for k, v in s.to_arrays().items():
            np.save(tmp / f"{k}.npy", v.astype(np.float32) if k in FLOAT32_FIELDS else v)
        (tmp / "done").write_text("")
        try:
            tmp.rename(d)
        except OSError:  # another process finished first
            shutil.rmtree(tmp, ignore_errors=True)
    return Streams(**{k: np.load(d / f"{k}.npy", mmap_mode="r") for k in fields})


def window_starts(n: int, arch: str, length: int, stride: int) -> np.ndarray:
    """Valid window starts in a recording of ``n`` samples (tlio/eqnio need one sample before)."""
    first = 1 if arch in ("tlio", "eqnio") else 0
    return np.arange(first, n - length + 1, stride)


def _to_tensor(x: np.ndarray | dict) -> torch.Tensor | dict:
    if isinstance(x, dict):
        return {k: torch.from_numpy(v) for k, v in x.items()}
    return torch.from_numpy(x)


class WindowDataset(Dataset):
    """Windows of several recordings for one model and sensor set.

    Items: (inputs {stream: (C, L) tensor}, target). ``augment`` on: TLIO-style augmentation
    (training only); call :meth:`set_epoch` each epoch. ``decoupled`` (a control, not a model to
    use): every input stream but the primary IMU comes from the window half the dataset away (another
    recording), so a fused model keeps its inputs' statistics and its capacity but loses their content.
    """

    def __init__(
        self, streams: list[Streams], arch: str, sensors: str, length: int, stride: int,
        remove_gravity: bool = True, augment=None, seed: int = 0, decoupled: bool = False,
    ) -> None:
        self.streams = streams
        self.arch = arch
        self.keys = ("pose",) if arch == "posenet" else SENSOR_SETS[sensors]
        self.length = length
        self.remove_gravity = remove_gravity
        self.augment = augment
        self.seed = seed
        self.epoch = 0
        self.decoupled = decoupled
        self.index = np.array(
            [(r, s) for r, st in enumerate(streams) for s in window_starts(len(st), arch, length, stride)], dtype=np.int64
        ).reshape(-1, 2)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.index)

    def _window(self, i: int):
        r, s = self.index[i]
        rng = np.random.default_rng([self.seed, self.epoch, int(i)]) if self.augment is not None else None
        return window(self.streams[r], self.arch, int(s), self.length, self.remove_gravity, rng, self.augment)

    def __getitem__(self, i: int):
        x, y = self._window(i)
        if self.decoupled:
            other, _ = self._window((i + len(self) // 2) % len(self))
            x = {k: x[k] if k == "imu" else other[k] for k in self.keys}
        return {k: torch.from_numpy(x[k]) for k in self.keys}, _to_tensor(y)


def load_split(cfg: DataConfig, split: str, orientation: str, progress: bool = True) -> list[Streams]:
    """Streams of every recording of ``split`` (at most ``cfg.max_recordings`` when set)."""
    root = benchmark_root(cfg, progress)
    files = split_files(root, split)
    if cfg.max_recordings:
        files = files[: cfg.max_recordings]
    return [cached_streams(f, orientation, cfg.resolved_cache()) for f in files]
