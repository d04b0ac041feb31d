"""Whole-recording simulation: subject -> schedule -> lower body -> head -> sensors -> Recording."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from mario_fg.data.recording import GroundTruth, LowerBodyPose, Recording
from mario_fg.geometry import wxyz_from_rotation
from mario_fg.sim.activities import ACTIVITY_NAMES, Segment, make_schedule
from mario_fg.sim.barometer import device_temperature, simulate_barometer
from mario_fg.sim.config import SimConfig
from mario_fg.sim.device import sensor_extrinsics
from mario_fg.sim.faults import apply_faults
from mario_fg.sim.gait import LowerBodyMotion, simulate_lower_body
from mario_fg.sim.head import head_motion
from mario_fg.sim.imu import simulate_imu
from mario_fg.sim.magnetometer import earth_field, place_dipoles, simulate_magnetometer
from mario_fg.sim.person import Subject, sample_subject
from mario_fg.sim.trajectory import DeviceTrajectory


@dataclass
class Simulation:
    """A simulated recording with the internals the tests and plots need."""

    recording: Recording
    subject: Subject
    schedule: list[Segment]
    body: LowerBodyMotion
    trajectory: DeviceTrajectory


def _joint_quaternions(local_rot: np.ndarray) -> np.ndarray:
    """(M,9,4) wxyz from (M,9,3,3) local rotations; the toe joints (4, 8) are the identity."""
    q = np.zeros(local_rot.shape[:2] + (4,))
    q[:, :, 0] = 1.0
    moving = [0, 1, 2, 3, 5, 6, 7]
    sub = local_rot[:, moving].reshape(-1, 3, 3)
    q[:, moving] = wxyz_from_rotation(Rotation.from_matrix(sub)).reshape(len(local_rot), len(moving), 4)
    return q


def sensors_on_trajectory(
    traj: DeviceTrajectory, cfg: SimConfig, rng: np.random.Generator, path_xyz: np.ndarray
) -> tuple[dict, dict]:
    """All four sensor streams along ``traj`` (keys imu, imu2, mag, baro) and their drawn errors."""
    ext = sensor_extrinsics()
    span = traj.t1 - traj.t0
    temp = device_temperature(np.linspace(0.0, span, 256), cfg.baro)
    imu, e1 = simulate_imu(traj, "imu-right", ext["imu-right"], cfg.imu, rng, cfg.noise_free, temp)
    imu2, e2 = simulate_imu(traj, "imu-left", ext["imu-left"], cfg.imu2, rng, cfg.noise_free, temp)
    dipoles = None if cfg.noise_free else place_dipoles(path_xyz, cfg.mag, rng)
    mag, mag_info = simulate_magnetometer(traj, ext["mag0"], cfg.mag, cfg.site, rng, cfg.noise_free, dipoles)
    baro, baro_info = simulate_barometer(traj, ext["baro0"], cfg.baro, cfg.site, rng, cfg.noise_free)
    streams = {"imu": imu, "imu2": imu2, "mag": mag, "baro": baro}
    errors = {"imu-right": e1.to_dict(), "imu-left": e2.to_dict(), "mag0": mag_info, "baro0": baro_info}
    return streams, errors


def site_metadata(cfg: SimConfig) -> dict:
    """Site magnetic field and elevation for ``Recording.metadata``."""
    return {
        "field_w_ut": earth_field(cfg.site).tolist(),
        "field_strength_ut": cfg.site.field_strength_ut,
        "inclination_deg": cfg.site.inclination_deg,
        "declination_deg": cfg.site.declination_deg,
        "north_yaw_deg": cfg.site.north_yaw_deg,
        "elevation_m": cfg.site.elevation_m,
    }


def simulate(cfg: SimConfig, progress: bool = False) -> Simulation:
    """Run the simulator (deterministic for a given config, seed included); ``cfg.faults`` are injected last.

    ``progress`` shows a tqdm bar over the stages (body, head, sensors, ground truth).
    """
    bar = tqdm(total=4, desc="simulate", unit="stage", disable=not progress)
    subject_id = cfg.seed if cfg.subject_id is None else cfg.subject_id
    subject = sample_subject(subject_id)
    if cfg.leg_scale != 1.0:
        subject = replace(subject, thigh=subject.thigh * cfg.leg_scale, shank=subject.shank * cfg.leg_scale)
    rng = np.random.default_rng([cfg.seed, subject_id])
    schedule = make_schedule(cfg.scenario, cfg.duration, subject, rng)
    yaw0 = float(rng.uniform(-np.pi, np.pi))
    body = simulate_lower_body(schedule, subject, cfg.kin_rate_hz, cfg.duration, yaw0)
    bar.update()
    cpf, angles = head_motion(body, subject, rng, cfg.kin_rate_hz)
    if any(cfg.fit_rpy_deg):
        angles = angles + np.radians(np.asarray(cfg.fit_rpy_deg, dtype=float)[::-1])
    traj = DeviceTrajectory(body.t, cpf, angles)
    bar.update()

    streams, errors = sensors_on_trajectory(traj, cfg, rng, body.pelvis)
    bar.update()
    t_gt = np.arange(int(np.floor(cfg.duration * cfg.gt_rate_hz)) + 1) / cfg.gt_rate_hz
    t_gt = t_gt[t_gt <= traj.t1]
    p, q, v = traj.states(t_gt)
    activity = body.activity[np.minimum(np.rint(t_gt * cfg.kin_rate_hz).astype(np.int64), len(body.t) - 1)]

    step = max(1, int(round(cfg.kin_rate_hz / cfg.lower_body_rate_hz)))
    lb = LowerBodyPose(
        t=body.t[::step], joint_pos=body.joints[::step].copy(), joint_rot=_joint_quaternions(body.local_rot[::step])
    )
    bar.update()
    bar.close()
    gt = GroundTruth(t=t_gt, p=p, q=q, v=v, lower_body=lb, activity=activity, activity_names=ACTIVITY_NAMES)
    metadata = {
        "source": "mario_fg.sim",
        "scenario": cfg.scenario,
        "seed": cfg.seed,
        "subject": subject.to_dict(),
        "site": site_metadata(cfg),
        "sim_config": cfg.to_dict(),
        "schedule": [[s.activity, round(float(s.duration), 6)] for s in schedule],
        "ground_profile": body.ground.to_list(),
        "lower_body_rest_offsets_m": body.rest_offsets.tolist(),
        "sensor_errors": errors,
        "ik_clamped_samples": body.ik_clamped,
    }
    rec = Recording(ground_truth=gt, metadata=metadata, **streams)
    if cfg.faults:
        rec = apply_faults(rec, cfg.faults, lambda t: traj.pose(t + traj.t0)[1])
    return Simulation(recording=rec, subject=subject, schedule=schedule, body=body, trajectory=traj)


def simulate_recording(cfg: SimConfig | None = None, progress: bool = False) -> Recording:
    """A simulated :class:`Recording` (default config: 60 s ``walk``, seed 0)."""
    return simulate(cfg or SimConfig(), progress).recording


def default_recording(duration: float = 60.0, seed: int = 0, scenario: str = "walk") -> Recording:
    """The project's default data source: a ~60 s ``walk`` recording with seed 0."""
    return simulate_recording(SimConfig(scenario=scenario, duration=duration, seed=seed))
