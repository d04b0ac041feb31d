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
