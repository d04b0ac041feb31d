"""Validation metrics of the networks (per window, held-out recordings).

* displacement models: RMSE per component and mean norm of the displacement error (m);
* velocity models: RMSE and mean norm of the velocity error (m/s);
* PoseNet: MPJPE (pelvis-relative, mm), PA-MPJPE (per-frame similarity Procrustes, mm) and the
  mean geodesic joint-angle error over the 9 local rotations (deg); the gait PoseNet adds stance
  (foot contact) F1 / precision / recall and the foot-velocity RMSE (m/s).
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import DataLoader

from mario_fg.nets.losses import gait_warmup
from mario_fg.nets.rotations import sixd_to_matrix


def procrustes_align(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Similarity-align (F,J,3) ``pred`` to ``gt`` per frame (Umeyama); returns the aligned prediction."""
    mp, mg = pred.mean(1, keepdims=True), gt.mean(1, keepdims=True)
    X, Y = pred - mp, gt - mg
    U, S, Vt = np.linalg.svd(np.einsum("fji,fjk->fik", X, Y))
    d = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", U, Vt)))
    D = np.ones_like(S)
    D[:, -1] = d
    R = np.einsum("fij,fj,fjk->fik", U, D, Vt)
    scale = (S * D).sum(1) / (X**2).sum((1, 2)).clip(1e-12)
    return scale[:, None, None] * np.einsum("fji,fik->fjk", X, R) + mg


def pose_metrics(pos: np.ndarray, pos_gt: np.ndarray, rot6d: np.ndarray, rot6d_gt: np.ndarray) -> dict[str, float]:
    """MPJPE / PA-MPJPE (mm) and joint-angle error (deg) for (F,9,3) positions and (F,9,6) rotations."""
    rel = (pos - pos[:, :1]) - (pos_gt - pos_gt[:, :1])
    mpjpe = 1000.0 * np.linalg.norm(rel, axis=-1).mean()
    pa = 1000.0 * np.linalg.norm(procrustes_align(pos, pos_gt) - pos_gt, axis=-1).mean()
    R = sixd_to_matrix(torch.as_tensor(rot6d, dtype=torch.float64)).numpy()
    Rg = sixd_to_matrix(torch.as_tensor(rot6d_gt, dtype=torch.float64)).numpy()
    tr = np.einsum("...ji,...ji->...", R, Rg)
    ang = np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))).mean()
    return {"mpjpe_mm": float(mpjpe), "pa_mpjpe_mm": float(pa), "angle_deg": float(ang)}


@torch.no_grad()
def predict(model: torch.nn.Module, loader: DataLoader, device: torch.device) -> tuple[dict[str, np.ndarray], np.ndarray | dict]:
    """Concatenated model outputs and targets over ``loader`` (model in eval mode)."""
    model.eval()
    outs: dict[str, list] = {}
    tgts: list = []
    for x, y in loader:
        o = model({k: v.to(device) for k, v in x.items()})
        for k, v in o.items():
            outs.setdefault(k, []).append(v.cpu().numpy())
        tgts.append(y)
    out = {k: np.concatenate(v) for k, v in outs.items()}
    if isinstance(tgts[0], dict):
        return out, {k: np.concatenate([t[k].numpy() for t in tgts]) for k in tgts[0]}
    return out, np.concatenate([t.numpy() for t in tgts])


def gait_metrics(contact_logit: np.ndarray, foot_vel: np.ndarray, contact: np.ndarray, foot_vel_gt: np.ndarray) -> dict[str, float]:
    """Stance (foot contact) precision / recall / F1 over both feet, and the RMS error (m/s) of the
    foot velocity relative to the device, over all samples and over the true stance samples."""
    pred = contact_logit > 0.0
    true = contact > 0.5
    tp = float((pred & true).sum())
    prec = tp / max(float(pred.sum()), 1.0)
    rec = tp / max(float(true.sum()), 1.0)
    err = np.linalg.norm(foot_vel - foot_vel_gt, axis=-1)
    return {
        "stance_f1": 2 * prec * rec / max(prec + rec, 1e-12), "stance_precision": prec, "stance_recall": rec,
        "foot_vel_rmse_m_s": float(np.sqrt((err**2).mean())),
        "stance_foot_vel_rmse_m_s": float(np.sqrt((err[true] ** 2).mean())) if true.any() else float("nan"),
    }


def window_metrics(arch: str, out: dict[str, np.ndarray], target) -> dict[str, float]:
    """Metrics for ``arch`` from :func:`predict` results (see module docstring); the gait PoseNet's
    are computed after its warm-up samples (``losses.gait_warmup``)."""
    if arch == "posenet":
        n = out["pos"].shape[-2]
        if "contact" not in out:
            return pose_metrics(out["pos"].reshape(-1, n, 3), target["pos"].reshape(-1, n, 3), out["rot6d"].reshape(-1, n, 6), target["rot6d"].reshape(-1, n, 6))
        w = gait_warmup(out["pos"].shape[1])
        m = pose_metrics(out["pos"][:, w:].reshape(-1, n, 3), target["pos"][:, w:].reshape(-1, n, 3),
                         out["rot6d"][:, w:].reshape(-1, n, 6), target["rot6d"][:, w:].reshape(-1, n, 6))
        return {**m, **gait_metrics(out["contact"][:, w:], out["foot_vel"][:, w:], target["contact"][:, w:], target["foot_vel"][:, w:])}
    err = (out["mean"] - target).reshape(-1, 3)
    unit = "m" if arch in ("tlio", "eqnio") else "m_s"
    rmse = np.sqrt((err**2).mean(0))
    return {
        f"rmse_x_{unit}": float(rmse[0]), f"rmse_y_{unit}": float(rmse[1]), f"rmse_z_{unit}": float(rmse[2]),
        f"err_norm_{unit}": float(np.linalg.norm(err, axis=1).mean()),
        f"target_norm_{unit}": float(np.linalg.norm(target.reshape(-1, 3), axis=1).mean()),
    }
