"""The classical factor graph of a recording: IMU preintegration plus analytic aux factors.

States at keyframes k (``keyframe_hz``, placed on primary-IMU samples): X_k (Pose3 of B in
W), V_k (velocity in W), B_k (bias of IMU 1), and with the secondary IMU B2_k; with the
barometer a random-walk altitude bias b_k; with the magnetometer one azimuth of magnetic
north psi0 (the world's yaw is fixed by the prior on X_0). With ``GraphConfig.bias_node_s`` and
the magnetometer the IMU biases are states only at bias nodes, every that many seconds (:func:`bias_keyframes`).

Factors: ``CombinedImuFactor`` per IMU between keyframes (with bias nodes: ``ImuFactor`` on the
interval's node bias and a bias random-walk ``BetweenFactorConstantBias`` between nodes), on measurements moved to the body
origin first (``preprocess.lever_arm``: GTSAM's ``body_P_sensor`` omits the alpha x r term);
barometric altitude (``factors.baro_pressure_factor``, mean pressure over the keyframe
interval); magnetometer field heading (``factors.mag_field.mag_field_heading_factor``)
with a hard-iron offset state (prior ``hard_iron_sigma_ut``), Cauchy kernel, gross outliers
gated on the raw field norm; optionally zero velocity where a classical stillness detector
fires; with ``pedestrian`` the analytic pedestrian model (``graph.pedestrian``: step
displacements and stillness); priors on the first state.

Fault protections (``graph.gating``, switches in ``GraphConfig``, docs/robustness.md): the
magnetometer field gate (norm and dip), the baro step test (the bias random walk widened at
a step), the two-IMU bias-jump test (the gyro or accelerometer bias random walk that jumped widened there, on both IMUs), gap bridging
(uniform keyframes and unknown-motion noise over IMU dropouts, no baro factor without baro
samples) and the IMU2 clock search range.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, V, X

import factors
from factors.batched import FactorBatches
from mario_fg.data.recording import BaroStream, ImuStream, Recording
from mario_fg.estimate.strapdown import NavState
from mario_fg.geometry import cross, rotation_from_wxyz
from mario_fg.graph import gating
from mario_fg.graph.attitude import attitude_prior_factors
from mario_fg.graph.config import DEFAULT_IMU_NOISE, GraphConfig
from mario_fg.graph.pedestrian import PedestrianWindows, add_pedestrian_factors, pedestrian_windows, quiet_intervals, with_stairs
from mario_fg.preprocess.baro import altitude_to_pressure
from mario_fg.preprocess.lever_arm import body_origin_memo, imu_at_body_origin
from mario_fg.preprocess.time_offset import estimate_time_offset, shifted

PSI0_KEY = gtsam.symbol("m", 0)
HARD_IRON_KEY = gtsam.symbol("i", 0)
GRAVITY = 9.81


def baro_bias_key(k: int) -> int:
    """Key of the barometric altitude bias at keyframe k (letter 'h'; 'b'/'c' are IMU biases)."""
    return gtsam.symbol("h", k)


def bias_walk_densities(imu: ImuStream, scale: float, config: GraphConfig) -> tuple[float, float]:
    """Random-walk densities of the accelerometer bias (m/s^2/sqrt(s)) and the gyro bias
    (rad/s/sqrt(s)) of ``imu``: its noise spec (or defaults) x ``scale``, the accelerometer's x
    ``config.accel_noise_factor`` more, the gyro's x ``config.gyro_bias_walk_factor``."""
    noise = imu.noise or DEFAULT_IMU_NOISE
    accel = scale * config.accel_noise_factor * noise.accel_bias_random_walk
    return accel, scale * config.gyro_bias_walk_factor * noise.gyro_bias_random_walk


def imu_params(imu: ImuStream, scale: float, config: GraphConfig) -> gtsam.PreintegrationCombinedParams:
    """Preintegration parameters (body-origin measurements): the stream's noise spec (or defaults) x ``scale``,
    the accelerometer's x ``config.accel_noise_factor`` more, the bias walks of :func:`bias_walk_densities`."""
    noise = imu.noise or DEFAULT_IMU_NOISE
    s, a = scale, scale * config.accel_noise_factor
    accel_walk, gyro_walk = bias_walk_densities(imu, scale, config)
    p = gtsam.PreintegrationCombinedParams.MakeSharedU(GRAVITY)
    p.setGyroscopeCovariance((s * noise.gyro_noise_density) ** 2 * np.eye(3))
    p.setAccelerometerCovariance((a * noise.accel_noise_density) ** 2 * np.eye(3))
    p.setBiasOmegaCovariance(gyro_walk**2 * np.eye(3))
    p.setBiasAccCovariance(accel_walk**2 * np.eye(3))
    p.setIntegrationCovariance(config.integration_sigma**2 * np.eye(3))
    return p


def uses_bias_nodes(config: GraphConfig, has_mag: bool) -> bool:
    """Whether a graph's IMU biases are bias-node states (``config.bias_node_s``), which only a
    graph with the magnetometer, a heading sensor, gets (``GraphConfig`` says why)."""
    return config.bias_node_s is not None and has_mag


def bias_keyframes(n: int, config: GraphConfig, has_mag: bool = True) -> np.ndarray:
    """For each of ``n`` keyframes, the keyframe whose IMU-bias states (B, C) it uses: the start of
    its bias node (every ``config.bias_node_s`` s) where :func:`uses_bias_nodes`, else itself."""
    k = np.arange(n)
    if not uses_bias_nodes(config, has_mag):
        return k
    per = max(int(round(config.bias_node_s * config.keyframe_hz)), 1)
    return k - k % per


def interval_pieces(t: np.ndarray, x: np.ndarray, kf_t: np.ndarray, per: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piecewise-constant measurements covering every keyframe interval [kf_t[k], kf_t[k+1]).

    The intervals are cut at every sample time ``t``; each piece gets the linear interpolation of
    ``x`` (N,C) at its midpoint (for whole sample intervals: the mean of the two end samples), a
    second-order rule that removes the O(dt) bias of holding the first sample. With ``per`` > 1
    each interval's consecutive pieces are merged in groups of ``per``: the duration-weighted mean
    value over their summed duration, so each group's integral is kept exactly (lost is only the
    rotation within a group acting on the specific force, second order in its length).
    Returns the pieces' values (P,C), durations (P,) s and the end index of each interval's pieces (K-1,).
    """
    inside = t[(t > kf_t[0]) & (t < kf_t[-1])]
    cuts = np.unique(np.concatenate([kf_t, inside]))
    mid = 0.5 * (cuts[:-1] + cuts[1:])
    values = np.column_stack([np.interp(mid, t, x[:, c]) for c in range(x.shape[1])])
    dt = np.diff(cuts)
    interval = np.searchsorted(kf_t, mid, side="right") - 1
    if per > 1:  # the duration-weighted mean of each group keeps its integral exactly
        rank = (np.arange(len(mid)) - np.searchsorted(interval, interval, side="left")) // per
        starts = np.flatnonzero(np.r_[True, (np.diff(interval) != 0) | (np.diff(rank) != 0)])
        total = np.add.reduceat(dt, starts)
        values = np.add.reduceat(values * dt[:, None], starts, axis=0) / total[:, None]
        dt, interval = total, interval[starts]
    return values, dt, np.searchsorted(interval, np.arange(len(kf_t) - 1), side="right")


@dataclass
class Preintegrated:
    """Preintegrated measurements of one IMU for every keyframe interval (combined with the bias
    walk, or without it where the biases are bias-node states), and its bias-walk densities
    (:func:`bias_walk_densities`)."""

    pims: list[gtsam.PreintegratedCombinedMeasurements | gtsam.PreintegratedImuMeasurements]
    params: gtsam.PreintegrationCombinedParams
    bias_walk: tuple[float, float] = (0.0, 0.0)


def widened_params(
    imu: ImuStream, scale: float, config: GraphConfig, dt: float, gap: bool, gyro_jump: bool, accel_jump: bool
) -> gtsam.PreintegrationCombinedParams:
    """Parameters of one interval of ``dt`` s: unknown-motion noise over a gap, a gyro / accelerometer bias jump's random walk."""
    p = imu_params(imu, scale, config)
    if gap:
        p.setGyroscopeCovariance(config.gap_gyro_noise_density**2 * np.eye(3))
        p.setAccelerometerCovariance(config.gap_accel_noise_density**2 * np.eye(3))
    if gyro_jump:
        p.setBiasOmegaCovariance(config.bias_jump_gyro_sigma**2 / dt * np.eye(3))
    if accel_jump:
        p.setBiasAccCovariance(config.bias_jump_accel_sigma**2 / dt * np.eye(3))
    return p


def midpoint_specific_force(accel: np.ndarray, gyro: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Specific forces (N,3) of pieces of ``dt`` (N,) s turned by half their rotation, Exp(w dt / 2) f.

    GTSAM's preintegration applies each piece's specific force at the rotation of the piece's
    start (first order in w dt: on a noise-free 20-s walk 200-Hz pieces left 3.1 cm of horizontal
    error, 100-Hz ones 6.3 cm); turned to the piece's midpoint it is second order."""
    phi = 0.5 * gyro * dt[:, None]
    angle = np.linalg.norm(phi, axis=1, keepdims=True)
    s = np.where(angle > 1e-12, np.sin(angle) / np.maximum(angle, 1e-12), 1.0)
    c = np.where(angle > 1e-12, (1.0 - np.cos(angle)) / np.maximum(angle, 1e-12) ** 2, 0.5)
    turn = cross(phi, accel)
    return accel + s * turn + c * cross(phi, turn)


def preintegrate(
    imu: ImuStream, kf_t: np.ndarray, scale: float, config: GraphConfig, jumps: gating.BiasJumps | None = None, combined: bool = True
) -> Preintegrated:
    """Preintegrate ``imu`` (moved to the body origin) over each [kf_t[k], kf_t[k+1]), zero-bias linearisation.

    With ``config.preintegration_hz`` the sample pieces are merged to about that rate
    (:func:`interval_pieces`). With ``config.bridge_gaps`` intervals over a dropout get :func:`widened_params`, as do the
    intervals flagged in ``jumps`` (a detected gyro or accelerometer bias jump: only that
    sensor's bias random walk is widened). Not ``combined`` (bias nodes): the measurements are
    ``PreintegratedImuMeasurements`` and the bias walk, jumps included, is in :func:`bias_walk_factors`.
    """
    imu = imu_at_body_origin(imu)
    params = imu_params(imu, scale, config)
    gaps = gating.gap_intervals(imu.t, kf_t, config.gap_factor) if config.bridge_gaps else np.zeros(len(kf_t) - 1, dtype=bool)
    per = max(int(round(imu.rate_hz / config.preintegration_hz)), 1) if config.preintegration_hz else 1
    none = np.zeros(len(kf_t) - 1, dtype=bool)
    gyro_jumps, accel_jumps = (none, none) if jumps is None or not combined else (jumps.gyro, jumps.accel)
    walk = bias_walk_densities(imu, scale, config)
    if len(kf_t) < 2:
        return Preintegrated(pims=[], params=params, bias_walk=walk)
    zero = gtsam.imuBias.ConstantBias()
    measurements = gtsam.PreintegratedCombinedMeasurements if combined else gtsam.PreintegratedImuMeasurements
    meas, dt, ends = interval_pieces(imu.t, np.hstack([imu.accel, imu.gyro]), kf_t, per)
    accel = midpoint_specific_force(meas[:, :3], meas[:, 3:], dt)
    pims = []
    gyro, dts = meas[:, 3:], dt.tolist()
    for k, (a, b) in enumerate(zip(np.r_[0, ends[:-1]], ends)):
        special = gaps[k] or gyro_jumps[k] or accel_jumps[k]
        dt_k = float(kf_t[k + 1] - kf_t[k])
        p = widened_params(imu, scale, config, dt_k, gaps[k], gyro_jumps[k], accel_jumps[k]) if special else params
        pim = measurements(p, zero)
        integrate = pim.integrateMeasurement
        for f, w, d in zip(accel[a:b], gyro[a:b], dts[a:b]):
            integrate(f, w, d)
        pims.append(pim)
    return Preintegrated(pims=pims, params=params, bias_walk=walk)


def bias_walk_factors(
    bias_key, kf_t: np.ndarray, nodes: np.ndarray, walk: tuple[float, float], config: GraphConfig, jumps: gating.BiasJumps | None
) -> list[tuple[int, gtsam.NonlinearFactor]]:
    """(keyframe interval, factor): the bias random walk between consecutive bias nodes ``nodes``
    (their keyframe indices) as ``BetweenFactorConstantBias`` on ``bias_key(node)``, sigma
    density ``walk`` (accel, gyro) x sqrt(node spacing); where ``jumps`` flags an interval inside
    a node, that sensor's walk into the next node also gets ``config.bias_jump_*_sigma``. Each
    factor goes with the interval that ends at its later node."""
    out = []
    for a, b in zip(nodes[:-1], nodes[1:]):
        dt = float(kf_t[b] - kf_t[a])
        accel2, gyro2 = walk[0] ** 2 * dt, walk[1] ** 2 * dt
        if jumps is not None and jumps.accel[a:b].any():
            accel2 += config.bias_jump_accel_sigma**2
        if jumps is not None and jumps.gyro[a:b].any():
            gyro2 += config.bias_jump_gyro_sigma**2
        sigmas = np.sqrt(np.r_[[accel2] * 3, [gyro2] * 3])
        model = gtsam.noiseModel.Diagonal.Sigmas(sigmas)
        out.append((int(b) - 1, gtsam.BetweenFactorConstantBias(bias_key(int(a)), bias_key(int(b)), gtsam.imuBias.ConstantBias(), model)))
    return out


def detect_stillness(imu: ImuStream, kf_t: np.ndarray, config: GraphConfig) -> np.ndarray:
    """Boolean per keyframe interval: the head is still around its end keyframe.

    Over ``zupt_window_s`` centred on keyframe k + 1, the spread (norm of the per-axis
    standard deviations) of the angular rate and of the specific force must both stay below
    their thresholds. Spreads, not magnitudes, so that sensor biases do not matter.
    """
    half = 0.5 * config.zupt_window_s
    lo = np.searchsorted(imu.t, kf_t[1:] - half)
    hi = np.searchsorted(imu.t, kf_t[1:] + half)
    still = np.zeros(len(kf_t) - 1, dtype=bool)
    for k, (a, b) in enumerate(zip(lo, hi)):
        if b - a < 3:
            continue
        gyro_spread = np.linalg.norm(imu.gyro[a:b].std(axis=0))
        accel_spread = np.linalg.norm(imu.accel[a:b].std(axis=0))
        still[k] = gyro_spread < config.zupt_gyro_std_max and accel_spread < config.zupt_accel_std_max
    return still


@dataclass
class ClassicalGraph:
    """The assembled problem: factors, keyframe times, and which optional states exist."""

    graph: gtsam.NonlinearFactorGraph
    kf_t: np.ndarray
    imu1: Preintegrated
    imu2: Preintegrated | None
    imu2_offset_s: float
    has_baro: bool
    has_mag: bool
    interval_factors: list[list[int]] = field(default_factory=list)
    keyframe_factors: list[list[int]] = field(default_factory=list)
    stillness: np.ndarray | None = None
    baro_altitude: np.ndarray | None = None
    detections: dict[str, int] = field(default_factory=dict)
    """Fault protections that fired: counts of flagged intervals or rejected samples."""
    baro_walk: dict[int, int] = field(default_factory=dict)
    """Keyframe interval -> index of its baro-bias random-walk factor."""
    bias_keyframe: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Keyframe -> the keyframe whose IMU-bias states (B, C) it uses (:func:`bias_keyframes`)."""
    config: GraphConfig = field(default_factory=GraphConfig)
    """The configuration the graph was built with."""
    batches: FactorBatches = field(default_factory=FactorBatches)
    """The graph's custom factors by family, for the solver's batched linearisation (``factors.batched``)."""

    @property
    def learned_vertical(self) -> bool:
        """Whether learned factors added later keep their vertical component (``graph.learned``):
        without a barometer, or with ``config.learned_vertical_with_baro``."""
        return not self.has_baro or self.config.learned_vertical_with_baro


def keyframe_times(rec: Recording, hz: float) -> np.ndarray:
    """Keyframe times (s) on primary-IMU samples, every ~1/hz s, covering the recording."""
    t = rec.imu.t
    step = max(int(round(rec.imu.rate_hz / hz)), 1)
    idx = np.arange(0, len(t), step)
    return t[idx]


def _mag_gate(rec: Recording, config: GraphConfig) -> np.ndarray:
    """Samples whose raw field norm is within ``mag_max_norm_dev_frac`` of the median.

    Before the hard iron is known the norm varies with orientation by up to twice the offset,
    so this gate only removes gross disturbances; the Cauchy kernel handles the rest.
    """
    norm = np.linalg.norm(rec.mag.field, axis=1)
    ref = float(np.median(norm))
    return np.abs(norm - ref) <= config.mag_max_norm_dev_frac * ref


def build_graph(rec: Recording, start: NavState, config: GraphConfig, attitude_200hz: np.ndarray | None = None) -> ClassicalGraph:
    """Assemble the classical graph of ``rec`` starting from ``start`` (the first keyframe's state).

    ``attitude_200hz``: the orientation smoother's attitude on the network grid, when the caller
    has computed it already (the learned graphs), so the AHRS priors do not compute it again.
    Each IMU is moved to the body origin once (``lever_arm.body_origin_memo``).
    """
    with body_origin_memo():
        return _assemble(rec, start, config, attitude_200hz)


def _assemble(rec: Recording, start: NavState, config: GraphConfig, attitude_200hz: np.ndarray | None) -> ClassicalGraph:
    """:func:`build_graph`'s work."""
    kf_t = keyframe_times(rec, config.keyframe_hz)
    if config.bridge_gaps:
        kf_t = gating.fill_gaps(kf_t, config.keyframe_hz)
    n = len(kf_t)
    present = rec.streams()
    missing = sorted(s for s in config.sensors if s not in present)
    if missing:
        warnings.warn(f"recording has no {', '.join(missing)} stream: those factors are left out", stacklevel=2)
    use_imu2 = "imu2" in config.sensors and "imu2" in present
    use_baro = "baro" in config.sensors and "baro" in present
    use_mag = "mag" in config.sensors and "mag" in present
    g = gtsam.NonlinearFactorGraph()
    combined = not uses_bias_nodes(config, use_mag)
    offset = 0.0
    imu2 = None
    jumps = jumps1 = jumps2 = None
    if use_imu2:
        offset = estimate_time_offset(rec.imu, rec.imu2, config.imu2_max_offset_s) if config.align_imu2_clock else 0.0
        aligned = shifted(rec.imu2, offset)
        if config.bias_jump_test:
            jumps = gating.bias_jump_intervals(
                rec.imu, aligned, kf_t, config.bias_jump_k_sigma, config.bias_jump_min_gyro_rads, config.bias_jump_min_accel_mps2
            )
            jumps1, jumps2 = (
                gating.attribute_bias_jumps(rec.imu, aligned, rec.mag if use_mag else None, kf_t, jumps, config.bias_jump_attribution_window_s)
                if config.bias_jump_attribution_window_s
                else (jumps, jumps)
            )
        imu2 = preintegrate(aligned, kf_t, config.imu2_noise_scale, config, jumps2, combined)
    cg = ClassicalGraph(
        graph=g,
        kf_t=kf_t,
        imu1=preintegrate(rec.imu, kf_t, config.imu_noise_scale, config, jumps1, combined),
        imu2=imu2,
        imu2_offset_s=offset,
        has_baro=use_baro,
        has_mag=use_mag,
        config=config,
        bias_keyframe=bias_keyframes(n, config, use_mag),
    )
    cg.interval_factors = [[] for _ in range(n - 1)]
    cg.keyframe_factors = [[] for _ in range(n)]
    if jumps is not None:
        cg.detections["imu_gyro_bias_jump_intervals"] = int(jumps.gyro.sum())
        cg.detections["imu_accel_bias_jump_intervals"] = int(jumps.accel.sum())
        cg.detections["imu1_bias_jump_intervals"] = int(jumps1.any.sum())
        cg.detections["imu2_bias_jump_intervals"] = int(jumps2.any.sum())
    if config.bridge_gaps:
        cg.detections["imu_gap_intervals"] = int(gating.gap_intervals(rec.imu.t, kf_t, config.gap_factor).sum())

    def add(factor, bucket: list[int]) -> None:
        bucket.append(g.size())
        g.add(factor)

    pose0 = gtsam.Pose3(gtsam.Rot3(rotation_from_wxyz(start.q).as_matrix()), start.p)
    rs, ps = config.initial_pose_sigma
    rs = rs if start.rot_sigma is None else start.rot_sigma
    vs = config.initial_velocity_sigma if start.vel_sigma is None else start.vel_sigma
    add(gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Diagonal.Sigmas(np.r_[[rs] * 3, [ps] * 3])), cg.keyframe_factors[0])
    add(gtsam.PriorFactorVector(V(0), start.v, gtsam.noiseModel.Isotropic.Sigma(3, vs)), cg.keyframe_factors[0])
    bias_sigmas = np.r_[[config.initial_accel_bias_sigma] * 3, [config.initial_gyro_bias_sigma] * 3]
    bias_prior = gtsam.noiseModel.Diagonal.Sigmas(bias_sigmas)
    add(gtsam.PriorFactorConstantBias(B(0), gtsam.imuBias.ConstantBias(), bias_prior), cg.keyframe_factors[0])
    if use_imu2:
        add(gtsam.PriorFactorConstantBias(C(0), gtsam.imuBias.ConstantBias(), bias_prior), cg.keyframe_factors[0])
    _add_imu_factors(cg, config, jumps1, jumps2, add)
    if config.zupt:
        cg.stillness = detect_stillness(rec.imu, kf_t, config)
        for k in np.flatnonzero(cg.stillness):
            add(factors.zero_velocity_factor(V(int(k) + 1), config.zupt_sigma), cg.interval_factors[k])
    drift_test = use_baro and config.baro_drift_test
    pedestrian = config.pedestrian or drift_test
    up = gating.up_track(rec.imu) if pedestrian or (use_mag and config.mag_gate_field) else None  # one pass for both readers
    win = pedestrian_windows(rec.imu, kf_t, config, up=up) if pedestrian else None
    if use_baro:
        baro, drift = rec.baro, np.zeros(n - 1, dtype=bool)
        if drift_test:
            baro, _, drift = baro_without_drift(rec.baro, kf_t, win, config)
            cg.detections["baro_drift_intervals"] = int(drift.sum())
        if config.pedestrian:
            win = with_stairs(win, kf_t, baro, config)
    if config.pedestrian:
        cg.detections.update(add_pedestrian_factors(cg, win, config))
    if use_baro:
        _add_baro(baro, rec.imu, drift, cg, config, add)
    if use_mag:
        _add_mag(rec, cg, config, add, up)
    if config.attitude_prior and use_mag:
        for k, factor in attitude_prior_factors(
            rec, start, kf_t, config.attitude_prior_sigma_deg, config.attitude_prior_every_s, attitude_200hz
        ):
            add(factor, cg.keyframe_factors[k])
    return cg


def _keyframe_pressure(baro: BaroStream, kf_t: np.ndarray, keyframe_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean pressure (Pa) over each keyframe's 1/keyframe_hz window and whether it has samples."""
    half = 0.5 / keyframe_hz
    lo, hi = np.searchsorted(baro.t, kf_t - half), np.searchsorted(baro.t, kf_t + half)
    counts = hi - lo
    p0 = float(baro.pressure[0])  # sums of the offsets from it keep the cumulative sums small
    csum = np.concatenate([[0.0], np.cumsum(baro.pressure - p0)])
    mean = p0 + (csum[hi] - csum[lo]) / np.maximum(counts, 1)
    pressure = np.where(counts > 0, mean, np.interp(kf_t, baro.t, baro.pressure))
    return pressure, counts > 0


def baro_without_drift(baro: BaroStream, kf_t: np.ndarray, win: PedestrianWindows, config: GraphConfig) -> tuple[BaroStream, np.ndarray, np.ndarray]:
    """The baro drift test (``baro_drift_test``, every graph with the barometer) against the quiet
    windows ``win`` of the pedestrian model (primary IMU only; the model's factors need not be in the graph): (``baro`` with the drift removed, the drift (K,) m of apparent altitude
    at the keyframes ``kf_t``, the flagged keyframe intervals (K-1,)); ``gating.baro_drift_correction``."""
    flags = np.zeros(max(len(kf_t) - 1, 0), dtype=bool)
    if not (config.baro_drift_test and win.pairs):
        return baro, np.zeros(len(kf_t)), flags
    pressure, measured = _keyframe_pressure(baro, kf_t, config.keyframe_hz)
    altitude = factors.isa_altitude_from_pressure(pressure)
    quiet = quiet_intervals(win, len(kf_t) - 1)
    if config.bridge_gaps:
        quiet &= measured[1:] & measured[:-1]
    drift, flags = gating.baro_drift_correction(kf_t, altitude, quiet, config.baro_drift_window_s, config.baro_drift_min_rate_mps)
    if not flags.any():
        return baro, drift, flags
    altitude = factors.isa_altitude_from_pressure(baro.pressure) - np.interp(baro.t, kf_t, drift)
    return replace(baro, pressure=altitude_to_pressure(altitude)), drift, flags


def _add_imu_factors(cg: ClassicalGraph, config: GraphConfig, jumps1: gating.BiasJumps | None, jumps2: gating.BiasJumps | None, add) -> None:
    """The IMU factors of every keyframe interval, one chain per IMU (B: primary, C: second IMU)."""
    chains = [(B, cg.imu1, jumps1)] + ([(C, cg.imu2, jumps2)] if cg.imu2 is not None else [])
    n = len(cg.kf_t)
    nodes = uses_bias_nodes(config, cg.has_mag)
    for key, imu, jumps in chains:
        for k in range(n - 1):
            if nodes:
                factor = gtsam.ImuFactor(X(k), V(k), X(k + 1), V(k + 1), key(int(cg.bias_keyframe[k])), imu.pims[k])
            else:
                factor = gtsam.CombinedImuFactor(X(k), V(k), X(k + 1), V(k + 1), key(k), key(k + 1), imu.pims[k])
            add(factor, cg.interval_factors[k])
        if nodes:
            for k, factor in bias_walk_factors(key, cg.kf_t, np.unique(cg.bias_keyframe), imu.bias_walk, config, jumps):
                add(factor, cg.interval_factors[k])


def _add_baro(baro: BaroStream, imu: ImuStream, drift: np.ndarray, cg: ClassicalGraph, config: GraphConfig, add) -> None:
    """Barometric altitude factors at the keyframes and the baro-bias random walk (widened over
    the ``drift`` intervals and at pressure steps)."""
    kf_t = cg.kf_t
    pressure, measured = _keyframe_pressure(baro, kf_t, config.keyframe_hz)
    if not config.bridge_gaps:
        measured = np.ones(len(kf_t), dtype=bool)
    cg.baro_altitude = factors.isa_altitude_from_pressure(pressure)
    steps = np.zeros(len(kf_t) - 1, dtype=bool)
    if config.baro_step_test:
        steps = gating.baro_step_intervals(kf_t, cg.baro_altitude, imu, config.baro_step_k_sigma, config.baro_step_min_m)
        steps &= measured[1:] & measured[:-1]
        cg.detections["baro_step_intervals"] = int(steps.sum())
    cg.detections["baro_unmeasured_keyframes"] = int((~measured).sum())
    for k, p in enumerate(pressure):
        bucket = cg.keyframe_factors[k]
        if measured[k]:
            add(factors.baro_pressure_factor(X(k), baro_bias_key(k), float(p), config.baro_sigma_m), bucket)
        if k == 0:
            continue
        dt = float(kf_t[k] - kf_t[k - 1])
        rw = config.baro_step_sigma_m / np.sqrt(dt) if steps[k - 1] else config.baro_drift_corrected_sigma_m if drift[k - 1] else config.baro_bias_rw
        cg.baro_walk[k - 1] = cg.graph.size()
        add(factors.random_walk_factor(baro_bias_key(k - 1), baro_bias_key(k), rw, dt), bucket)


def _add_mag(rec: Recording, cg: ClassicalGraph, config: GraphConfig, add, up_B: gating.UpTrack | None) -> None:
    """The magnetometer's field-heading factors; ``up_B``: the primary IMU's up track (given whenever ``config.mag_gate_field``)."""
    R_B_S = rec.mag.T_B_S[:3, :3]
    keep = _mag_gate(rec, config)
    if config.mag_gate_field:
        up = up_B.at(rec.mag.t)
        gate = gating.mag_field_gate(rec.mag.field, R_B_S, up, config.mag_gate_norm_tol_frac, config.mag_gate_dip_tol_deg)
        cg.detections["mag_rejected_by_field_gate"] = int((keep & ~gate.keep).sum())
        keep &= gate.keep
    add(
        gtsam.PriorFactorVector(HARD_IRON_KEY, np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, config.hard_iron_sigma_ut)),
        cg.keyframe_factors[0],
    )
    for j, t in enumerate(rec.mag.t):
        k = int(np.argmin(np.abs(cg.kf_t - t)))
        if keep[j] and abs(cg.kf_t[k] - t) <= 0.5 / config.keyframe_hz:
            index = cg.batches.mag_field_heading(
                cg.graph, X(k), PSI0_KEY, HARD_IRON_KEY, rec.mag.field[j], R_B_S, config.mag_sigma_rad, config.mag_robust
            )
            cg.keyframe_factors[k].append(index)
