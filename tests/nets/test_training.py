"""Training: a tiny model overfits a tiny batch, bit-exact resume, DDP (gloo, 2 processes), CLI."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch.utils.data._utils.collate import default_collate

from mario_fg.cli import main
from mario_fg.nets.features import Augment
from mario_fg.nets.models import ModelConfig, build_model
from mario_fg.train.config import DataConfig, TrainConfig
from mario_fg.train.dataset import WindowDataset
from mario_fg.train.loop import compute_loss, epoch_batches, run_training

SMALL = {"width": 8, "enc_width": 8, "fused_width": 16, "pose_hidden": 16}


@pytest.mark.parametrize("arch", ["tlio", "posenet"])
def test_tiny_model_overfits_tiny_batch(tiny_streams, arch: str) -> None:
    torch.manual_seed(0)
    ds = WindowDataset(tiny_streams, arch, "base", 200 if arch == "tlio" else 40, 400)
    x, y = default_collate([ds[i] for i in range(8)])
    model = build_model(ModelConfig(arch=arch, **SMALL))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(100):
        opt.zero_grad()
        loss = compute_loss(arch, model(x), y, epoch=0, nll_from_epoch=1)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.1 * losses[0]


def _cfg(out, epochs: int, sensors: str = "base") -> TrainConfig:
    data = DataConfig(window=200, stride=100, augment=Augment())
    return TrainConfig(model=ModelConfig(arch="tlio", sensors=sensors, **SMALL), data=data, out=str(out), epochs=epochs,
                       batch_size=8, max_train_windows=32, seed=4, device="cpu", progress=False, nll_from_epoch=1)


def test_resume_is_bit_exact(tiny_streams, tmp_path) -> None:
    run_training(_cfg(tmp_path / "a", 3), tiny_streams, tiny_streams)
    run_training(_cfg(tmp_path / "b", 1), tiny_streams, tiny_streams)
    run_training(_cfg(tmp_path / "b", 3), tiny_streams, tiny_streams)
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=False)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=False)
    assert b["epoch"] == 3 and len(b["history"]) == 3
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert [h["train_loss"] for h in a["history"]] == [h["train_loss"] for h in b["history"]]


def _grads(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {n: p.grad.detach().clone() for n, p in model.named_parameters() if p.grad is not None}


def _ddp_worker(rank: int, world: int, port: int, x, y, out: str) -> None:
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = build_model(ModelConfig(arch="tlio", sensors="sec-imu", **SMALL)).double()
    net = torch.nn.parallel.DistributedDataParallel(model)
    shard = {k: v[rank::world] for k, v in x.items()}
    compute_loss("tlio", net(shard), y[rank::world], epoch=1, nll_from_epoch=1).backward()
    if rank == 0:
        torch.save(_grads(model), out)
    # both ranks leave together, then skip the interpreter's teardown: gloo's threads destroyed
    # by static destructors at exit aborted a worker ("terminate called without an active
    # exception") in 2 of 27 runs even after a barrier and destroy_process_group
    dist.barrier()
    dist.destroy_process_group()
    os._exit(0)


def test_ddp_gloo_two_processes_match_single_process(tiny_streams, tmp_path) -> None:
    ds = WindowDataset(tiny_streams, "tlio", "sec-imu", 200, 100, augment=Augment(), seed=2)
    batch = epoch_batches(len(ds), 8, seed=2, epoch=0)[0]
    x, y = default_collate([ds[int(i)] for i in batch])
    x, y = {k: v.double() for k, v in x.items()}, y.double()
    torch.manual_seed(0)
    model = build_model(ModelConfig(arch="tlio", sensors="sec-imu", **SMALL)).double()
    compute_loss("tlio", model(x), y, epoch=1, nll_from_epoch=1).backward()
    single = _grads(model)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = str(tmp_path / "ddp.pt")
    # spawn, not fork: forking a process whose torch thread pools are running can deadlock
    mp.start_processes(_ddp_worker, args=(2, port, x, y, out), nprocs=2, join=True, start_method="spawn")
    ddp = torch.load(out)
    assert set(ddp) == set(single)
    for k in single:
        assert torch.allclose(ddp[k], single[k], rtol=1e-9, atol=1e-12), (k, float((ddp[k] - single[k]).abs().max()), float(single[k].abs().max()))


def test_cli_train_and_models(tiny_bench, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    rc = main(["train", "--model", "ronin", "--data", str(tiny_bench), "--cache", str(tmp_path / "cache"), "--epochs", "1",
               "--max-windows", "16", "--batch-size", "8", "--width", "8", "--eval-orientation", "gyro", "--out", str(out), "--no-progress"])
    assert rc == 0
    assert (out / "last.pt").exists() and (out / "best.pt").exists()
    saved = json.loads((out / "config.json").read_text())
    assert saved["data"]["eval_orientation"] == "gyro"
    assert TrainConfig.from_dict(saved).to_dict() == saved
    assert main(["train", "--model", "posenet", "--sensors", "all", "--out", str(out)]) == 2
    capsys.readouterr()
    assert main(["models"]) == 0
    assert capsys.readouterr().out.strip()
    assert os.environ.get("WORLD_SIZE") is None


@pytest.mark.slow
def test_torchrun_two_processes_train_like_one(tiny_bench, tmp_path) -> None:
    """End to end: ``torchrun --nproc_per_node 2 ... train`` ends with the weights of a one-process run
    (float32: summation order differs, Adam amplifies it; measured 5e-6 after 8 steps)."""
    common = ["-m", "mario_fg.cli", "train", "--model", "tlio", "--data", str(tiny_bench), "--cache", str(tmp_path / "cache"),
              "--epochs", "2", "--max-windows", "64", "--batch-size", "16", "--width", "8", "--eval-orientation", "gyro", "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, *common, "--out", str(tmp_path / "one")], check=True, env=env, capture_output=True)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", str(port)]
    subprocess.run([*torchrun, *common, "--out", str(tmp_path / "two")], check=True, env=env, capture_output=True, timeout=300)
    a = torch.load(tmp_path / "one" / "last.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "two" / "last.pt", weights_only=False)["model"]
    for k in a:
        assert torch.allclose(a[k], b[k], rtol=0.0, atol=5e-5), (k, float((a[k] - b[k]).abs().max()))


@pytest.mark.parametrize("frozen_arch", ["gait", "v1"])
def test_a_fused_model_runs_the_architecture_of_its_frozen_posenet(tmp_path, frozen_arch: str) -> None:
    from mario_fg.train.loop import load_frozen_posenet, with_frozen_posenet

    pose_cfg = ModelConfig(arch="posenet", posenet_arch=frozen_arch, pose_hidden=12)
    ck = tmp_path / "posenet.pt"
    torch.save({"config": {"model": pose_cfg.to_dict()}, "model": build_model(pose_cfg).state_dict()}, ck)
    cfg = TrainConfig(model=ModelConfig(arch="tlio", sensors="pose", **SMALL), posenet=str(ck), out=str(tmp_path / "run"))
    adopted = with_frozen_posenet(cfg)
    assert adopted.model.posenet_arch == frozen_arch and adopted.model.pose_hidden == 12
    load_frozen_posenet(build_model(adopted.model), str(ck))
    other = "v1" if frozen_arch == "gait" else "gait"
    with pytest.raises(ValueError, match=f"posenet_arch '{frozen_arch}'"):
        load_frozen_posenet(build_model(ModelConfig(arch="tlio", sensors="pose", **{**SMALL, "posenet_arch": other})), str(ck))
