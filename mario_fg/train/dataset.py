"""Window datasets over cached per-recording streams.

Streams are computed once per (recording, orientation source) and cached as ``.npz`` under the
cache folder (``DataConfig.cache_dir``, default ``~/.cache/mario-fg``), keyed by the recording
file's path, size and modification time. The simulated benchmark is generated there too.
Augmentation is drawn from ``numpy.random.default_rng([seed, epoch, index])``, so a window's
content depends only on (seed, epoch, index): identical for any worker layout and on resume.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from mario_fg.data.h5format import load_recording
from mario_fg.nets.features import Streams, recording_streams, window
from mario_fg.nets.models import SENSOR_SETS
from mario_fg.orient import OrientConfig
from mario_fg.train.config import DataConfig

STREAMS_VERSION = 1


def benchmark_root(cfg: DataConfig, progress: bool = True) -> Path:
    """The recordings folder: ``cfg.root``, or the simulated benchmark (generated on first use)."""
    if cfg.root:
        return Path(cfg.root).expanduser()
    from mario_fg.sim.benchmark import BenchmarkSpec, generate_benchmark

    spec = BenchmarkSpec(subjects=cfg.sim_subjects, recordings_per_subject=cfg.sim_recordings_per_subject, duration=cfg.sim_duration, seed=cfg.sim_seed)
    key = hashlib.sha1(json.dumps(asdict(spec), sort_keys=True).encode()).hexdigest()[:10]
    root = cfg.resolved_cache() / f"sim-benchmark-{key}"
    if not (root / "manifest.json").exists():
        generate_benchmark(root, spec, progress=progress)
    return root


def split_files(root: Path, split: str) -> list[Path]:
    """Recording files listed in ``<root>/<split>_list.txt``."""
    lines = (root / f"{split}_list.txt").read_text().split()
    return [root / (x if x.endswith(".h5") else x + ".h5") for x in lines]


def cached_streams(path: Path, orientation: str, cache_dir: Path) -> Streams:
    """Streams of the recording at ``path`` with attitudes from ``orientation``, cached on disk.

    The cache key covers the file, the attitude source, the stream layout version and, for
    ``orient``, the orientation estimator's settings (a changed default recomputes).
    """
    st = path.stat()
    estimator = repr(OrientConfig()) if orientation == "orient" else ""
    ident = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|{orientation}|{STREAMS_VERSION}|{estimator}"
    key = hashlib.sha1(ident.encode()).hexdigest()[:16]
    f = cache_dir / "streams" / f"{path.stem}-{orientation}-{key}.npz"
    if f.exists():
        with np.load(f) as z:
            return Streams(**{k: z[k] for k in z.files})
    s = recording_streams(load_recording(path), orientation)
    f.parent.mkdir(parents=True, exist_ok=True)
    tmp = f.with_suffix(".tmp.npz")
    np.savez(tmp, **s.to_arrays())
    tmp.replace(f)
    return s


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
    (training only); call :meth:`set_epoch` each epoch.
    """

    def __init__(
        self, streams: list[Streams], arch: str, sensors: str, length: int, stride: int,
        remove_gravity: bool = True, augment=None, seed: int = 0,
    ) -> None:
        self.streams = streams
        self.arch = arch
        self.keys = ("pose",) if arch == "posenet" else SENSOR_SETS[sensors]
        self.length = length
        self.remove_gravity = remove_gravity
        self.augment = augment
        self.seed = seed
        self.epoch = 0
        self.index = np.array(
            [(r, s) for r, st in enumerate(streams) for s in window_starts(len(st), arch, length, stride)], dtype=np.int64
        ).reshape(-1, 2)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int):
        r, s = self.index[i]
        rng = np.random.default_rng([self.seed, self.epoch, int(i)]) if self.augment is not None else None
        x, y = window(self.streams[r], self.arch, int(s), self.length, self.remove_gravity, rng, self.augment)
        return {k: torch.from_numpy(x[k]) for k in self.keys}, _to_tensor(y)


def load_split(cfg: DataConfig, split: str, orientation: str, progress: bool = True) -> list[Streams]:
    """Streams of every recording of ``split`` (at most ``cfg.max_recordings`` when set)."""
    root = benchmark_root(cfg, progress)
    files = split_files(root, split)
    if cfg.max_recordings:
        files = files[: cfg.max_recordings]
    return [cached_streams(f, orientation, cfg.resolved_cache()) for f in files]
