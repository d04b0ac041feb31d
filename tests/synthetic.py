"""A small analytic recording (not the simulator) for format, preprocessing and CLI tests."""

from __future__ import annotations

import numpy as np

from mario_fg.data import BaroStream, GroundTruth, ImuNoise, ImuStream, LowerBodyPose, MagStream, Recording


def make_recording(seed: int = 0, duration: float = 4.0) -> Recording:
    """A head nodding in place: 1 kHz / 800 Hz IMUs, 10 Hz mag, 50 Hz baro, 1 kHz truth, 60 Hz joints."""
    rng = np.random.default_rng(seed)
    t1 = np.arange(0, duration, 1e-3)
    t2 = np.arange(0, duration, 1.25e-3) + 3e-4
    tm = np.arange(0, duration, 0.1)
    tb = np.arange(0, duration, 0.02)
    T2 = np.eye(4)
    T2[:3, 3] = [0.07, 0.0, 0.0]

    def imu(t, name, T):
        gyro = np.column_stack([0.3 * np.sin(2 * np.pi * t), 0.1 * np.cos(t), np.zeros_like(t)]) + 1e-3 * rng.standard_normal((len(t), 3))
        accel = np.tile([0.0, 9.81, 0.0], (len(t), 1)) + 0.05 * rng.standard_normal((len(t), 3))
        return ImuStream(name, t, gyro, accel, T_B_S=T, noise=ImuNoise(1e-4, 1e-3, 1e-6, 1e-4), temperature=25 + 0 * t)

    q = np.column_stack([np.ones_like(t1), np.zeros((len(t1), 3))])
    jt = np.arange(0, duration, 1 / 60)
    joints = LowerBodyPose(
        t=jt,
        joint_pos=rng.standard_normal((len(jt), 9, 3)),
        joint_rot=np.tile([1.0, 0, 0, 0], (len(jt), 9, 1)),
    )
    gt = GroundTruth(
        t=t1,
        p=np.column_stack([0.5 * t1, np.zeros_like(t1), 1.6 + 0.01 * np.sin(t1)]),
        q=q,
        v=np.tile([0.5, 0.0, 0.0], (len(t1), 1)),
        lower_body=joints,
        activity=(t1 > duration / 2).astype(np.int64),
        activity_names=("stand", "walk"),
    )
    return Recording(
        imu=imu(t1, "imu-right", np.eye(4)),
        imu2=imu(t2, "imu-left", T2),
        mag=MagStream("mag0", tm, np.tile([20.0, -40.0, 10.0], (len(tm), 1)) + rng.standard_normal((len(tm), 3)), noise_std=0.5),
        baro=BaroStream("baro0", tb, 101_000 + rng.standard_normal(len(tb)), temperature=20 + 0 * tb, noise_std=1.0),
        ground_truth=gt,
        start_ns=1_686_767_221_302_923_694,
        metadata={"source": "tests", "seed": seed},
    )


def kinematic_recording(duration: float = 20.0, seed: int = 0, noise: bool = False) -> Recording:
    """Physically consistent recording of smooth head motion (walk along a curve, bobbing, turning).

    IMUs are synthesised from the trajectory by numerical differentiation on a 1 kHz grid
    (errors ~1e-5 m/s^2), at their lever arms; field from an ENU Earth field rotated into B
    (north at azimuth pi/2), pressure from the ISA model of the true altitude (plus 0.8 m/s of
    climb on a ramp halfway).
    """
    from scipy.spatial.transform import Rotation

    from mario_fg.geometry import GRAVITY_W, wxyz_from_rotation
    from mario_fg.preprocess.baro import altitude_to_pressure

    rng = np.random.default_rng(seed)
    dt = 1e-3
    t = np.arange(0, duration + dt / 2, dt)
    s = 1.2 * t
    climb = 0.15 * np.clip(t - duration / 2, 0, None)
    p = np.column_stack([3 * np.sin(s / 3), 3 - 3 * np.cos(s / 3), 1.6 + 0.03 * np.sin(2 * np.pi * 1.8 * t) + climb])
    yaw = s / 3 + 0.3 * np.sin(0.7 * t)
    pitch = 0.1 * np.sin(1.3 * t)
    level = Rotation.from_matrix(np.column_stack([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]))  # forward = +X_W
    r_WB = Rotation.from_euler("z", yaw[:, None]) * level * Rotation.from_euler("X", pitch[:, None])
    v = np.gradient(p, dt, axis=0)

    def imu(name, T, rate):
        r_BS = Rotation.from_matrix(T[:3, :3])
        p_S = p + r_WB.apply(T[:3, 3])
        a_S = np.gradient(np.gradient(p_S, dt, axis=0), dt, axis=0)
        r_WS = r_WB * r_BS
        rel = (r_WS[:-1].inv() * r_WS[1:]).as_rotvec() / dt
        gyro = np.vstack([rel, rel[-1]])
        gyro = 0.5 * (gyro + np.vstack([gyro[:1], gyro[:-1]]))
        accel = r_WS.inv().apply(a_S - GRAVITY_W)
        step = int(round(1000 / rate))
        sl = slice(2, -2, step)
        g, a = gyro[sl], accel[sl]
        if noise:
            g = g + 2e-3 * rng.standard_normal(g.shape) + [2e-3, -1e-3, 1.5e-3]
            a = a + 2e-2 * rng.standard_normal(a.shape) + [0.03, -0.02, 0.04]
        return ImuStream(name, t[sl], g, a, T_B_S=T, noise=ImuNoise(1e-4, 1e-3, 1e-6, 1e-4))

    T1 = np.eye(4)
    T1[:3, :3] = Rotation.from_rotvec([0.1, -1.2, 0.3]).as_matrix()
    T1[:3, 3] = [-0.07, 0.0, -0.01]
    T2 = np.eye(4)
    T2[:3, :3] = Rotation.from_rotvec([-0.2, 1.1, 0.1]).as_matrix()
    T2[:3, 3] = [0.07, 0.0, -0.01]
    tm = t[2:-2:100]
    inc = np.radians(60.0)
    m_W = 45.0 * np.array([0.0, np.cos(inc), -np.sin(inc)])
    k_m = np.searchsorted(t, tm)
    field_B = r_WB[k_m].inv().apply(m_W)
    tb = t[2:-2:20]
    pressure = altitude_to_pressure(200.0 + p[np.searchsorted(t, tb), 2])
    if noise:
        field_B = field_B + 0.5 * rng.standard_normal(field_B.shape)
        pressure = pressure + 2.0 * rng.standard_normal(pressure.shape)
    gt = GroundTruth(t=t[2:-2], p=p[2:-2], q=wxyz_from_rotation(r_WB[2:-2]), v=v[2:-2])
    return Recording(
        imu=imu("imu-right", T1, 1000.0),
        imu2=imu("imu-left", T2, 500.0),
        mag=MagStream("mag0", tm, field_B, noise_std=0.5),
        baro=BaroStream("baro0", tb, pressure, noise_std=2.0),
        ground_truth=gt,
        metadata={"source": "tests.kinematic_recording", "seed": seed},
    )
