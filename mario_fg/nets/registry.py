"""Shipped weights (``mario_fg/weights/``) and checkpoint loading by name or path.

A shipped model is ``<name>.pt`` (a checkpoint of :mod:`mario_fg.train.loop` stripped to config,
weights and history) listed in ``weights/index.json`` with its training command, seed, data and
validation figures. Names are ``<arch>-<sensors>``, e.g. ``tlio-base``, ``airio-all``, ``posenet``.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from mario_fg.nets.models import ModelConfig, build_model

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
BASE_MODEL = "{backbone}-base-ft"
"""The IMU-only Base network of a backbone: ``<arch>-base`` (stage 1) continued with the fused models'
second stage, so that Base and every fused set have the same training budget (docs/networks.md)."""


def base_model(backbone: str) -> str:
    """Name of the shipped IMU-only Base network of ``backbone`` (:data:`BASE_MODEL`)."""
    return BASE_MODEL.format(backbone=backbone)


def shipped_index() -> dict[str, dict]:
    """Name -> record (file, arch, sensors, params, command, seed, data, validation) of shipped models."""
    f = WEIGHTS_DIR / "index.json"
    return json.loads(f.read_text())["models"] if f.exists() else {}


def list_models() -> list[str]:
    """Names of the shipped models."""
    return sorted(shipped_index())


def load_checkpoint(ref: str) -> dict:
    """Checkpoint dict of a shipped model name or a ``.pt`` path."""
    index = shipped_index()
    path = WEIGHTS_DIR / index[ref]["file"] if ref in index else Path(ref).expanduser()
    if not path.exists():
        known = ", ".join(sorted(index)) or "none shipped"
        raise FileNotFoundError(f"no model {ref!r} (shipped: {known})")
    return torch.load(path, map_location="cpu", weights_only=False)


LEGACY_MODEL_FIELDS = {"fusion": "mid", "pose_hidden": 32, "posenet_arch": "v1"}
"""Model-config values of checkpoints written before the field existed (or its default changed)."""


def model_config(ck: dict) -> ModelConfig:
    """The :class:`ModelConfig` of checkpoint ``ck`` (older checkpoints: :data:`LEGACY_MODEL_FIELDS`)."""
    d = ck["config"]["model"]
    return ModelConfig(**({**LEGACY_MODEL_FIELDS, **d} if "posenet_arch" not in d else d))


def load_model(ref: str) -> torch.nn.Module:
    """Network (eval mode, CPU) from a shipped name (see :func:`list_models`) or a checkpoint path."""
    ck = load_checkpoint(ref)
    model = build_model(model_config(ck))
    model.load_state_dict(ck["model"])
    return model.eval()
