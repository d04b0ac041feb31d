"""Trunk, neck and head on top of the pelvis: device (CPF) position and yaw/pitch/roll.

The trunk rises from the pelvis with a forward lean (speed, stairs, sitting transitions)
and a lateral sway that follows the pelvis; the head pivots about the neck base, so head
rotations move the CPF (eyes are ``eye_up`` above and ``eye_forward`` ahead of the neck).
Head bob and sway at the step frequency come from the pelvis; independent gaze shifts
(looking around, nodding, looking down at stairs or a desk) decorrelate head yaw from the
walking direction. Output at the kinematic rate: CPF position (N,3) in W, angles (N,3) rad.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from mario_fg.sim.activities import ACTIVITY_NAMES
from mario_fg.sim.gait import LowerBodyMotion, _min_jerk
from mario_fg.sim.person import Subject
from mario_fg.sim.trajectory import cpf_rotation


def _gaze_shifts(t: np.ndarray, rate_hz: float, std: float, limit: float, rng: np.random.Generator) -> np.ndarray:
    """Piecewise-constant gaze targets joined by minimum-jerk saccade-like head turns (rad)."""
    out = np.zeros(len(t))
    if rate_hz <= 0 or std <= 0:
        return out
    n_events = rng.poisson(rate_hz * (t[-1] - t[0])) + 1
    times = np.sort(rng.uniform(t[0], t[-1], n_events))
    targets = np.clip(rng.normal(0.0, std, n_events), -limit, limit)
    settled = np.zeros(len(t) + 1)
    prev = 0.0
    for ts, target in zip(times, targets, strict=True):
        dur = 0.3 + 0.5 * abs(target - prev)
        i0, i1 = np.searchsorted(t, [ts, ts + dur])
        out[i0:i1] += (target - prev) * _min_jerk((t[i0:i1] - ts) / dur)
        settled[i1] += target - prev
        prev = target
    return out + np.cumsum(settled)[:-1]


def _smooth_noise(n: int, rate: float, std: float, tau: float, rng: np.random.Generator) -> np.ndarray:
    x = gaussian_filter1d(rng.standard_normal(n), tau * rate, mode="wrap")
    s = x.std()
    return x * (std / s) if s > 0 else x


def head_motion(
    body: LowerBodyMotion, subject: Subject, rng: np.random.Generator, rate: float
) -> tuple[np.ndarray, np.ndarray]:
    """CPF positions (N,3) in W and yaw/pitch/roll (N,3) rad at the body's sample times."""
    t = body.t
    n = len(t)
    act = body.activity
    walking = body.speed > 0.2
    stairs_down = act == ACTIVITY_NAMES.index("stairs_down")
    stairs_up = act == ACTIVITY_NAMES.index("stairs_up")
    sitting = body.sit

    # trunk: yaw with the facing direction, forward lean, lateral sway following the pelvis
    pelvis = body.pelvis
    left = np.column_stack([-np.sin(body.facing), np.cos(body.facing)])
    lat_vel = np.sum(np.gradient(pelvis[:, :2], axis=0) * rate * left, axis=1)
    trunk_roll = gaussian_filter1d(-0.15 * lat_vel, 0.05 * rate)
    lean = gaussian_filter1d(body.trunk_lean, 0.1 * rate, mode="nearest")
    R_trunk = cpf_rotation(body.facing, lean, trunk_roll)
    neck = pelvis + R_trunk[:, :, 1] * subject.trunk
    bob = pelvis[:, 2] - gaussian_filter1d(pelvis[:, 2], 0.5 * rate, mode="nearest")
    neck[:, 2] += (subject.bob_gain - 1.0) * bob

    # head: gaze shifts (looking around, nodding) on top of the trunk
    look_scale = np.where(walking, 0.6, 1.0)
    look_yaw = _gaze_shifts(t, subject.look_rate_hz, subject.look_around_std, 1.3, rng)
    look_yaw = look_yaw * gaussian_filter1d(look_scale, 0.5 * rate, mode="nearest")
    look_yaw += 0.35 * body.yaw_rate  # the head leads turns
    look_yaw += _smooth_noise(n, rate, 0.02, 0.3, rng)
    look_pitch = _gaze_shifts(t, 0.5 * subject.look_rate_hz, subject.nod_std, 0.5, rng)
    look_pitch += _smooth_noise(n, rate, 0.015, 0.3, rng)
    task_pitch = 0.25 * stairs_down + 0.1 * stairs_up + 0.3 * (sitting > 0.9)
    task_pitch = gaussian_filter1d(task_pitch.astype(float), 0.4 * rate, mode="nearest")
    yaw = body.facing + look_yaw
    pitch = subject.head_pitch_bias + look_pitch + task_pitch + 0.4 * lean
    roll = 0.5 * trunk_roll + _smooth_noise(n, rate, 0.02, 0.5, rng)
    R_head = cpf_rotation(yaw, pitch, roll)
    cpf = neck + R_head[:, :, 1] * subject.eye_up + R_head[:, :, 2] * subject.eye_forward
    return cpf, np.column_stack([yaw, pitch, roll])
