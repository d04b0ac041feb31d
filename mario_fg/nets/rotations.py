"""Rotation helpers in torch: the 6D representation and yaw rotations.

6D convention (Zhou et al., CVPR 2019, *columns*): a rotation matrix R = [c1 c2 c3] is stored
as (c1, c2) concatenated, shape (..., 6) = (R00, R10, R20, R01, R11, R21). The inverse map
Gram-Schmidt-orthonormalises c1, c2 and sets c3 = c1 x c2. (The official MARIO code takes
rows, i.e. the 6D of R^T; this project uses columns everywhere.)
"""

from __future__ import annotations

import torch


def matrix_to_6d(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrices -> (..., 6): first two columns, column-major."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def sixd_to_matrix(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two columns (any non-degenerate input)."""
    a1, a2 = x[..., :3], x[..., 3:]
    b1 = a1 / a1.norm(dim=-1, keepdim=True).clamp_min(eps)
    a2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = a2 / a2.norm(dim=-1, keepdim=True).clamp_min(eps)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def rot_z(yaw: torch.Tensor) -> torch.Tensor:
    """(...,) yaw angles (rad, CCW about +Z) -> (..., 3, 3) rotation matrices."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    z, o = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([c, -s, z, s, c, z, z, z, o], dim=-1).reshape(yaw.shape + (3, 3))


def rotate_xy(v: torch.Tensor, yaw: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Rotate the (x, y) part of 3-vectors in ``v`` about +Z by ``yaw`` (broadcast over the batch).

    ``dim`` is the axis of ``v`` holding the 3 components; ``yaw`` has shape (B,), v's batch is dim 0.
    """
    v = v.movedim(dim, -1)
    shape = (-1,) + (1,) * (v.dim() - 2)
    c, s = torch.cos(yaw).reshape(shape), torch.sin(yaw).reshape(shape)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out = torch.stack([c * x - s * y, s * x + c * y, z], dim=-1)
    return out.movedim(-1, dim)
