"""Shipped weights: the index matches the files, every model loads and runs, a few MB in total."""

from __future__ import annotations

import pytest
import torch

from mario_fg.nets import list_models, load_model
from mario_fg.nets.models import SENSOR_SETS, stream_channels
from mario_fg.nets.registry import WEIGHTS_DIR, base_model, shipped_index
from mario_fg.train.config import WINDOWS


def test_index_matches_files_and_size() -> None:
    index = shipped_index()
    files = sorted(p.name for p in WEIGHTS_DIR.glob("*.pt"))
    assert files == sorted(r["file"] for r in index.values())
    # 34 models (6 sensor sets x 4 backbones, 4 equal-budget Base controls "-base-ft", 3 PoseNets,
    # 3 fusion/gravity ablations), ~0.5 MB each; every model with the pose stream carries its frozen
    # gait PoseNet (~0.6 MB), which the protocol-trained AirIO / RoNIN / EqNIO ones brought to 17.7 MB
    assert len(files) <= 34
    assert all((WEIGHTS_DIR / f).stat().st_size < 2e6 for f in files)
    assert sum((WEIGHTS_DIR / f).stat().st_size for f in files) < 20e6
    for rec in index.values():
        assert {"command", "seed", "data", "validation"} <= set(rec)


@pytest.mark.parametrize("name", list_models())
def test_shipped_model_loads_and_runs(name: str) -> None:
    model = load_model(name)
    arch = shipped_index()[name]["arch"]
    ch = stream_channels(arch)
    keys = ("pose",) if arch == "posenet" else SENSOR_SETS[shipped_index()[name]["sensors"]]
    with torch.no_grad():
        out = model({k: torch.zeros(1, ch[k], WINDOWS[arch][0]) for k in keys})
    assert all(torch.isfinite(v).all() for v in out.values())


def test_unknown_model_is_reported() -> None:
    with pytest.raises(FileNotFoundError, match="no model"):
        load_model("no-such-model")


@pytest.mark.parametrize("arch", ["tlio", "airio", "ronin", "eqnio"])
def test_base_network_has_the_fused_sets_budget(arch: str) -> None:
    """The pipeline's Base (``base_model``) is IMU-only and trained like every fused set of its backbone:
    started from the same stage-1 checkpoint with the same epoch, window and patience budget."""
    index = shipped_index()
    base = index[base_model(arch)]
    assert base["arch"] == arch and base["sensors"] == "base"
    fused = [index[f"{arch}-{s}"] for s in ("pose", "sec-imu", "baro", "mag", "all")]
    for r in fused:
        assert r["init_from"] == base["init_from"] == f"{arch}-base"
        assert (r["max_epochs"], r["max_train_windows"], r["patience"]) == (base["max_epochs"], base["max_train_windows"], base["patience"])
