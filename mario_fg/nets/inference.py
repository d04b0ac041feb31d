"""Run a trained backbone over a recording and integrate its outputs into a trajectory.

The paper's ``network`` variant: TLIO/EqNIO displacements over consecutive 1 s windows are
chained (each rotated from the heading frame of its first state into W); RoNIN velocities
(heading frame, every 0.1 s) and AirIO body-frame velocities (every 9 samples) are rotated
into W with the estimated attitude and summed. Attitude at test time comes from the
estimator (``imu``: gyro + accelerometer; ``orient``: the IMU + magnetometer smoother; ``gyro``: gyro integration), never
from ground truth; the start state is :func:`mario_fg.estimate.strapdown.initial_state`.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from mario_fg.data.recording import Recording
from mario_fg.data.resample import common_span
from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import NavState, initial_state
from mario_fg.geometry import heading, rot_z, wxyz_from_rotation
from mario_fg.nets.features import AIRIO_STEP, RATE_HZ, Streams, recording_streams, window
from mario_fg.nets.models import SENSOR_SETS
from mario_fg.nets.registry import load_checkpoint, load_model, model_config

WINDOW = {"tlio": 200, "eqnio": 200, "ronin": 200, "airio": 1000}
"""Input window length (samples at 200 Hz) of each backbone."""
TEST_ORIENTATIONS: tuple[str, ...] = ("imu", "orient", "gyro")
"""Test-time attitude sources (never ground truth)."""
RONIN_STRIDE = 20
AIRIO_OUTPUTS = 112
BATCH = 64


@torch.no_grad()
def run_windows(
    model: torch.nn.Module, st: Streams, arch: str, sensors: str, starts: list[int], length: int, remove_gravity: bool
) -> dict[str, np.ndarray]:
    """The model's outputs (mean, and logstd and EqNIO's yaw where it has them; float32 numpy) for
    every window start, batched."""
    keys = SENSOR_SETS[sensors]
    outs: dict[str, list[np.ndarray]] = {}
    for i in range(0, len(starts), BATCH):
        x = window(st, arch, np.asarray(starts[i : i + BATCH]), length, remove_gravity, targets=False)[0]
        out = model({k: torch.from_numpy(x[k]) for k in keys})
        for name in ("mean", "logstd", "yaw"):
            if name in out:
                outs.setdefault(name, []).append(out[name].numpy())
    return {k: np.concatenate(v) for k, v in outs.items()}


def integrate(
    model: torch.nn.Module, st: Streams, arch: str, sensors: str, remove_gravity: bool = True, p0: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(sample indices, positions in W there) from the network's outputs, starting at ``p0``."""
    n = len(st)
    if n < WINDOW[arch] + 1:
        raise InputError(f"recording has {n / RATE_HZ:.2f} s on the 200 Hz grid; {arch} needs more than {WINDOW[arch] / RATE_HZ:.0f} s")
    if arch in ("tlio", "eqnio"):
        starts = list(range(1, n - 199, 200))
        d = run_windows(model, st, arch, sensors, starts, 200, remove_gravity)["mean"]
        ref = np.array(starts) - 1
        steps = np.einsum("kij,kj->ki", rot_z(heading(st.R[ref])), d)
        idx = np.append(ref, ref[-1] + 200)
    elif arch == "ronin":
        starts = list(range(0, n - 199, RONIN_STRIDE))
        v = run_windows(model, st, arch, sensors, starts, 200, remove_gravity)["mean"]
        idx = np.array(starts) + 199
        steps = np.einsum("kij,kj->ki", rot_z(heading(st.R[idx])), v)[:-1] * RONIN_STRIDE / RATE_HZ
    else:
        starts = list(range(0, n - 999, AIRIO_OUTPUTS * AIRIO_STEP))
        v = run_windows(model, st, arch, sensors, starts, 1000, remove_gravity)["mean"].reshape(-1, 3)
        idx = (np.array(starts)[:, None] + AIRIO_STEP * np.arange(AIRIO_OUTPUTS)[None]).reshape(-1)
        steps = np.einsum("kij,kj->ki", st.R[idx], v)[:-1] * AIRIO_STEP / RATE_HZ
    origin = st.p[idx[0]] if p0 is None else p0
    p = origin + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    return idx, p


def network_trajectory(rec: Recording, model_name: str, orientation: str = "orient", start: NavState | None = None) -> Trajectory:
    """Trajectory of ``rec`` from the shipped (or checkpointed) model ``model_name``.

    ``orientation``: ``orient`` (needs the magnetometer), ``imu`` (gyro + accelerometer) or
    ``gyro``. Poses are at the network's output times; positions start at ``start`` (default
    :func:`initial_state`).
    """
    if orientation not in ("orient", "imu", "gyro"):
        raise ValueError(f"test-time orientation must be 'orient', 'imu' or 'gyro', got {orientation!r}")
    if orientation == "orient" and rec.mag is None:
        raise InputError("recording has no magnetometer: use orientation 'imu' or 'gyro'")
    ckpt = load_checkpoint(model_name)
    cfg = ckpt["config"]
    arch, sensors = model_config(ckpt).arch, model_config(ckpt).sensors
    if arch == "posenet":
        raise ValueError("posenet predicts poses, not a trajectory; choose a backbone")
    start = initial_state(rec) if start is None else start
    st = recording_streams(rec, orientation, q0=start.q)
    t = common_span(rec)[0] + np.arange(len(st)) / RATE_HZ
    idx, p = integrate(load_model(model_name), st, arch, sensors, bool(cfg["data"]["remove_gravity"]), start.p)
    return Trajectory(t=t[idx], p=p, q=wxyz_from_rotation(Rotation.from_matrix(st.R[idx])))
