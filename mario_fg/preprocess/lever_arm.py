"""Move an IMU's measurements to the body origin: rotation and full lever-arm correction.

For a sensor S at r = t_B_S on a rigid body, w_B = R_B_S w_S and the specific force at the
body origin is f_B = R_B_S f_S - alpha_B x r - w_B x (w_B x r), alpha_B = dw_B/dt.
GTSAM's ``body_P_sensor`` removes only the centripetal term; the tangential term alpha x r
(several cm/s^2 for head rotations at a 7 cm temple) then biases the velocity. alpha_B is a
central difference of w_B: its noise telescopes when integrated (the integral of alpha x r is
the bounded (w_end - w_start) x r), so no smoothing is needed.
"""

from __future__ import annotations

import numpy as np

from mario_fg.data.recording import ImuStream


def imu_at_body_origin(imu: ImuStream) -> ImuStream:
    """A copy of ``imu`` expressed in B at the body origin (T_B_S = identity)."""
    R = imu.T_B_S[:3, :3]
    r = imu.T_B_S[:3, 3]
    w_B = imu.gyro @ R.T
    f_B = imu.accel @ R.T
    if np.any(r != 0.0) and len(imu.t) > 1:
        alpha = np.gradient(w_B, imu.t, axis=0)
        f_B = f_B - np.cross(alpha, r) - np.cross(w_B, np.cross(w_B, r))
    return ImuStream(
        name=imu.name, t=imu.t, gyro=w_B, accel=f_B, T_B_S=np.eye(4), noise=imu.noise, temperature=imu.temperature
    )
