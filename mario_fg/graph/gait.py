"""PoseNet gait cues as graph factors: zero velocity when the legs are still, and head velocity
from stance-leg kinematics.

The frozen ``posenet`` runs on the head IMU with the estimated attitude (its up vector; never
ground truth) and predicts, per 200 Hz sample t, the foot (SMPL ``foot`` joint, the ball of
the foot) positions P_f(t) relative to the device in the device's heading frame H(t) (m).
Their velocity relative to the device, in H(t), is u_f = dP_f/dt + theta' e_z x P_f (m/s;
theta' the heading rate of the estimated attitude). A planted foot is fixed in W, so the
device velocity is v_H = -u_stance: the head velocity follows from the predicted leg without
a head-pelvis model, because the positions are device-relative.

The gait PoseNet (``ModelConfig.posenet_arch = "gait"``) predicts u_f and each foot's contact
probability directly (heads supervised with the true foot velocities and contacts): its u_f is
used instead of the derivative, and the stance foot is the one with the higher contact
probability. With the first PoseNet (v1) both come from the positions as below.

* stance foot: the foot moving backward fastest relative to the head (min forward u_f,x);
* still: both feet slower than ``still_speed_max`` relative to the head over ``still_window_s``,
  and the head IMU agreeing (``imu_quiet``: spreads of the specific-force and rate norms over the
  same window under ``imu_still_accel_std`` / ``imu_still_gyro_std``, the pedestrian model's
  stillness thresholds) -> ``factors.zero_velocity_factor(V_k, zero_sigma)`` with a Cauchy kernel.
  Without the IMU check the v1 PoseNet called 20 % of one fresh person's walking still (57 % of its
  detections at > 0.3 m/s; seed 770021, +Pose 9.96 -> 29.1 m ATE), and a Cauchy kernel does not
  stop hundreds of consistent wrong zero-velocity factors;
* otherwise: ``factors.heading_velocity_factor(X_k, V_k, gain * (-u_stance), diag(sigma^2))``,
  Huber kernel, the variance inflated by the overlap factor max(1, tau x keyframe_hz). With the
  barometer in the graph its vertical component is left to it, as for every learned factor
  (``graph.learned.without_vertical``; ``ClassicalGraph.learned_vertical``).

Thresholds, gain, sigmas and tau come from ``weights/calibration.json`` (entry ``posenet-gait``,
fitted on the validation split by ``scripts/calibrate_learned.py``); ``GaitConfig`` holds the
uncalibrated fallbacks.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
from gtsam.symbol_shorthand import V, X

import factors
from mario_fg.data.recording import LOWER_BODY_JOINTS, Recording
from mario_fg.errors import InputError
from mario_fg.geometry import heading
from mario_fg.graph.builder import ClassicalGraph
from mario_fg.graph.learned import CALIBRATION_FILE, calibration_entry, keyframe_samples, without_vertical
from mario_fg.nets.features import RATE_HZ, Streams, pose_targets, window
from mario_fg.nets.models import PoseNet
from mario_fg.nets.registry import list_models, load_model
from mario_fg.sensors import SENSOR_SETS, gait_cues

GAIT_SENSOR_SETS = tuple(s for s in SENSOR_SETS if gait_cues(s))
"""Sensor sets whose graph-fused / hybrid graphs get the gait cues."""
CALIBRATION_NAME = "posenet-gait"
FEET = (LOWER_BODY_JOINTS.index("left_foot"), LOWER_BODY_JOINTS.index("right_foot"))
POSENET_WINDOWS = {"gait": (400, 100), "v1": (200, 50)}
"""Inference window and stride (samples) per PoseNet architecture (its training windows); every window
but the first keeps its last stride, so each output has seen at least window - stride samples."""
BATCH = 64


@dataclass
class GaitConfig:
    """Gait-cue parameters (m/s, s); defaults are the uncalibrated fallbacks. ``velocity_cue``
    False (the calibration found no skill) leaves the kinematic velocity factors out."""

    posenet: str = "posenet"
    diff_s: float = 0.05
    still_window_s: float = 0.5
    still_speed_max: float = 0.1
    zero_sigma: float = 0.1
    gain: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])
    sigma: list[float] = field(default_factory=lambda: [0.3, 0.3, 0.3])
    correlation_s: float = 0.5
    velocity_cue: bool = True
    imu_check: bool = True
    imu_still_accel_std: float = 0.3
    imu_still_gyro_std: float = 0.1

    @classmethod
    def calibrated(cls, path: Path = CALIBRATION_FILE) -> GaitConfig:
        """The ``posenet-gait`` entry of the calibration file (default: the shipped ``calibration.json``;
        fallback defaults with a warning)."""
        entry = calibration_entry(CALIBRATION_NAME, path) or {}
        return cls(**{f.name: entry[f.name] for f in fields(cls) if f.name in entry})


@dataclass
class GaitPrediction:
    """PoseNet over a whole recording (200 Hz): joint positions relative to the device in H(t) (N,9,3) m;
    with the gait PoseNet also foot contact probabilities (N,2) and foot velocities relative to the
    device in H(t) (N,2,3) m/s (None with the v1 PoseNet)."""

    joint_pos: np.ndarray
    contact: np.ndarray | None = None
    foot_vel: np.ndarray | None = None


@torch.no_grad()
def predict_gait(st: Streams, model_name: str = GaitConfig.posenet) -> GaitPrediction:
    """Run the shipped PoseNet ``model_name`` over the recording's streams (estimated attitude only)."""
    if model_name not in list_models():
        raise InputError(f"gait cues need the shipped model '{model_name}' (shipped: {', '.join(list_models())})")
    model = load_model(model_name)
    length, stride = POSENET_WINDOWS["gait" if isinstance(model, PoseNet) else "v1"]
    n = len(st)
    if n < length:
        raise InputError(f"recording has {n / RATE_HZ:.2f} s on the 200 Hz grid; gait cues need {length / RATE_HZ:.0f} s")
    starts = list(range(0, n - length + 1, stride))
    if starts[-1] != n - length:
        starts.append(n - length)
    outs: dict[str, np.ndarray] = {}
    for b in range(0, len(starts), BATCH):
        chunk = starts[b : b + BATCH]
        x = torch.from_numpy(window(st, "posenet", np.asarray(chunk), length, targets=False)[0]["pose"])
        pred = {k: (torch.sigmoid(v) if k == "contact" else v).numpy() for k, v in model({"pose": x}, rotations=False).items()}
        for k, v in pred.items():
            outs.setdefault(k, np.zeros((n,) + v.shape[2:]))
        for i, s in enumerate(chunk):
            keep = 0 if s == 0 else length - stride
            for k, v in pred.items():
                outs[k][s + keep : s + length] = v[i, keep:]
    return GaitPrediction(joint_pos=outs["pos"], contact=outs.get("contact"), foot_vel=outs.get("foot_vel"))


def predict_joint_positions(st: Streams, model_name: str = GaitConfig.posenet) -> np.ndarray:
    """PoseNet joint positions (N,9,3) relative to the device in H(t), m, over the whole recording."""
    return predict_gait(st, model_name).joint_pos


def true_joint_positions(st: Streams) -> np.ndarray:
    """Ground-truth joint positions (N,9,3) in PoseNet's target frame (tests, calibration)."""
    return pose_targets(st, np.arange(len(st)))[0]


def foot_velocities(joint_pos_H: np.ndarray, R: np.ndarray, diff_s: float = GaitConfig.diff_s) -> np.ndarray:
    """u_f (N,2,3): each foot's velocity relative to the device, in H(t), m/s (see module docstring).

    ``joint_pos_H`` (N,9,3) device-relative in H(t); ``R`` (N,3,3) the attitude giving theta(t).
    Derivatives are central differences over ``diff_s``.
    """
    P = joint_pos_H[:, FEET, :]
    theta = np.unwrap(heading(R))
    h = max(int(round(0.5 * diff_s * RATE_HZ)), 1)
    dP, dtheta = _central(P, h), _central(theta, h)
    rot = np.stack([-P[..., 1], P[..., 0], np.zeros_like(P[..., 0])], axis=-1)
    return dP + dtheta[:, None, None] * rot


def _central(x: np.ndarray, h: int) -> np.ndarray:
    """(x[t+h] - x[t-h]) / (2h dt) per sample, shortened at the ends (at least 2 samples)."""
    idx = np.arange(len(x))
    hi, lo = np.minimum(idx + h, len(x) - 1), np.maximum(idx - h, 0)
    return (x[hi] - x[lo]) / ((hi - lo) / RATE_HZ).reshape((-1,) + (1,) * (x.ndim - 1))


@dataclass
class GaitCues:
    """Per 200 Hz sample: stance foot (0 left, 1 right), fastest foot speed relative to the head
    over the still window (m/s), still flag, kinematic velocity in H (m/s)."""

    stance: np.ndarray
    fastest: np.ndarray
    still: np.ndarray
    velocity_H: np.ndarray


def gait_cues(
    joint_pos_H: np.ndarray, R: np.ndarray, config: GaitConfig, contact: np.ndarray | None = None, foot_vel: np.ndarray | None = None
) -> GaitCues:
    """Stance foot, stillness and v_H = -u_stance from device-relative foot positions (module docstring);
    with the gait PoseNet's ``contact`` (N,2) probabilities and ``foot_vel`` (N,2,3) m/s, from those."""
    u = foot_velocities(joint_pos_H, R, config.diff_s) if foot_vel is None else foot_vel
    stance = np.argmin(u[:, :, 0], axis=1) if contact is None else np.argmax(contact, axis=1)
    fastest = window_max(np.linalg.norm(u, axis=2).max(axis=1), config.still_window_s)
    return GaitCues(stance=stance, fastest=fastest, still=fastest < config.still_speed_max, velocity_H=-u[np.arange(len(u)), stance])


def _centred_windows(x: np.ndarray, window_s: float) -> np.ndarray:
    """(N, W) views of ``x`` (200 Hz samples) over the centred window of ``window_s`` seconds (edges padded)."""
    half = max(int(round(0.5 * window_s * RATE_HZ)), 1)
    return np.lib.stride_tricks.sliding_window_view(np.pad(x, half, mode="edge"), 2 * half + 1)


def window_max(x: np.ndarray, window_s: float) -> np.ndarray:
    """Maximum of ``x`` (200 Hz samples) over the centred window of ``window_s`` seconds."""
    return _centred_windows(x, window_s).max(axis=1)


def imu_quiet(st: Streams, config: GaitConfig) -> np.ndarray:
    """(N,) True where the head IMU is quiet over the centred ``still_window_s``: the std of the
    specific-force norm (m/s^2) and of the rate norm (rad/s) under the config's thresholds."""
    accel = _centred_windows(np.linalg.norm(st.accel, axis=1), config.still_window_s).std(axis=1)
    gyro = _centred_windows(np.linalg.norm(st.gyro, axis=1), config.still_window_s).std(axis=1)
    return (accel < config.imu_still_accel_std) & (gyro < config.imu_still_gyro_std)


def posenet_cues(st: Streams, config: GaitConfig) -> GaitCues:
    """The gait cues of ``config.posenet`` on the recording's streams (its heads where it has them);
    stillness also needs a quiet head IMU with ``config.imu_check``."""
    pred = predict_gait(st, config.posenet)
    cues = gait_cues(pred.joint_pos, st.R, config, pred.contact, pred.foot_vel)
    if config.imu_check:
        cues.still &= imu_quiet(st, config)
    return cues


def velocity_cue_covariance(config: GaitConfig, keyframe_hz: float, vertical: bool) -> np.ndarray:
    """(3,3) covariance (m/s)^2 in H of the stance-kinematics velocity factor: diag(sigma^2) times the
    overlap factor max(1, tau x keyframe_hz); without ``vertical`` (a barometer in the graph) its
    vertical component made uninformative (``graph.learned.without_vertical``)."""
    cov = np.diag(np.square(config.sigma)) * max(1.0, config.correlation_s * keyframe_hz)
    return cov if vertical else without_vertical(cov[None], np.array([[0.0, 0.0, 1.0]]))[0]


def add_gait_factors(
    cg: ClassicalGraph, rec: Recording, st: Streams, config: GaitConfig | None = None, calibration_file: Path = CALIBRATION_FILE
) -> tuple[int, int]:
    """Add a zero-velocity or stance-kinematics velocity factor at every keyframe on the grid;
    returns (zero-velocity, velocity) factor counts. Without ``config``, the calibrated one of ``calibration_file``."""
    config = GaitConfig.calibrated(calibration_file) if config is None else config
    cues = posenet_cues(st, config)
    ends = keyframe_samples(cg.kf_t, rec)
    cov = velocity_cue_covariance(config, float(1.0 / np.median(np.diff(cg.kf_t))), cg.learned_vertical)
    counts = [0, 0]
    for k, e in enumerate(ends):
        if not 0 <= e < len(st):
            continue
        if cues.still[e]:
            cg.keyframe_factors[k].append(cg.graph.size())
            cg.graph.add(factors.zero_velocity_factor(V(k), config.zero_sigma, robust="cauchy"))
            counts[0] += 1
        elif config.velocity_cue:
            v_hat = np.asarray(config.gain) * cues.velocity_H[e]
            cg.keyframe_factors[k].append(cg.batches.heading_velocity(cg.graph, X(k), V(k), v_hat, cov, robust="huber"))
            counts[1] += 1
    return counts[0], counts[1]
