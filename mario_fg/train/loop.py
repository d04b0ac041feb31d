"""Training loop: seeds, progress bars, per-epoch validation, checkpoints and bit-exact resume, DDP.

Checkpoints (``<out>/last.pt`` every epoch, ``<out>/best.pt`` on the best validation metric)
hold the config, model and optimiser state, the epoch and the metric history. The order of
windows in epoch e is a permutation seeded by (seed, e), and augmentation by (seed, e, index),
so resuming from ``last.pt`` reproduces an uninterrupted run bit for bit on CPU.

Data parallel: launched by ``torchrun --nproc_per_node N``, each process takes a strided share
of every global batch of ``batch_size`` windows and DDP averages the gradients, which equals
one process on the whole global batch (gloo on CPU, NCCL on CUDA). Incomplete last batches
are dropped. ``find_unused_parameters`` is on: the log-sigma heads get no gradient during the
MSE warm-up.
"""

from __future__ import annotations

import json
import os
import random
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, Subset
from torch.utils.data._utils.collate import default_collate
from tqdm import tqdm

from mario_fg.nets.losses import airio_loss, gait_posenet_loss, mse_sigma_loss, posenet_loss, tlio_loss
from mario_fg.nets.config import SENSOR_SETS
from mario_fg.nets.models import build_model, init_from_base, posenet_submodule
from mario_fg.train.config import TrainConfig
from mario_fg.train.dataset import WindowDataset, load_split
from mario_fg.train.metrics import predict, window_metrics

SELECT_METRIC = {"posenet": "mpjpe_mm", "tlio": "err_norm_m", "eqnio": "err_norm_m", "ronin": "err_norm_m_s", "airio": "err_norm_m_s"}


def _best_epoch(history: list[dict], arch: str) -> int:
    """The (1-based) epoch of the best validation metric in ``history``."""
    key = SELECT_METRIC[arch]
    return int(min(history, key=lambda h: h[key])["epoch"])


def resolve_device(name: str) -> torch.device:
    """``auto``: CUDA if available, else CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def compute_loss(arch: str, out: dict[str, torch.Tensor], y, epoch: int, nll_from_epoch: int, loss: str = "mse-then-nll") -> torch.Tensor:
    """The training loss of ``arch`` (see :mod:`mario_fg.nets.losses`); ``loss`` (TLIO / EqNIO / RoNIN):
    ``mse-then-nll`` (MSE for ``nll_from_epoch`` epochs, then NLL) or ``mse+sigma`` (one loss throughout)."""
    if arch == "posenet":
        if "contact" in out:
            return gait_posenet_loss(out, y)[0]
        return posenet_loss(out["pos"], out["rot6d"], y["pos"], y["rot6d"])[0]
    if arch == "airio":
        return airio_loss(out, y)
    if loss == "mse+sigma":
        return mse_sigma_loss(out, y)
    return tlio_loss(out, y, use_nll=epoch >= nll_from_epoch)


def epoch_batches(n: int, batch_size: int, seed: int, epoch: int, limit: int = 0) -> list[np.ndarray]:
    """Global batches of window indices for ``epoch`` (seeded permutation, last partial batch dropped)."""
    perm = np.random.default_rng([seed, epoch, 0x5EED]).permutation(n)
    if limit:
        perm = perm[:limit]
    return [perm[i : i + batch_size] for i in range(0, len(perm) - batch_size + 1, batch_size)]


def _to(y, device: torch.device):
    return {k: v.to(device) for k, v in y.items()} if isinstance(y, dict) else y.to(device)


def with_frozen_posenet(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` with its model's PoseNet architecture and width taken from the frozen PoseNet ``cfg.posenet``
    (sensor sets with pose): a fused model runs the PoseNet it was given, not the default one."""
    if cfg.model.arch == "posenet" or "pose" not in SENSOR_SETS[cfg.model.sensors] or not cfg.posenet:
        return cfg
    from mario_fg.nets.registry import load_checkpoint, model_config

    frozen = model_config(load_checkpoint(cfg.posenet))
    return replace(cfg, model=replace(cfg.model, posenet_arch=frozen.posenet_arch, pose_hidden=frozen.pose_hidden))


def load_frozen_posenet(model: torch.nn.Module, ref: str) -> None:
    """Copy PoseNet weights (a checkpoint path or a shipped model name) into ``model``'s PoseNet, whose
    architecture must be the checkpoint's (:func:`with_frozen_posenet`)."""
    sub = posenet_submodule(model)
    if sub is None:
        return
    if not ref:
        raise ValueError("sensor sets with pose need a trained PoseNet (--posenet PATH or shipped name)")
    from mario_fg.nets.registry import load_checkpoint, model_config

    ck = load_checkpoint(ref)
    frozen_arch = model_config(ck).posenet_arch
    if frozen_arch != sub.arch:
        raise ValueError(f"PoseNet {ref!r} is posenet_arch {frozen_arch!r}; the model was built for {sub.arch!r}")
    sub.load_state_dict(ck["model"])


def train_step(model, optim, arch: str, x: dict, y, epoch: int, nll_from_epoch: int, loss_kind: str = "mse-then-nll") -> float:
    """One optimiser step; returns the loss."""
    optim.zero_grad(set_to_none=True)
    loss = compute_loss(arch, model(x), y, epoch, nll_from_epoch, loss_kind)
    loss.backward()
    torch.nn.utils.clip_grad_norm_([p for p in model.parameters() if p.requires_grad], 10.0)
    optim.step()
    return float(loss.detach())


def _save(obj: dict, path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(obj, tmp)
    tmp.replace(path)


def run_training(cfg: TrainConfig, train_streams=None, val_streams=None) -> dict:
    """Train (or resume) as ``cfg`` says; returns the history. Streams may be passed in (tests)."""
    torch.set_num_threads(max(1, cfg.threads))
    cfg = with_frozen_posenet(cfg)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    device = resolve_device(cfg.device)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
        if device.type == "cuda":
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    main = rank == 0
    arch, data = cfg.model.arch, cfg.data
    length, stride = data.window_stride(arch)
    if train_streams is None:
        train_streams = load_split(data, "train", data.train_orientation, progress=main)
    if val_streams is None:
        val_streams = load_split(data, "val", data.eval_orientation, progress=main)
    train_ds = WindowDataset(train_streams, arch, cfg.model.sensors, length, stride, data.remove_gravity, data.augment, cfg.seed, data.decoupled)
    val_ds = WindowDataset(val_streams, arch, cfg.model.sensors, length, cfg.val_stride(), data.remove_gravity, decoupled=data.decoupled)
    train_eval = None
    if cfg.train_eval_windows:
        fixed = WindowDataset(train_streams, arch, cfg.model.sensors, length, stride, data.remove_gravity, decoupled=data.decoupled)
        pick = np.linspace(0, len(fixed) - 1, min(cfg.train_eval_windows, len(fixed))).astype(np.int64)
        train_eval = DataLoader(Subset(fixed, pick.tolist()), batch_size=cfg.batch_size)
    seed_everything(cfg.seed)
    model = build_model(cfg.model)
    load_frozen_posenet(model, cfg.posenet)
    if cfg.init_from:
        from mario_fg.nets.registry import load_checkpoint

        init_from_base(model, {k: v for k, v in load_checkpoint(cfg.init_from)["model"].items() if "posenet." not in k})
    model.to(device)
    net = torch.nn.parallel.DistributedDataParallel(model, find_unused_parameters=True) if world > 1 else model
    optim = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr, weight_decay=cfg.weight_decay)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    history: list[dict] = []
    start_epoch, best = 0, float("inf")
    last = out / "last.pt"
    if last.exists():
        ck = torch.load(last, map_location=device, weights_only=False)
        model.load_state_dict(ck["model"])
        optim.load_state_dict(ck["optim"])
        start_epoch, history, best = ck["epoch"], ck["history"], ck["best"]
        torch.set_rng_state(ck["torch_rng"])
    if main:
        (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    val_loader = DataLoader(val_ds, batch_size=cfg.batch_size)

    def evaluate(epoch: int, losses: list[float], seconds: float) -> dict:
        metrics = window_metrics(arch, *predict(model, val_loader, device))
        record = {"epoch": epoch, "train_loss": float(np.mean(losses)) if losses else float("nan"), "seconds": seconds, **metrics}
        if train_eval is not None:
            record.update({f"train_{k}": v for k, v in window_metrics(arch, *predict(model, train_eval, device)).items()})
        return record

    if cfg.init_from and not history:
        record = evaluate(0, [], 0.0)
        history.append(record)
        best = record[SELECT_METRIC[arch]]
        if main:
            ck = {"config": cfg.to_dict(), "model": model.state_dict(), "optim": optim.state_dict(), "epoch": 0,
                  "history": history, "best": best, "torch_rng": torch.get_rng_state()}
            _save(ck, out / "best.pt")
            _save(ck, last)
            tqdm.write(f"[{arch}/{cfg.model.sensors}] epoch 0 (from {cfg.init_from}): " + " ".join(f"{k}={v:.4g}" for k, v in record.items() if k != "epoch"))
    for epoch in range(start_epoch, cfg.epochs):
        if cfg.patience and history and epoch - _best_epoch(history, arch) >= cfg.patience:
            break
        train_ds.set_epoch(epoch)
        net.train()
        t0 = time.time()
        batches = epoch_batches(len(train_ds), cfg.batch_size, cfg.seed, epoch, cfg.max_train_windows)
        losses = []
        for b in tqdm(batches, desc=f"epoch {epoch + 1}/{cfg.epochs}", unit="batch", disable=not (main and cfg.progress), leave=False):
            x, y = default_collate([train_ds[int(i)] for i in b[rank::world]])
            losses.append(train_step(net, optim, arch, {k: v.to(device) for k, v in x.items()}, _to(y, device), epoch, cfg.nll_from_epoch, cfg.loss))
        record = evaluate(epoch + 1, losses, time.time() - t0)
        history.append(record)
        score = record[SELECT_METRIC[arch]]
        if main:
            ck = {"config": cfg.to_dict(), "model": model.state_dict(), "optim": optim.state_dict(), "epoch": epoch + 1,
                  "history": history, "best": min(best, score), "torch_rng": torch.get_rng_state()}
            if score < best:
                _save({**ck, "best": score}, out / "best.pt")
            _save(ck, last)
            msg = " ".join(f"{k}={v:.4g}" for k, v in record.items() if k != "epoch")
            tqdm.write(f"[{arch}/{cfg.model.sensors}] epoch {epoch + 1}: {msg}")
        best = min(best, score)
    if world > 1:
        dist.barrier()
    return {"history": history, "best": best}
