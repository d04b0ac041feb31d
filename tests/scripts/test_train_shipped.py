"""scripts/train_shipped.py: where a fused model's start and frozen PoseNet come from."""

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("train_shipped", REPO / "scripts" / "train_shipped.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_fresh_run_folder_starts_from_the_shipped_weights(tmp_path):
    mod = _module()
    assert mod.trained(tmp_path, "airio-base", "airio-base") == "airio-base"
    assert mod.trained(tmp_path, mod.SHIPPED_POSENET, mod.SHIPPED_POSENET) == mod.SHIPPED_POSENET
    assert mod.SHIPPED_POSENET in mod.PLAN and mod.PLAN[mod.SHIPPED_POSENET].arch == "posenet"
    (tmp_path / "airio-base").mkdir()
    (tmp_path / "airio-base" / "best.pt").write_bytes(b"")
    assert mod.trained(tmp_path, "airio-base", "airio-base") == str(tmp_path / "airio-base" / "best.pt")


def test_the_shipped_posenet_is_the_gait_posenet():
    from mario_fg.nets.registry import load_checkpoint, model_config

    assert model_config(load_checkpoint(_module().SHIPPED_POSENET)).posenet_arch == "gait"
