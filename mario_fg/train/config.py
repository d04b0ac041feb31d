"""Dataclass configurations of the data pipeline and of training (saved in every checkpoint)."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mario_fg.nets.config import ModelConfig
from mario_fg.nets.features import Augment

CACHE_ENV_VAR = "MARIO_FG_CACHE"

WINDOWS: dict[str, tuple[int, int]] = {"tlio": (200, 20), "eqnio": (200, 20), "ronin": (200, 20), "airio": (1000, 100), "posenet": (400, 100)}
"""Default (window length, stride) in 200 Hz samples per model. docs/networks.md: 200 samples for
TLIO / EqNIO / RoNIN (the paper strides 10-100; 20 here), 1000 / 100 for AirIO, 400 / 100 (2 s: the
50-sample warm-up and a stride of context) for the gait PoseNet."""


def default_cache_dir() -> Path:
    """``$MARIO_FG_CACHE`` or ``~/.cache/mario-fg`` (never inside the repository)."""
    env = os.environ.get(CACHE_ENV_VAR)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "mario-fg"


@dataclass
class DataConfig:
    """Where recordings come from and how windows are cut.

    ``root``: a folder with ``train_list.txt`` / ``val_list.txt`` / ``test_list.txt`` of
    recordings (``<entry>.h5``), e.g. ``mario-fg simulate --benchmark``; if empty, the simulated
    benchmark described by ``sim_*`` is generated into the cache. ``train_orientation`` /
    ``eval_orientation``: attitude source for training and for validation / test inputs
    (``gt``, ``orient``, ``gyro``; see :mod:`mario_fg.nets.features`).
    """

    root: str = ""
    cache_dir: str = ""
    sim_subjects: int = 10
    sim_recordings_per_subject: int = 1
    sim_duration: float = 120.0
    sim_seed: int = 0
    window: int = 0
    stride: int = 0
    train_orientation: str = "gt"
    eval_orientation: str = "orient"
    remove_gravity: bool = True
    augment: Augment = field(default_factory=Augment)
    max_recordings: int = 0
    val_stride: int = 0
    """Stride of the validation windows (0: ``stride``); also that of the fixed training subset the
    per-epoch training metric is computed on."""
    decoupled: bool = False
    """The content control of a fused set (``WindowDataset(decoupled=True)``, training and validation):
    its extra input streams come from other windows, so any gain it keeps over Base is capacity, not sensor content."""

    def resolved_cache(self) -> Path:
        return Path(self.cache_dir).expanduser() if self.cache_dir else default_cache_dir()

    def window_stride(self, arch: str) -> tuple[int, int]:
        w, s = WINDOWS[arch]
        return self.window or w, self.stride or s


SHIPPED_DATA = DataConfig(root="protocol", train_orientation="gt", eval_orientation="imu", augment=Augment(yaw_range=0.0))
"""The data of the shipped networks (``scripts/train_shipped.py``): the benchmark protocol
(``mario_fg.sim.benchmark.PROTOCOL``: 30 / 6 / 10 subjects x 2 x 300 s); training inputs on the true
attitude (as the paper), validation inputs on the primary-IMU-only attitude (``imu``: gyro +
accelerometer complementary filter), so that no sensor set's validation sees ground truth or another
sensor's attitude. Yaw augmentation off: inputs stay in the device's heading frame (x = forward); with
TLIO's full +-pi yaw augmentation TLIO-base did not learn in this budget (validation error 0.90 m
against a mean displacement of 0.93 m after 2 epochs)."""


@dataclass
class TrainConfig:
    """One training run. ``nll_from_epoch``: epochs of MSE warm-up before the Gaussian NLL
    (TLIO / EqNIO / RoNIN); ``posenet``: frozen PoseNet checkpoint (path or shipped name) for
    sensor sets with pose; ``device``: ``auto`` = CUDA when available, else CPU."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    out: str = "runs/default"
    epochs: int = 10
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    nll_from_epoch: int = 1
    loss: str = "mse-then-nll"
    """TLIO / EqNIO / RoNIN loss: ``mse-then-nll`` or ``mse+sigma`` (``nets.losses.mse_sigma_loss``: one loss throughout)."""
    seed: int = 0
    device: str = "auto"
    posenet: str = ""
    threads: int = 1
    max_train_windows: int = 0
    progress: bool = True
    patience: int = 0
    """Stop when the validation metric has not improved for this many epochs (0: run all ``epochs``)."""
    init_from: str = ""
    """Checkpoint of the Base model (same arch) to start from (:func:`mario_fg.nets.models.init_from_base`);
    the start is then validated and recorded as epoch 0, so the best checkpoint is never worse than
    Base on the validation windows (with gated fusion the start *is* Base)."""
    train_eval_windows: int = 2000
    """Training windows (fixed, evenly spaced, not augmented) on which the validation metric is also
    computed every epoch, so that train and validation curves compare (0: off)."""

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> TrainConfig:
        data = dict(d["data"])
        data["augment"] = Augment(**data["augment"])
        return TrainConfig(**{**d, "model": ModelConfig(**d["model"]), "data": DataConfig(**data)})

    def val_stride(self) -> int:
        """Stride of the validation windows."""
        return self.data.val_stride or self.data.window_stride(self.model.arch)[1]
