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
    """Physically exact recording of smooth head motion: a walk on a circle with bobbing, turning and
    nodding, and a smooth 0.15 m/s climb in the second half.

    Everything is analytic: R_W_B = R_z(yaw) L R_x(pitch) (L: level CPF facing +X_W), the body rate
    w_B = R_x^T L^T e_z yaw' + e_x pitch', its derivative, and the specific force at each IMU's
    lever arm r: a_S = p'' + R_W_B ([alpha_B]x + [w_B]x^2) r. Field: ENU Earth field (north at
    azimuth pi/2, dip 60 deg, 45 uT) rotated into B; pressure: ISA of 200 m + the true altitude.
    """
    from scipy.spatial.transform import Rotation

    from mario_fg.geometry import GRAVITY_W, wxyz_from_rotation
    from mario_fg.preprocess.baro import altitude_to_pressure

    rng = np.random.default_rng(seed)
    t = np.arange(0, duration, 1e-3)
    om, wb, wy, wp = 0.4, 2 * np.pi * 1.8, 0.7, 1.3
    x = t - duration / 2
    sig = 1.0 / (1.0 + np.exp(-x))
    p = np.column_stack([3 * np.sin(om * t), 3 - 3 * np.cos(om * t), 1.6 + 0.03 * np.sin(wb * t) + 0.15 * np.logaddexp(0, x)])
    v = np.column_stack([3 * om * np.cos(om * t), 3 * om * np.sin(om * t), 0.03 * wb * np.cos(wb * t) + 0.15 * sig])
    a = np.column_stack([-3 * om**2 * np.sin(om * t), 3 * om**2 * np.cos(om * t), -0.03 * wb**2 * np.sin(wb * t) + 0.15 * sig * (1 - sig)])
    yaw, dyaw, ddyaw = om * t + 0.3 * np.sin(wy * t), om + 0.3 * wy * np.cos(wy * t), -0.3 * wy**2 * np.sin(wy * t)
    pitch, dpitch, ddpitch = 0.1 * np.sin(wp * t), 0.1 * wp * np.cos(wp * t), -0.1 * wp**2 * np.sin(wp * t)
    level = Rotation.from_matrix(np.column_stack([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]))
    r_x = Rotation.from_euler("x", pitch[:, None])
    r_WB = Rotation.from_euler("z", yaw[:, None]) * level * r_x
    e_x = np.array([1.0, 0, 0])
    u = level.inv().apply([0, 0, 1.0])
    rxt_u = r_x.inv().apply(u)
    w_B = rxt_u * dyaw[:, None] + np.outer(dpitch, e_x)
    alpha_B = -np.cross(e_x, rxt_u) * (dpitch * dyaw)[:, None] + rxt_u * ddyaw[:, None] + np.outer(ddpitch, e_x)

    def imu(name, T, rate):
        r_BS = Rotation.from_matrix(T[:3, :3])
        lever = T[:3, 3]
        centri = np.cross(alpha_B, lever) + np.cross(w_B, np.cross(w_B, lever))
        a_S = a + r_WB.apply(centri)
        sel = slice(0, None, int(round(1000 / rate)))
        g = r_BS.inv().apply(w_B[sel])
        f = (r_WB[sel] * r_BS).inv().apply(a_S[sel] - GRAVITY_W)
        if noise:
            g = g + 2e-3 * rng.standard_normal(g.shape) + [2e-3, -1e-3, 1.5e-3]
            f = f + 2e-2 * rng.standard_normal(f.shape) + [0.03, -0.02, 0.04]
        return ImuStream(name, t[sel], g, f, T_B_S=T, noise=ImuNoise(1e-4, 1e-3, 1e-6, 1e-4))

    T1 = np.eye(4)
    T1[:3, :3] = Rotation.from_rotvec([0.1, -1.2, 0.3]).as_matrix()
    T1[:3, 3] = [-0.07, 0.0, -0.01]
    T2 = np.eye(4)
    T2[:3, :3] = Rotation.from_rotvec([-0.2, 1.1, 0.1]).as_matrix()
    T2[:3, 3] = [0.07, 0.0, -0.01]
    inc = np.radians(60.0)
    m_W = 45.0 * np.array([0.0, np.cos(inc), -np.sin(inc)])
    field_B = r_WB[::100].inv().apply(m_W)
    pressure = altitude_to_pressure(200.0 + p[::20, 2])
    if noise:
        field_B = field_B + 0.5 * rng.standard_normal(field_B.shape)
        pressure = pressure + 2.0 * rng.standard_normal(pressure.shape)
    return Recording(
        imu=imu("imu-right", T1, 1000.0),
        imu2=imu("imu-left", T2, 500.0),
        mag=MagStream("mag0", t[::100], field_B, noise_std=0.5),
        baro=BaroStream("baro0", t[::20], pressure, noise_std=2.0),
        ground_truth=GroundTruth(t=t, p=p, q=wxyz_from_rotation(r_WB), v=v),
        metadata={"source": "tests.kinematic_recording", "seed": seed},
    )


def graph_with_true_displacements(rec: Recording, start, gt, bias_m: float = 0.0, sensors: str = "base", bias_node_s: float | None = 1.0):
    """The graph of ``rec`` with the analytic ``sensors`` (default IMU-only, Base; IMU-bias nodes
    every ``bias_node_s`` where the magnetometer is in, None: a bias per keyframe) plus 1-s
    displacement rows from the truth ``gt`` (heading frame of keyframe i, sigma 5 cm), offset by
    ``bias_m``: a learned graph with a known answer.
    Returns the graph and the true keyframe positions (n,3) and attitudes (n,3,3)."""
    from gtsam.symbol_shorthand import X

    from factors._math import rot_z
    from factors.heading import heading
    from mario_fg.geometry import rotation_from_wxyz
    from mario_fg.graph.builder import build_graph
    from mario_fg.graph.chained import has_learned_rows
    from mario_fg.graph.config import SENSOR_SETS, GraphConfig

    cg = build_graph(rec, start, GraphConfig(sensors=SENSOR_SETS[sensors], bias_node_s=bias_node_s))
    idx = np.searchsorted(gt.t, cg.kf_t)
    p = gt.p[idx]
    R = rotation_from_wxyz(gt.q[idx]).as_matrix()
    assert not has_learned_rows(cg)
    for j in range(10, len(cg.kf_t)):
        i = j - 10
        d = rot_z(heading(R[i])).T @ (p[j] - p[i]) + bias_m
        cg.interval_factors[j - 1].append(cg.batches.displacement(cg.graph, X(i), X(j), d, np.full(3, 0.05**2) * np.eye(3)))
    assert has_learned_rows(cg)
    return cg, p, R
