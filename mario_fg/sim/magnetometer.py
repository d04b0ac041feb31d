"""Magnetometer model (microtesla): Earth field, indoor dipole disturbances, hard/soft iron.

Earth field in W from strength F, inclination I (positive: field points down, northern
hemisphere) and declination D (east of north): magnetic north has azimuth
``north_yaw - D`` in W (CCW from +X), and ``B_W = F (cos I h_north - sin I z)``.
Indoor disturbances are point dipoles (steel, electronics) placed along the walked path:
``B = 0.1 uT m^3/(A m^2) * (3 (m.r^) r^ - m) / |r|^3`` (mu0/4pi = 1e-7 T m/A), with |r|
floored at 0.3 m. Measurement: ``m_S = S_soft R_W_S^T B_W(p_S) + b_hard + noise``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mario_fg.data.recording import MagStream
from mario_fg.sim.config import MagConfig, SiteConfig
from mario_fg.sim.imu import sample_times
from mario_fg.sim.trajectory import DeviceTrajectory, rotate_inverse


def earth_field(site: SiteConfig) -> np.ndarray:
    """Earth magnetic field (3,) in W, uT."""
    inc = np.deg2rad(site.inclination_deg)
    az = np.deg2rad(site.north_yaw_deg - site.declination_deg)
    horiz = np.array([np.cos(az), np.sin(az), 0.0])
    return site.field_strength_ut * (np.cos(inc) * horiz - np.sin(inc) * np.array([0.0, 0.0, 1.0]))


@dataclass
class Dipoles:
    """Point dipoles: positions (K,3) m in W, moments (K,3) A m^2."""

    pos: np.ndarray
    moment: np.ndarray

    def field(self, p: np.ndarray) -> np.ndarray:
        """Disturbance field (N,3) uT in W at points ``p`` (N,3)."""
        out = np.zeros_like(p)
        for i in range(0, len(p), 4096):
            r = p[i : i + 4096, None, :] - self.pos[None, :, :]
            d = np.maximum(np.sqrt(np.einsum("nkj,nkj->nk", r, r)), 0.3)
            rh = r / d[..., None]
            mr = np.einsum("nkj,kj->nk", rh, self.moment)
            out[i : i + 4096] = 0.1 * np.einsum("nkj,nk->nj", 3.0 * mr[..., None] * rh - self.moment[None], 1.0 / d**3)
        return out


def place_dipoles(path_xyz: np.ndarray, cfg: MagConfig, rng: np.random.Generator) -> Dipoles:
    """Dipoles every ``disturbance_spacing_m`` of path (random), 0.5-2.5 m beside it, 0-2.2 m above the floor."""
    if len(path_xyz) < 2 or cfg.disturbance_spacing_m <= 0:
        return Dipoles(np.zeros((0, 3)), np.zeros((0, 3)))
    seg = np.linalg.norm(np.diff(path_xyz[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, int(rng.poisson(s[-1] / cfg.disturbance_spacing_m)) + 1)
    at = rng.uniform(0.0, max(s[-1], 1e-6), n)
    base = np.column_stack([np.interp(at, s, path_xyz[:, i]) for i in range(3)])
    ang = rng.uniform(0.0, 2 * np.pi, n)
    dist = rng.uniform(0.5, 2.5, n)
    pos = base + np.column_stack([dist * np.cos(ang), dist * np.sin(ang), rng.uniform(-1.0, 1.2, n)])
    lo, hi = cfg.disturbance_moment_range
    mag = np.exp(rng.uniform(np.log(lo), np.log(hi), n))
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return Dipoles(pos, direction * mag[:, None])


def simulate_magnetometer(
    traj: DeviceTrajectory,
    T_B_S: np.ndarray,
    cfg: MagConfig,
    site: SiteConfig,
    rng: np.random.Generator,
    noise_free: bool,
    dipoles: Dipoles | None = None,
) -> tuple[MagStream, dict]:
    """10 Hz magnetometer in its sensor frame S (uT); returns the stream and the drawn errors."""
    t = sample_times(traj.t1 - traj.t0, cfg.rate_hz, rng)
    p_b, R_W_B = traj.pose(t + traj.t0)
    R_W_S = R_W_B @ T_B_S[:3, :3]
    p_s = p_b + R_W_B @ T_B_S[:3, 3]
    field_w = np.broadcast_to(earth_field(site), p_s.shape).copy()
    hard = np.zeros(3)
    soft = np.eye(3)
    if not noise_free:
        if dipoles is not None:
            field_w += dipoles.field(p_s)
        hard = rng.normal(0.0, cfg.hard_iron_std, 3)
        a = rng.normal(0.0, cfg.soft_iron_std, (3, 3))
        soft = np.eye(3) + 0.5 * (a + a.T)
    m = rotate_inverse(R_W_S, field_w) @ soft.T + hard
    if not noise_free:
        m = m + rng.normal(0.0, cfg.noise_std, m.shape)
    stream = MagStream(name="mag0", t=t, field=m, T_B_S=T_B_S.copy(), noise_std=None if noise_free else cfg.noise_std)
    return stream, {
        "hard_iron_ut": hard.tolist(),
        "soft_iron": soft.tolist(),
        "dipoles": 0 if dipoles is None else len(dipoles.pos),
    }
