"""Learned models (torch): PoseNet, TLIO, AirIO, RoNIN-LSTM, EqNIO and the multi-sensor fusion module.

``load_model(name)`` loads a shipped network (``list_models()``); ``build_model(ModelConfig)``
makes a fresh one. Input conventions: :mod:`mario_fg.nets.features`; docs/networks.md.
The torch-dependent names are imported on first use, so that ``mario_fg.nets.config``
(names, sensor sets, ``ModelConfig``) loads without torch.
"""

from __future__ import annotations

import importlib

from mario_fg.nets.config import ARCHS, FUSIONS, SENSOR_SETS, ModelConfig

_LAZY = {"build_model": "mario_fg.nets.models", "list_models": "mario_fg.nets.registry",
         "load_checkpoint": "mario_fg.nets.registry", "load_model": "mario_fg.nets.registry"}

__all__ = ["ARCHS", "FUSIONS", "SENSOR_SETS", "ModelConfig", "build_model", "list_models", "load_checkpoint", "load_model"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mario_fg.nets' has no attribute {name!r}")
