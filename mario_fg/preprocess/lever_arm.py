"""Move an IMU's measurements to the body origin: rotation and full lever-arm correction.

For a sensor S at r = t_B_S on a rigid body, w_B = R_B_S w_S and the specific force at the
body origin is f_B = R_B_S f_S - alpha_B x r - w_B x (w_B x r), alpha_B = dw_B/dt.
GTSAM's ``body_P_sensor`` removes only the centripetal term; the tangential term alpha x r
(several cm/s^2 for head rotations at a 7 cm temple) then biases the velocity. alpha_B is a
central difference of w_B: its noise telescopes when integrated (the integral of alpha x r is
the bounded (w_end - w_start) x r), so no smoothing is needed.

The graph builder reads each IMU at the body origin in several places (the bias-jump test,
the pedestrian model, preintegration: five passes over a 20-min recording's 1.2 M samples, 2 CPU-s);
inside :func:`body_origin_memo` each stream is moved once.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np

from mario_fg.data.recording import ImuStream
from mario_fg.geometry import cross

_MEMO: ContextVar[dict | None] = ContextVar("body_origin_memo", default=None)


@contextmanager
def body_origin_memo() -> Iterator[None]:
    """Within this block :func:`imu_at_body_origin` moves each stream (by identity) once; the
    streams must not be changed inside it. Nested blocks share the outer one's memo."""
    if _MEMO.get() is not None:
        yield
        return
    token = _MEMO.set({})
    try:
        yield
    finally:
        _MEMO.reset(token)


def imu_at_body_origin(imu: ImuStream) -> ImuStream:
    """A copy of ``imu`` expressed in B at the body origin (T_B_S = identity)."""
    memo = _MEMO.get()
    if memo is not None:
        hit = memo.get(id(imu))
        if hit is not None and hit[0] is imu:
            return hit[1]
    R = imu.T_B_S[:3, :3]
    r = imu.T_B_S[:3, 3]
    w_B = imu.gyro @ R.T
    f_B = imu.accel @ R.T
    if np.any(r != 0.0) and len(imu.t) > 1:
        alpha = np.gradient(w_B, imu.t, axis=0)
        f_B = f_B - cross(alpha, r) - cross(w_B, cross(w_B, r))
    body = ImuStream(
        name=imu.name, t=imu.t, gyro=w_B, accel=f_B, T_B_S=np.eye(4), noise=imu.noise, temperature=imu.temperature
    )
    if memo is not None:
        memo[id(imu)] = (imu, body)  # the stream itself is kept, so that its id is not reused inside the block
    return body
