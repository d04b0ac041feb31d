"""Kinematic lower body: footstep plan, stance feet fixed in W, pelvis from the legs, leg IK.

Pipeline (all at the kinematic rate, vectorised over samples):

1. The schedule gives smoothed targets: travel speed, facing yaw rate, cadence.
   Integrating them gives the pelvis path (xy), facing yaw and path arclength ``s``.
2. Heel strikes happen at integer crossings of the gait phase (steps); each lands one foot
   where the pelvis path will be after ``MIDSTANCE`` of its stance (beside the path by half
   the step width, snapped to a stair tread on stairs) at the ground height there. While
   planted, the ball of the foot (SMPL ``foot`` joint) does not move; the heel rises about it
   in late stance. Swing feet follow minimum-jerk curves with clearance over the risers.
3. Pelvis height *follows from the legs*: for each planted foot, the height at which the
   hip is at the leg length given by a gait-phase knee-flexion curve (loading response);
   for a swing foot, full reach plus ``SWING_SLACK_M``. The pelvis follows a step-frequency
   oscillation under the lower envelope (grey erosion, then Gaussian smoothing) of the lower
   of the two. Sitting blends in a chair height with the pelvis moved back.
4. Two-link inverse kinematics (knee pointing forward) gives knees; segment frames give
   SMPL-style local joint rotations for the 9 joints, whose forward kinematics reproduce the
   joint positions.

Frames: W (Z up). Joint rotations are SMPL-style: the canonical (rest) frame of every joint
is the CPF-like frame (+X left, +Y up, +Z forward) with legs pointing down (-Y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, grey_erosion

from mario_fg.sim.activities import ACTIVITY_NAMES, GAIT_ACTIVITIES, Segment
from mario_fg.sim.ground import GroundPiece, GroundProfile
from mario_fg.sim.person import Subject
from mario_fg.sim.trajectory import cpf_rotation

LEFT, RIGHT = 0, 1

WALK_DUTY = 0.58
"""Fraction of a stride each foot is planted when walking (jogging: 0.38)."""
MIDSTANCE = 0.4
"""A foot lands where the pelvis path will be after this fraction of its stance."""
HEEL_RISE_RAD = np.deg2rad(40.0)
"""Foot pitch (heel up, rotating about the ball of the foot) reached at lift-off."""
HEEL_RISE_FRACTION = 0.55
HEEL_RISE_MAX_S = 0.4
"""The heel rises over the last ``HEEL_RISE_FRACTION`` of stance, at most this long (s)."""
EROSION_S = 0.3
SMOOTH_S = 0.06
"""Pelvis height: lower envelope (grey erosion) window and Gaussian smoothing sigma (s)."""
SWING_SLACK_M = 0.04
"""A swing foot may fall this short of its target (m) before it lowers the pelvis."""
BOB_AMPLITUDE_M = 0.025
"""Pelvis vertical oscillation amplitude at 1.3 m/s (m)."""


@dataclass
class Footstep:
    """A foot planted on the ground: ankle position (3,) in W, yaw rad, arclength s m."""

    side: int
    t_land: float
    t_lift: float
    ankle: np.ndarray
    yaw: float
    s: float
    ground: float


@dataclass
class LowerBodyMotion:
    """Lower body and trunk at the kinematic rate.

    ``joints`` (N,9,3) positions in W; ``local_rot`` (N,9,3,3) SMPL-style local rotations;
    ``global_rot`` (N,9,3,3) joint frames in W; ``contact`` (N,2) bool planted (left, right);
    ``activity`` (N,) indices into ``ACTIVITY_NAMES``; ``facing`` (N,) rad; ``speed`` (N,)
    m/s; ``trunk_lean`` (N,) rad; ``sit`` (N,) sitting weight in [0, 1]; ``s`` (N,) m
    path arclength; ``ik_clamped`` number of samples where a leg had to be stretched.
    """

    t: np.ndarray
    joints: np.ndarray
    local_rot: np.ndarray
    global_rot: np.ndarray
    contact: np.ndarray
    activity: np.ndarray
    facing: np.ndarray
    speed: np.ndarray
    yaw_rate: np.ndarray
    trunk_lean: np.ndarray
    sit: np.ndarray
    s: np.ndarray
    footsteps: list[Footstep]
    ground: GroundProfile
    rest_offsets: np.ndarray
    ik_clamped: int

    @property
    def pelvis(self) -> np.ndarray:
        return self.joints[:, 0]


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _targets(segments: list[Segment], t: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample targets from the schedule (piecewise constant, sit weight min-jerk)."""
    n = len(t)
    out = {k: np.zeros(n) for k in ("speed", "yaw_rate", "cadence", "lateral", "sit", "duty", "lean", "gait")}
    out["activity"] = np.zeros(n, dtype=np.int64)
    start = 0.0
    for i, seg in enumerate(segments):
        end = start + seg.duration if i + 1 < len(segments) else np.inf
        m = (t >= start) & (t < end)
        out["activity"][m] = ACTIVITY_NAMES.index(seg.activity)
        out["speed"][m] = seg.speed
        out["yaw_rate"][m] = seg.turn / max(seg.duration, 1e-3)
        out["cadence"][m] = seg.cadence
        out["lateral"][m] = seg.lateral
        out["duty"][m] = 0.38 if seg.activity == "jog" else WALK_DUTY
        out["gait"][m] = 1.0 if seg.activity in GAIT_ACTIVITIES else 0.0
        u = (t[m] - start) / max(seg.duration, 1e-3)
        if seg.activity == "sit_down":
            out["sit"][m] = _min_jerk(u)
        elif seg.activity == "sit":
            out["sit"][m] = 1.0
        elif seg.activity == "stand_up":
            out["sit"][m] = 1.0 - _min_jerk(u)
        out["lean"][m] = {"stairs_up": 0.12, "ramp_up": 0.06, "jog": 0.12, "sit": 0.08}.get(seg.activity, 0.0)
        start = end
    return out


def _ground_profile(segments: list[Segment], t: np.ndarray, s: np.ndarray) -> GroundProfile:
    profile = GroundProfile()
    start = 0.0
    for seg in segments:
        end = start + seg.duration
        if seg.activity.startswith(("stairs", "ramp")):
            s0, s1 = np.interp([start, end], t, s)
            z0 = float(profile.height(s0))
            if seg.activity.startswith("stairs"):
                treads = int(np.floor((s1 - s0) / seg.tread))
                if treads > 0:
                    riser = seg.riser if seg.activity == "stairs_up" else -seg.riser
                    profile.add(GroundPiece("stairs", s0, z0, treads * seg.tread, riser, seg.tread, treads))
            elif s1 > s0:
                profile.add(GroundPiece("ramp", s0, z0, s1 - s0, slope=seg.slope))
        start = end
    return profile


class _Path:
    """Smoothed travel path of the pelvis (before sway and sitting offsets)."""

    def __init__(self, segments: list[Segment], t: np.ndarray, rate: float, yaw0: float):
        tg = _targets(segments, t)
        sig = 0.3 * rate
        self.activity = tg["activity"]
        self.speed = gaussian_filter1d(tg["speed"], sig, mode="nearest")
        self.yaw_rate = gaussian_filter1d(tg["yaw_rate"], sig, mode="nearest")
        self.cadence = gaussian_filter1d(np.maximum(tg["cadence"], 1.5), sig, mode="nearest")
        self.lateral = gaussian_filter1d(tg["lateral"], sig, mode="nearest")
        self.duty = tg["duty"]
        self.lean_target = gaussian_filter1d(tg["lean"], 0.5 * rate, mode="nearest")
        self.sit = tg["sit"]
        dt = 1.0 / rate
        self.facing = yaw0 + np.concatenate([[0.0], np.cumsum(self.yaw_rate[:-1]) * dt])
        travel = self.facing + self.lateral * (np.pi / 2)
        vel = self.speed[:, None] * np.stack([np.cos(travel), np.sin(travel)], axis=1)
        self.xy = np.vstack([[0.0, 0.0], np.cumsum(vel[:-1], axis=0) * dt])
        self.s = np.concatenate([[0.0], np.cumsum(self.speed[:-1]) * dt])
        self.gait = (tg["gait"] > 0) | (self.speed > 0.06) | (np.abs(self.yaw_rate) > 0.3)
        self.ground = _ground_profile(segments, t, self.s)


def _lateral_dir(yaw: np.ndarray | float) -> np.ndarray:
    """Unit vector to the left of heading ``yaw`` (xy)."""
    return np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)


def _plan_footsteps(path: _Path, t: np.ndarray, subject: Subject) -> tuple[list[Footstep], np.ndarray]:
    """Footsteps from gait-phase heel strikes (closing steps bring the feet together at
    stops) and the gait phase (N,) in steps (integer at heel strikes)."""
    rate = 1.0 / (t[1] - t[0])
    n = len(t)
    width = subject.hip_half_width + 0.01
    phase = np.cumsum(path.cadence * path.gait) / rate
    strikes = np.flatnonzero(np.diff(np.floor(phase)) > 0) + 1
    steps: list[Footstep] = []

    def place(side: int, t_land: float, t_mid: float) -> Footstep:
        k = min(int(round(t_mid * rate)), n - 1)
        s = path.ground.snap_to_tread(float(path.s[k]))
        xy = path.xy[k]
        if s != path.s[k]:
            xy = np.array([np.interp(s, path.s, path.xy[:, 0]), np.interp(s, path.s, path.xy[:, 1])])
        sign = 1.0 if side == LEFT else -1.0
        xy = xy + sign * width * _lateral_dir(path.facing[k])
        fwd = np.array([np.cos(path.facing[k]), np.sin(path.facing[k])])
        xy = xy + sign * subject.asymmetry * 0.5 * path.speed[k] / path.cadence[k] * fwd
        ground = float(path.ground.height(s))
        ankle = np.array([xy[0], xy[1], ground + subject.ankle_height])
        return Footstep(side, t_land, np.inf, ankle, float(path.facing[k]), s, ground)

    steps.append(place(LEFT, -np.inf, 0.0))
    steps.append(place(RIGHT, -np.inf, 0.0))
    side = LEFT
    last_strike_k = None
    for k in strikes:
        if last_strike_k is not None and not path.gait[last_strike_k:k].all():
            # the gait stopped in between: close with the other foot, then restart
            k_stop = last_strike_k + int(np.argmin(path.gait[last_strike_k:k]))
            t_close = min(t[last_strike_k] + 1.0 / path.cadence[last_strike_k], t[k_stop] + 0.3)
            if t_close < t[k] - 0.3:
                k_settle = min(k_stop + int(0.4 * rate), n - 1)
                steps.append(place(1 - side, t_close, t[k_settle]))
                side = 1 - side
        side = 1 - side
        T = 1.0 / path.cadence[k]
        steps.append(place(side, t[k], min(t[k] + 2.0 * MIDSTANCE * path.duty[k] * T, t[-1])))
        last_strike_k = k
    if last_strike_k is not None and not path.gait[last_strike_k:].all():
        k_stop = last_strike_k + int(np.argmin(path.gait[last_strike_k:]))
        t_close = min(t[last_strike_k] + 1.0 / path.cadence[last_strike_k], t[k_stop] + 0.3)
        if t_close < t[-1]:
            steps.append(place(1 - side, t_close, t[min(k_stop + int(0.4 * rate), n - 1)]))
    # lift-off of each planted foot: its next landing minus the swing duration
    for i, st in enumerate(steps):
        nxt = next((s for s in steps[i + 1 :] if s.side == st.side), None)
        if nxt is not None:
            k = min(int(round(nxt.t_land * rate)), n - 1)
            swing = 2.0 * (1.0 - path.duty[k]) / path.cadence[k]
            st.t_lift = max(nxt.t_land - swing, st.t_land + 0.05, nxt.t_land - 1.2)
    return steps, phase


def _foot_rot(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    return cpf_rotation(yaw, pitch, np.zeros_like(yaw))


def _foot_tracks(steps: list[Footstep], t: np.ndarray, foot_bone: np.ndarray) -> dict[str, np.ndarray]:
    """Ankle positions (N,2,3), foot yaw and pitch (N,2), contact (N,2) and time since
    landing (N,2) from the footstep plan.

    While planted, the ball of the foot (SMPL ``foot`` joint) is fixed in W; in the last
    40 % of stance (at most 0.3 s) the heel rises, rotating the foot about it. Swing feet
    move on minimum-jerk curves with clearance over the step height.
    """
    n = len(t)
    ankle = np.zeros((n, 2, 3))
    yaw = np.zeros((n, 2))
    pitch = np.zeros((n, 2))
    contact = np.zeros((n, 2), dtype=bool)
    since = np.full((n, 2), 10.0)

    def ankle_from_toe(toe: np.ndarray, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        return toe - np.einsum("nij,j->ni", _foot_rot(y, p), foot_bone)

    for side in (LEFT, RIGHT):
        mine = [s for s in steps if s.side == side]
        for i, st in enumerate(mine):
            i0, i1 = np.searchsorted(t, [st.t_land, st.t_lift])
            planted = slice(i0, i1)
            toe = st.ankle + _foot_rot(np.array([st.yaw]), np.zeros(1))[0] @ foot_bone
            rise_len = (
                min(HEEL_RISE_MAX_S, HEEL_RISE_FRACTION * (st.t_lift - max(st.t_land, t[0])))
                if np.isfinite(st.t_lift)
                else 0.0
            )
            if rise_len > 0:
                p_pl = HEEL_RISE_RAD * _min_jerk(1.0 - (st.t_lift - t[planted]) / rise_len)
            else:
                p_pl = np.zeros(i1 - i0)
            yaw[planted, side] = st.yaw
            pitch[planted, side] = p_pl
            ankle[planted, side] = ankle_from_toe(toe, np.full(len(p_pl), st.yaw), p_pl)
            contact[planted, side] = True
            since[planted, side] = t[planted] - st.t_land
            if i + 1 < len(mine):
                nx = mine[i + 1]
                sw = slice(i1, np.searchsorted(t, nx.t_land))
                u = (t[sw] - st.t_lift) / (nx.t_land - st.t_lift)
                m = _min_jerk(u)[:, None]
                p0 = HEEL_RISE_RAD if rise_len > 0 else 0.0
                start = ankle_from_toe(toe, np.array([st.yaw]), np.array([p0]))[0]
                dz = nx.ankle[2] - start[2]
                clearance = 0.04 + 0.8 * max(dz + 0.05, 0.0) + 0.3 * max(-dz, 0.0)
                bump = 16.0 * u * u * (1.0 - u) ** 2
                ankle[sw, side] = start + m * (nx.ankle - start)
                ankle[sw, side, 2] += clearance * bump
                dyaw = (nx.yaw - st.yaw + np.pi) % (2 * np.pi) - np.pi
                yaw[sw, side] = st.yaw + m[:, 0] * dyaw
                pitch[sw, side] = p0 * (1.0 - m[:, 0]) + 0.3 * np.sin(np.pi * u) * (1.0 - u)
    return {"ankle": ankle, "yaw": yaw, "pitch": pitch, "contact": contact, "since": since}


def _knee_flexion(since: np.ndarray, contact: np.ndarray, jog: np.ndarray) -> np.ndarray:
    """Prescribed knee flexion (rad) of each planted leg: 4 deg plus a loading-response bump
    (8 deg walking, 35 deg jogging) 0.12 s after landing; swing legs get 3 deg (only a
    reach limit for the pelvis height)."""
    load = np.deg2rad(np.where(jog[:, None], 35.0, 8.0)) * np.exp(-0.5 * ((since - 0.12) / 0.06) ** 2)
    return np.where(contact, np.deg2rad(4.0) + load, np.deg2rad(3.0))


def _pelvis_height_limit(
    ankle: np.ndarray, hip_rel: np.ndarray, pel_xy: np.ndarray, kappa: np.ndarray, l1: float, l2: float
) -> np.ndarray:
    """Per-leg pelvis height (N,2) at which hip-ankle distance equals the leg length with knee flexion ``kappa``."""
    d_leg = np.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * np.cos(kappa))
    horiz = np.linalg.norm(pel_xy[:, None, :] + hip_rel[:, :, :2] - ankle[:, :, :2], axis=2)
    vert = np.sqrt(np.maximum(d_leg**2 - horiz**2, (0.3 * d_leg) ** 2))
    return ankle[:, :, 2] + vert - hip_rel[:, :, 2]


def _segment_frames(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(..., 3, 3) right-handed frames with columns (x, y, x cross y) from orthonormal x, y."""
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def simulate_lower_body(
    segments: list[Segment], subject: Subject, rate: float, duration: float, yaw0: float = 0.0
) -> LowerBodyMotion:
    """Lower-body motion for the schedule at ``rate`` Hz over ``duration`` s.

    The last activity is planned on past the end, so feet planted at the end behave as
    they would mid-recording.
    """
    # plan 2 s beyond the end, so the last planted feet still lift off on time
    n_out = int(round(duration * rate)) + 1
    n = n_out + int(round(2.0 * rate))
    t = np.arange(n) / rate
    path = _Path(segments, t, rate, yaw0)
    steps, phase = _plan_footsteps(path, t, subject)
    foot_bone = np.array([0.0, -subject.ankle_height, 0.55 * subject.foot_length])
    ft = _foot_tracks(steps, t, foot_bone)
    jog = path.activity == ACTIVITY_NAMES.index("jog")
    l1, l2 = subject.thigh, subject.shank

    # pelvis: yaw rotation with the legs (left foot ahead -> left hip ahead), sway over stance
    fwd2 = np.stack([np.cos(path.facing), np.sin(path.facing)], axis=1)
    left2 = _lateral_dir(path.facing)
    ahead = np.sum((ft["ankle"][:, LEFT, :2] - ft["ankle"][:, RIGHT, :2]) * fwd2, axis=1)
    pel_yaw = path.facing - 0.12 * gaussian_filter1d(ahead, 0.03 * rate)
    w = gaussian_filter1d(ft["contact"].astype(float), 0.08 * rate, axis=0) + 1e-3
    support = np.sum(w[:, :, None] * ft["ankle"][:, :, :2], axis=1) / np.sum(w, axis=1)[:, None]
    sway = 0.35 * np.sum((support - path.xy) * left2, axis=1)
    sit_back = path.sit * 0.9 * l1
    pel_xy = path.xy + sway[:, None] * left2 - sit_back[:, None] * fwd2
    pel_tilt = np.deg2rad(8.0) + 0.03 * path.speed
    R_pel = cpf_rotation(pel_yaw, pel_tilt, np.zeros(n))
    hip_off = np.array(
        [
            [subject.hip_half_width, -subject.pelvis_above_hip, 0.0],
            [-subject.hip_half_width, -subject.pelvis_above_hip, 0.0],
        ]
    )
    hip_rel = np.einsum("nij,kj->nki", R_pel, hip_off)  # (N,2,3)

    kappa = _knee_flexion(ft["since"], ft["contact"], jog)
    limits = _pelvis_height_limit(ft["ankle"], hip_rel, pel_xy, kappa, l1, l2)
    h_leg = np.min(np.where(ft["contact"], limits, limits + SWING_SLACK_M), axis=1)
    ground_mid = np.mean(ft["ankle"][:, :, 2], axis=1) - subject.ankle_height
    h_sit = ground_mid + subject.ankle_height + 0.95 * l2 + subject.pelvis_above_hip
    h = (1.0 - path.sit) * h_leg + path.sit * np.minimum(h_sit, h_leg)
    # knee and spine compliance smooth the pendulum arcs; planted legs must still reach
    reach = _pelvis_height_limit(ft["ankle"], hip_rel, pel_xy, np.full((n, 2), np.deg2rad(5.0)), l1, l2)
    reach = np.min(np.where(ft["contact"], reach, np.inf), axis=1)
    # pelvis vertical oscillation at the step frequency (walking: highest at mid-stance,
    # jogging: lowest), under the lower envelope that keeps the planted legs reachable
    amp = BOB_AMPLITUDE_M * gaussian_filter1d(
        np.clip(path.speed / 1.3, 0.0, 1.2) * np.where(jog, -1.0, 1.0), 0.2 * rate
    )
    trough = (2.0 * path.duty - 1.0) / 2.0
    osc = -amp * np.cos(2.0 * np.pi * (phase - trough))
    env = grey_erosion(h - osc, size=int(EROSION_S * rate) | 1, mode="nearest")
    pel_z = np.minimum(gaussian_filter1d(env, SMOOTH_S * rate, mode="nearest") - 0.003 + osc, reach - 0.002)
    pelvis = np.column_stack([pel_xy, pel_z])

    # two-link IK per leg, knees towards the pelvis forward direction
    hips = pelvis[:, None, :] + hip_rel
    fwd3 = np.column_stack([np.cos(pel_yaw), np.sin(pel_yaw), np.zeros(n)])
    vec = ft["ankle"] - hips
    dist = np.linalg.norm(vec, axis=2)
    dmax = 0.9995 * (l1 + l2)
    clamped = dist > dmax
    dist_c = np.minimum(dist, dmax)
    u = vec / dist[:, :, None]
    ankles = hips + u * dist_c[:, :, None]
    cos_a = np.clip((l1 * l1 + dist_c**2 - l2 * l2) / (2.0 * l1 * dist_c), -1.0, 1.0)
    nvec = fwd3[:, None, :] - np.sum(fwd3[:, None, :] * u, axis=2, keepdims=True) * u
    nvec /= np.linalg.norm(nvec, axis=2, keepdims=True)
    knees = hips + l1 * (cos_a[:, :, None] * u + np.sqrt(1.0 - cos_a**2)[:, :, None] * nvec)

    # segment frames: x = knee axis (normal of the leg plane, to the left), y up the segment
    knee_axis = np.cross(nvec, u)
    knee_axis /= np.linalg.norm(knee_axis, axis=2, keepdims=True)
    G_thigh = _segment_frames(knee_axis, (hips - knees) / l1)
    G_shank = _segment_frames(knee_axis, (knees - ankles) / l2)
    G_foot = cpf_rotation(ft["yaw"], ft["pitch"], np.zeros_like(ft["yaw"]))
    toes = ankles + np.einsum("nkij,j->nki", G_foot, foot_bone)

    joints = np.empty((n, 9, 3))
    joints[:, 0] = pelvis
    for side, base in ((LEFT, 1), (RIGHT, 5)):
        joints[:, base] = hips[:, side]
        joints[:, base + 1] = knees[:, side]
        joints[:, base + 2] = ankles[:, side]
        joints[:, base + 3] = toes[:, side]
    G = np.empty((n, 9, 3, 3))
    G[:, 0] = R_pel
    for side, base in ((LEFT, 1), (RIGHT, 5)):
        G[:, base] = G_thigh[:, side]
        G[:, base + 1] = G_shank[:, side]
        G[:, base + 2] = G_foot[:, side]
        G[:, base + 3] = G_foot[:, side]
    parents = (-1, 0, 1, 2, 3, 0, 5, 6, 7)
    local = np.empty_like(G)
    local[:, 0] = G[:, 0]
    for j in range(1, 9):
        local[:, j] = np.swapaxes(G[:, parents[j]], -1, -2) @ G[:, j]
    rest = np.zeros((9, 3))
    rest[1], rest[5] = hip_off
    rest[2] = rest[6] = (0.0, -l1, 0.0)
    rest[3] = rest[7] = (0.0, -l2, 0.0)
    rest[4] = rest[8] = foot_bone

    lean = subject.trunk_lean + 0.04 * path.speed + path.lean_target + 0.45 * np.sin(np.pi * path.sit)
    k = slice(0, n_out)
    return LowerBodyMotion(
        t=t[k],
        joints=joints[k],
        local_rot=local[k],
        global_rot=G[k],
        contact=ft["contact"][k],
        activity=path.activity[k],
        facing=path.facing[k],
        speed=path.speed[k],
        yaw_rate=path.yaw_rate[k],
        trunk_lean=lean[k],
        sit=path.sit[k],
        s=path.s[k],
        footsteps=steps,
        ground=path.ground,
        rest_offsets=rest,
        ik_clamped=int((clamped & ft["contact"])[k].any(axis=1).sum()),
    )


def forward_kinematics(root_pos: np.ndarray, local_rot: np.ndarray, rest_offsets: np.ndarray) -> np.ndarray:
    """Joint positions (N,9,3) in W from the pelvis position (N,3), local rotations
    (N,9,3,3) and rest offsets (9,3) of each joint from its parent (SMPL-style FK)."""
    parents = (-1, 0, 1, 2, 3, 0, 5, 6, 7)
    n = len(root_pos)
    G = np.empty((n, 9, 3, 3))
    P = np.empty((n, 9, 3))
    G[:, 0] = local_rot[:, 0]
    P[:, 0] = root_pos
    for j in range(1, 9):
        p = parents[j]
        G[:, j] = G[:, p] @ local_rot[:, j]
        P[:, j] = P[:, p] + G[:, p] @ rest_offsets[j]
    return P
