"""The estimator pipeline: one recording and one :class:`EstimatorSpec` in, an :class:`Estimate` out.

Every caller goes through :func:`estimate`: the ``mario-fg estimate`` and ``demo`` commands,
``mario-fg ablate`` (a grid cell's job is a spec), the benchmark scripts and library users.

What a run reads (docs/architecture.md):

* sensors: exactly the streams its sensor set names (``mario_fg.sensors``). The pipeline
  works on a view of the recording without the others, so Base reads the primary IMU only,
  everywhere in the chain: network inputs, attitude, graph factors, gait cues.
* ground truth: none by default; the start state comes from the primary IMU
  (``estimate.strapdown.static_alignment``: levelled, origin, zero velocity with an honest
  sigma). ``init_from_truth`` is the benchmark protocol (the official code's): the start state
  is the true one; the truth is then dropped before anything else runs.
* attitude of the networks' inputs (``attitude``, default ``auto``): the primary IMU alone (gyro
  integration with the tilt held by the accelerometer, ``nets.features.imu_attitude``) for every
  network; a fused network that reads the magnetometer gets it as its input (the heading change
  within its window), a graph through its factors. On the protocol test split that beat plain
  gyro integration for the Base networks (``scripts/attitude_sources.py``,
  ``results/attitude_sources.md``). The orientation smoother (``orient``, selectable) was the
  default for networks that read the magnetometer until the validation split showed it breaking
  network-fused +All on an office recording (:func:`attitude_source`).

Methods: ``strapdown``; ``classical`` (IMU preintegration + the set's analytic factors);
``network`` (the shipped ``{backbone}-{sensors}`` network integrated, the paper's way);
``network-fused`` (that network's learned factors + IMU preintegration); ``graph-fused`` (the
IMU-only Base network's factors (``nets.registry.base_model``: ``{backbone}-base-ft``) + the set's analytic factors + PoseNet gait
cues with the pose prior); ``hybrid`` (the fused network + analytic factors + gait cues).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.data.windows import RecordingWindows
from mario_fg.errors import InputError
from mario_fg.estimate.strapdown import NavState, initial_state, integrate_imu
from mario_fg.graph.config import CLASSICAL, FIXED_LAG_S, GraphConfig
from mario_fg.graph.config import SENSOR_SETS as ANALYTIC_SENSOR_SETS
from mario_fg.sensors import READS, SENSOR_SETS, auxiliary_sensors, gait_cues

METHODS: tuple[str, ...] = ("strapdown", "classical", "network", "network-fused", "graph-fused", "hybrid")
LEARNED_GRAPHS: dict[str, tuple[bool, bool]] = {
    "network-fused": (True, False),
    "graph-fused": (False, True),
    "hybrid": (True, True),
}
"""Learned graph methods: (the network sees the sensor set, the graph gets its analytic factors and gait cues)."""
BACKBONES: tuple[str, ...] = ("tlio", "airio", "ronin", "eqnio")
SMOOTHERS: tuple[str, ...] = ("batch", "isam2", "fixed-lag")
ATTITUDES: tuple[str, ...] = ("auto", "orient", "imu", "gyro")
"""The networks' test-time attitude: ``auto`` (``imu``), ``orient`` (IMU + magnetometer smoother),
``imu`` (gyro + accelerometer), ``gyro``."""
STRAPDOWN_OUTPUT_HZ = 200.0


@dataclass(frozen=True)
class EstimatorSpec:
    """What to run on a recording.

    ``method``: one of :data:`METHODS`; ``sensors``: a sensor set (``mario_fg.sensors``);
    ``backbone``: the network of the learned methods; ``model``: a shipped network to run
    instead of the one ``network_name`` selects (ablation models, ``network`` only);
    ``smoother`` (classical): batch, isam2 or fixed-lag with window ``lag_s`` (s);
    ``keyframe_hz``: graph keyframe rate (None: the base graph settings' own, :meth:`keyframe_rate`);
    ``imu_rate`` (batch graphs): a pose at every
    primary-IMU sample; ``init_from_truth``: the benchmark protocol's true start state;
    ``graph``: base graph settings (``keyframe_hz``, when given, and ``sensors`` override it; default
    ``CLASSICAL`` for the classical graph, ``GraphConfig()`` for the learned ones);
    ``covariances`` (batch graphs): marginal covariances of the keyframe poses and velocities;
    ``attitude``: the networks' test-time attitude (:data:`ATTITUDES`); ``calibration``: a
    calibration file (``scripts/calibrate_learned.py`` format) for the learned factors and gait cues
    instead of the shipped ``weights/calibration.json`` (empty: the shipped one).
    """

    method: str = "classical"
    sensors: str = "all"
    backbone: str = "tlio"
    model: str = ""
    smoother: str = "batch"
    lag_s: float = FIXED_LAG_S
    keyframe_hz: float | None = None
    imu_rate: bool = False
    init_from_truth: bool = False
    graph: GraphConfig | None = None
    covariances: bool = False
    attitude: str = "auto"
    calibration: str = ""

    def check(self) -> None:
        """:class:`InputError` naming the option when the spec is not a runnable combination."""
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.sensors not in READS:
            raise InputError(f"unknown sensor set {self.sensors!r}; choose one of {', '.join(SENSOR_SETS)}")
        if self.backbone not in BACKBONES:
            raise InputError(f"unknown backbone {self.backbone!r}; choose one of {', '.join(BACKBONES)}")
        if self.smoother not in SMOOTHERS:
            raise InputError(f"unknown smoother {self.smoother!r}; choose one of {', '.join(SMOOTHERS)}")
        if self.keyframe_hz is not None and not (np.isfinite(self.keyframe_hz) and self.keyframe_hz > 0):
            raise InputError(f"keyframe rate {self.keyframe_hz!r} Hz must be a finite number > 0")
        if not (np.isfinite(self.lag_s) and self.lag_s > 0):
            raise InputError(f"fixed-lag window {self.lag_s!r} s must be a finite number > 0")
        if self.method == "classical" and self.sensors not in ANALYTIC_SENSOR_SETS:
            raise InputError(f"sensor set '{self.sensors}' has no analytic factors: the pose prior needs --method network, network-fused, graph-fused or hybrid")
        if self.smoother != "batch" and self.method != "classical":
            raise InputError(f"smoother '{self.smoother}' is for the classical graph; {self.method} runs the batch graph")
        if (self.imu_rate or self.covariances) and (self.method in ("strapdown", "network") or self.smoother != "batch"):
            what = "IMU-rate output" if self.imu_rate else "covariances"
            raise InputError(f"{what} is for the batch graph methods (classical, network-fused, graph-fused, hybrid), not {self.method}")
        if self.attitude not in ATTITUDES:
            raise InputError(f"unknown attitude source {self.attitude!r}; choose one of {', '.join(ATTITUDES)}")
        if self.attitude == "orient" and "mag" not in self.reads():
            raise InputError(f"attitude 'orient' needs the magnetometer, which sensor set '{self.sensors}' does not read")
        if self.calibration and not Path(self.calibration).is_file():
            raise InputError(f"calibration file {self.calibration}: not found")
        if self.model and self.method != "network":
            raise InputError(f"model '{self.model}' runs with method 'network' only, not {self.method}")

    def base_graph(self) -> GraphConfig:
        """The graph settings ``keyframe_hz`` and ``sensors`` are applied to: ``graph``, else the method's default."""
        return self.graph or (CLASSICAL if self.method == "classical" else GraphConfig())

    def keyframe_rate(self) -> float:
        """The graph's keyframe rate (Hz): ``keyframe_hz`` if given, else the base graph's
        (``CLASSICAL``'s 5 Hz, ``GraphConfig``'s 10 Hz for the learned graphs; graph/config.py)."""
        return float(self.keyframe_hz) if self.keyframe_hz is not None else self.base_graph().keyframe_hz

    def network_name(self) -> str | None:
        """The shipped network this spec runs (None for strapdown and classical)."""
        if self.model:
            return self.model
        if self.method in ("strapdown", "classical"):
            return None
        from mario_fg.nets.registry import base_model

        if self.network_sees_sensors() and self.sensors != "base":
            return f"{self.backbone}-{self.sensors}"
        return base_model(self.backbone)

    def network_sees_sensors(self) -> bool:
        """Whether the network is the sensor set's fused one (network, network-fused, hybrid) rather than Base."""
        return self.method == "network" or self.method in LEARNED_GRAPHS and LEARNED_GRAPHS[self.method][0]

    def graph_gets_sensors(self) -> bool:
        """Whether the graph holds the sensor set's analytic factors (classical, graph-fused, hybrid)."""
        return self.method == "classical" or self.method in LEARNED_GRAPHS and LEARNED_GRAPHS[self.method][1]

    def reads(self) -> frozenset[str]:
        """The recording streams this spec reads (``imu``, ``imu2``, ``baro``, ``mag``)."""
        if self.method == "strapdown":
            return frozenset({"imu"})
        return frozenset({"imu"}) | auxiliary_sensors(self.sensors)


@dataclass
class Estimate:
    """The result of one run: ``trajectory`` (body poses in W; keyframes, network output times, or
    every primary-IMU sample), the ``start`` state it began from, the graph ``solution`` (biases,
    scalar states, covariances when asked; None without a batch graph), the fault protections'
    ``detections`` (counts by name), per stage the wall-clock ``timings`` and the process CPU
    ``cpu_timings`` (s), and for the incremental smoothers the wall time (s) of every update
    (``update_times_s``; None otherwise)."""

    trajectory: Trajectory
    spec: EstimatorSpec
    start: NavState
    solution: object | None = None
    detections: dict[str, int] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    cpu_timings: dict[str, float] = field(default_factory=dict)
    update_times_s: np.ndarray | None = None


def sensor_view(rec: Recording, spec: EstimatorSpec) -> Recording:
    """``rec`` with only the streams ``spec`` reads, and no ground truth (arrays are shared, not copied)."""
    reads = spec.reads()
    return replace(
        rec,
        imu2=rec.imu2 if "imu2" in reads else None,
        baro=rec.baro if "baro" in reads else None,
        mag=rec.mag if "mag" in reads else None,
        ground_truth=None,
    )


def _check_recording(rec: Recording, spec: EstimatorSpec) -> None:
    """InputError when ``rec`` is too short for the method; a warning for streams the set names but the recording lacks."""
    n = len(rec.imu.t)
    if n < 2:
        raise InputError(f"recording has {n} primary IMU sample(s); {spec.method} needs at least 2")
    rate = spec.keyframe_rate()
    if spec.method != "strapdown" and rec.duration < 1.0 / rate:
        raise InputError(
            f"recording lasts {rec.duration:.3f} s, too short for one keyframe interval at --keyframe-hz {rate:g} "
            f"({1.0 / rate:.3f} s); raise --keyframe-hz or give a longer recording"
        )
    if spec.network_name() is not None:
        from mario_fg.nets.features import RATE_HZ
        from mario_fg.nets.inference import WINDOW

        window_s = WINDOW[spec.backbone] / RATE_HZ
        if rec.duration <= window_s:
            raise InputError(f"recording lasts {rec.duration:.3f} s, too short for {spec.method}: {spec.backbone} needs more than {window_s:g} s (one window)")
    missing = sorted(s for s in spec.reads() if getattr(rec, s) is None)
    if missing:
        how = (f"the {spec.network_name()} network gets placeholders for it (imu2: the primary IMU; baro, mag: zeros)"
               if spec.network_sees_sensors() else f"sensor set '{spec.sensors}' runs without it")
        warnings.warn(f"recording has no {', '.join(missing)} stream: {how}", stacklevel=3)


def _shipped(name: str, spec: EstimatorSpec) -> str:
    """``name`` if it is a shipped model, else InputError naming the shipped ones of the backbone."""
    from mario_fg.nets.registry import list_models

    if name not in list_models():
        shipped = ", ".join(m for m in list_models() if m.startswith(spec.backbone))
        raise InputError(f"no shipped model '{name}' for {spec.method} (shipped for {spec.backbone}: {shipped})")
    return name


def attitude_source(spec: EstimatorSpec) -> str:
    """The networks' test-time attitude (see :data:`ATTITUDES`): ``spec.attitude``, ``auto`` being
    the primary-IMU attitude ``imu`` for every network.

    The orientation smoother's attitude (``orient``) tilts while a head sits still and leaks
    gravity into the networks' inputs. It broke graph-fused +All fed to the Base network on a
    held-out office recording (RoNIN 2.8 -> 47.9 m, AirIO 2.3 -> 55.7 m; +mag alone 150 m, 2.7 m
    on ``imu``), and network-fused +All, where it was the default for the networks that read the
    magnetometer: on the protocol's validation split (12 recordings, benchmark protocol) office
    subj019 RoNIN 128.9 m and AirIO 147.2 m against 1.6 / 2.6 m on ``imu``, the other 11
    recordings alike (mean ATE RoNIN 6.26 vs 6.13 m, AirIO 7.65 vs 7.55 m)."""
    return "imu" if spec.attitude == "auto" else spec.attitude


class Stages:
    """Wall-clock and process-CPU seconds per named stage of one run."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str):
        w, c = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.wall[name] = self.wall.get(name, 0.0) + time.perf_counter() - w
            self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - c

    def result(self, traj: Trajectory, spec: EstimatorSpec, start: NavState, solution: object | None = None, detections: dict | None = None) -> Estimate:
        return Estimate(traj, spec, start, solution, dict(detections or {}), dict(self.wall), dict(self.cpu))


@contextmanager
def network_threads(spec: EstimatorSpec):
    """One torch CPU thread while a network runs (its small windows ran ~10x slower on 2 threads:
    results/speed_components.json); the caller's setting is restored after."""
    if spec.network_name() is None:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class SensorViewWindows:
    """Windows of a long recording (``data.windows``) seen through :func:`sensor_view`."""

    def __init__(self, source: RecordingWindows, spec: EstimatorSpec):
        self.source, self.spec = source, spec
        self.imu_t = source.imu_t

    def window(self, t_a: float, t_b: float) -> Recording:
        return sensor_view(self.source.window(t_a, t_b), self.spec)


def estimate_windows(
    source: RecordingWindows,
    spec: EstimatorSpec,
    progress: bool = False,
    on_update: Callable[[float], None] | None = None,
    window_s: float | None = None,
) -> Estimate:
    """Run the classical ``isam2`` / ``fixed-lag`` spec on a recording read window by window (e.g.
    ``FileWindows(path)``: memory stays flat on hours of data). The start state comes from the first
    window (its truth only with ``init_from_truth``). ``on_update(t)`` and ``window_s`` (default
    ``graph.incremental.WINDOW_S``) go to ``graph.incremental.solve_incremental``."""
    spec.check()
    if spec.method != "classical" or spec.smoother == "batch":
        raise InputError(f"a recording read window by window runs the classical isam2 / fixed-lag smoothers, not {spec.method} {spec.smoother}")
    from mario_fg.graph.incremental import WINDOW_S, solve_incremental

    stage = Stages()
    with stage("start"):
        first = source.window(float(source.imu_t[0]), float(source.imu_t[0]) + 1.0)
        start = initial_state(first if spec.init_from_truth else replace(first, ground_truth=None))
    with stage("smoother"):
        result = solve_incremental(
            SensorViewWindows(source, spec), _graph_config(spec), spec.smoother, spec.lag_s, progress, on_update, window_s or WINDOW_S, start
        )
    return replace(stage.result(result.trajectory, spec, start), update_times_s=result.update_times_s)


def estimate(recording: Recording, spec: EstimatorSpec, progress: bool = False) -> Estimate:
    """Run ``spec`` on ``recording`` (see the module docstring for what it reads); ``progress`` shows bars."""
    spec.check()
    _check_recording(recording, spec)
    stage = Stages()
    with stage("start"):
        start = initial_state(recording if spec.init_from_truth else replace(recording, ground_truth=None))
        rec = sensor_view(recording, spec)
    if spec.method == "strapdown":
        with stage("strapdown"):
            traj = _decimate(integrate_imu(rec.imu, start), STRAPDOWN_OUTPUT_HZ)
        return stage.result(traj, spec, start)
    if spec.method == "network":
        from mario_fg.nets.inference import network_trajectory

        with stage("network"), network_threads(spec):
            traj = network_trajectory(rec, _shipped(spec.network_name(), spec), attitude_source(spec), start)
        return stage.result(traj, spec, start)
    if spec.method == "classical" and spec.smoother != "batch":
        from mario_fg.graph.incremental import solve_incremental

        with stage("smoother"):
            result = solve_incremental(rec, _graph_config(spec), spec.smoother, spec.lag_s, progress=progress, start=start)
        return replace(stage.result(result.trajectory, spec, start), update_times_s=result.update_times_s)
    with network_threads(spec):
        return _batch_graph(rec, spec, start, progress, stage)


def _graph_config(spec: EstimatorSpec) -> GraphConfig:
    """The spec's graph settings: its base config, keyframe rate and analytic sensors."""
    analytic = spec.sensors if spec.graph_gets_sensors() else "base"
    return replace(spec.base_graph(), keyframe_hz=spec.keyframe_rate(), sensors=auxiliary_sensors(analytic))


def _batch_graph(rec: Recording, spec: EstimatorSpec, start: NavState, progress: bool, stage: Stages) -> Estimate:
    """The classical or a learned batch graph: assemble, solve, and read the trajectory out."""
    from mario_fg.graph.builder import build_graph
    from mario_fg.graph.smoother import imu_rate_trajectory, solve_graph

    config = _graph_config(spec)
    attitude = None
    streams = None
    if spec.method in LEARNED_GRAPHS:
        from mario_fg.nets.features import recording_streams

        with stage("streams"):
            source = attitude_source(spec)
            streams = recording_streams(rec, source, q0=start.q)
            if source == "orient":  # the AHRS priors' attitude; its heading does not drift with the gyro bias: no prefix
                attitude = streams.R
                config = replace(config, bias_prefix_s=0.0)
    with stage("graph"):
        cg = build_graph(rec, start, config, attitude)
    kf_attitude = None
    if streams is not None:
        from mario_fg.graph.learned import add_learned_factors, keyframe_samples

        kf_attitude = streams.R[np.clip(keyframe_samples(cg.kf_t, rec), 0, len(streams.R) - 1)]  # the chained guess's attitude

        with stage("learned"):
            add_learned_factors(cg, rec, start, _shipped(spec.network_name(), spec), config.keyframe_hz, streams, _calibration_file(spec))
        if spec.graph_gets_sensors() and gait_cues(spec.sensors):
            from mario_fg.graph.gait import add_gait_factors

            with stage("gait"):
                add_gait_factors(cg, rec, streams, calibration_file=_calibration_file(spec))
    with stage("solve"):
        solution = solve_graph(rec, cg, start, config, progress, spec.covariances, kf_attitude)
    traj = solution.trajectory
    if spec.imu_rate:
        with stage("imu_rate"):
            traj = imu_rate_trajectory(rec, solution)
    return stage.result(traj, spec, start, solution, cg.detections)


def _calibration_file(spec: EstimatorSpec) -> Path:
    """The calibration file of the spec's learned factors and gait cues."""
    from mario_fg.graph.learned import CALIBRATION_FILE

    return Path(spec.calibration) if spec.calibration else CALIBRATION_FILE


def _decimate(traj: Trajectory, rate_hz: float) -> Trajectory:
    """Every k-th pose so that the output rate is about ``rate_hz`` (the last pose is kept)."""
    step = max(int(round(1.0 / (rate_hz * float(np.median(np.diff(traj.t)))))), 1)
    idx = np.unique(np.append(np.arange(0, len(traj), step), len(traj) - 1))
    return Trajectory(t=traj.t[idx], p=traj.p[idx], q=traj.q[idx], v=None if traj.v is None else traj.v[idx])
