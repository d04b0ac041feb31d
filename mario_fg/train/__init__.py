"""Training of the networks: window datasets with on-disk cache, configs, loop with resume and DDP.

``run_training`` (torch) is imported on first use; the configs load without torch.
"""

from __future__ import annotations

from mario_fg.train.config import DataConfig, TrainConfig

__all__ = ["DataConfig", "TrainConfig", "run_training"]


def __getattr__(name: str):
    if name == "run_training":
        from mario_fg.train.loop import run_training

        return run_training
    raise AttributeError(f"module 'mario_fg.train' has no attribute {name!r}")
