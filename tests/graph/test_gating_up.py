"""``gating.up_in_body`` (scalar-float filter loop) against the per-step numpy loop it replaced, on random IMU data."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import ImuStream
from mario_fg.graph.gating import up_in_body


def _reference(imu: ImuStream, t: np.ndarray, tau_s: float = 2.0, rate_hz: float = 100.0) -> np.ndarray:
    """The previous implementation: one ``np.cross`` and ``np.linalg.norm`` per filter step."""
    R = imu.T_B_S[:3, :3]
    dt = 1.0 / rate_hz
    edges = np.arange(imu.t[0], imu.t[-1] + dt, dt)
    idx = np.clip(np.searchsorted(imu.t, edges), 0, len(imu.t) - 1)
    cw = np.vstack([np.zeros((1, 3)), np.cumsum(imu.gyro @ R.T, axis=0)])
    cf = np.vstack([np.zeros((1, 3)), np.cumsum(imu.accel @ R.T, axis=0)])
    count = np.maximum(np.diff(idx), 1)[:, None]
    w = (cw[idx[1:]] - cw[idx[:-1]]) / count
    f = (cf[idx[1:]] - cf[idx[:-1]]) / count
    f_dir = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
    alpha = min(dt / tau_s, 1.0)
    u = f_dir[:20].mean(axis=0)
    u /= np.linalg.norm(u)
    out = np.empty_like(f_dir)
    for k in range(len(f_dir)):
        u = u - np.cross(w[k], u) * dt
        u = u + alpha * (f_dir[k] - u)
        u /= np.linalg.norm(u)
        out[k] = u
    mid = 0.5 * (edges[1:] + edges[:-1])
    up = np.column_stack([np.interp(t, mid, out[:, k]) for k in range(3)])
    return up / np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-9)


def test_up_in_body_equals_the_per_step_numpy_loop_on_random_input():
    rng = np.random.default_rng(15)
    t = np.sort(rng.uniform(0.0, 20.0, 4000))
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    imu = ImuStream(name="imu", t=t, gyro=rng.normal(0.0, 1.0, (len(t), 3)), accel=rng.normal([0.0, 0.0, 9.8], 3.0, (len(t), 3)), T_B_S=T)
    query = rng.uniform(-1.0, 21.0, 500)
    for tau_s, rate_hz in ((2.0, 100.0), (0.05, 37.0)):
        new, old = up_in_body(imu, query, tau_s, rate_hz), _reference(imu, query, tau_s, rate_hz)
        assert np.max(np.abs(new - old)) < 1e-12
