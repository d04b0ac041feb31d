"""scripts/train_shipped.py: where a fused model's start and frozen PoseNet come from; content controls are recorded, not shipped."""

import importlib.util
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("train_shipped", REPO / "scripts" / "train_shipped.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_fresh_run_folder_starts_from_the_shipped_weights(tmp_path):
    mod = _module()
    assert mod.trained(tmp_path, "airio-base", "airio-base") == "airio-base"
    assert mod.SHIPPED_POSENET in mod.PLAN and mod.PLAN[mod.SHIPPED_POSENET].arch == "posenet"
    (tmp_path / "airio-base").mkdir()
    (tmp_path / "airio-base" / "best.pt").write_bytes(b"")
    assert mod.trained(tmp_path, "airio-base", "airio-base") == str(tmp_path / "airio-base" / "best.pt")


def test_the_shipped_posenet_is_the_gait_posenet():
    from mario_fg.nets.registry import load_checkpoint, model_config

    assert model_config(load_checkpoint(_module().SHIPPED_POSENET)).posenet_arch == "gait"


def _run(tmp_path, val: float):
    run = tmp_path / "run"
    run.mkdir()
    history = [{"epoch": 0, "err_norm_m": val, "seconds": 1.0}]
    torch.save({"config": {}, "model": {"w": torch.zeros(3)}, "epoch": 0}, run / "best.pt")
    torch.save({"history": history}, run / "last.pt")
    return run


def test_a_control_is_recorded_not_shipped(tmp_path, monkeypatch):
    from mario_fg.nets.config import ModelConfig
    from mario_fg.train.config import TrainConfig

    mod = _module()
    monkeypatch.setattr(mod, "WEIGHTS", tmp_path / "weights")
    cfg = TrainConfig(model=ModelConfig(arch="tlio", sensors="all"), data=mod.DATA)
    control = mod.run_record("tlio-all-decoupled", _run(tmp_path, 0.1), cfg, "cmd", shipped=False)
    assert "file" not in control and not (tmp_path / "weights").exists()
    assert control["params"] == 3 and control["validation"] == {"err_norm_m": 0.1}
    assert mod.run_record("tlio-all", tmp_path / "run", cfg, "cmd")["file"] == "tlio-all.pt"
    assert (tmp_path / "weights" / "tlio-all.pt").exists()


def test_the_control_report_sets_each_control_against_its_reference_and_base(tmp_path, monkeypatch):
    from mario_fg.nets.registry import base_model, shipped_index

    mod = _module()
    monkeypatch.setattr(mod, "CONTROLS", tmp_path / "training_controls.json")
    base = shipped_index()[base_model("tlio")]["validation"]["err_norm_m"]
    aligned = shipped_index()["tlio-all"]["validation"]["err_norm_m"]
    record = {"arch": "tlio", "command": "cmd", "epochs_trained": 9, "best_epoch": 7, "validation": {"err_norm_m": base * 0.9}}
    mod.write_controls({"models": {"tlio-all-decoupled": record, "tlio-base-ft-nostop": record}})
    rows = (tmp_path / "training_controls.md").read_text().splitlines()[-2:]
    assert rows[0].startswith("| tlio-all-decoupled | tlio-all | 9 (7) |") and rows[1].startswith("| tlio-base-ft-nostop | tlio-base-ft | 9 (7) |")
    assert rows[0].endswith(f"| -10.0 % | {100 * (aligned / base - 1):+.1f} % |") and rows[1].endswith("| -10.0 % | +0.0 % |")


def test_controls_are_not_shipped_and_change_one_thing():
    mod = _module()
    for name, plan in mod.PLAN.items():
        assert plan.control == name.endswith(("-decoupled", "-nostop"))
        if name.endswith("-nostop"):
            assert plan.patience == 0 and mod.PLAN[name.removesuffix("-nostop")] == plan._replace(patience=None)
        if name.endswith("-decoupled"):
            assert mod.PLAN[name.removesuffix("-decoupled")] == plan._replace(decoupled=False)


def test_every_shipped_pose_network_holds_the_fused_posenet():
    from mario_fg.nets.registry import list_models, load_checkpoint, shipped_index

    mod = _module()
    posenet = load_checkpoint(mod.FUSED_POSENET)["model"]
    pose_models = [m for m in list_models() if "pose" in mod.SENSOR_SETS.get(shipped_index()[m]["sensors"], ()) and shipped_index()[m]["arch"] != "posenet"]
    assert len(pose_models) >= 8
    for name in pose_models:
        inner = {k.split("posenet.", 1)[1]: v for k, v in load_checkpoint(name)["model"].items() if "posenet." in k}
        assert inner.keys() == posenet.keys() and all(torch.equal(inner[k], posenet[k]) for k in posenet), name
