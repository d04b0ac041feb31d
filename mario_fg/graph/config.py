"""Configuration of the classical factor graph (dataclasses with working defaults)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from mario_fg.data.recording import ImuNoise
from mario_fg.sensors import SENSOR_SETS as ALL_SENSOR_SETS
from mario_fg.sensors import auxiliary_sensors

SENSOR_SETS: dict[str, frozenset[str]] = {s: auxiliary_sensors(s) for s in ALL_SENSOR_SETS if s != "pose"}
"""The sensor sets with analytic factors, each with its auxiliary streams (``mario_fg.sensors``; the primary IMU is always used)."""

DEFAULT_IMU_NOISE = ImuNoise(
    gyro_noise_density=3e-4,
    accel_noise_density=2e-3,
    gyro_bias_random_walk=2e-5,
    accel_bias_random_walk=3e-4,
)
"""Used when a recording carries no noise spec: BMI055/BMI088-class figures, inflated ~2x."""


FIXED_LAG_S = 10.0
"""Default lag of the fixed-lag smoother (s). At 5 s the classical +all smoother lost the heading on
one of the 12 protocol validation recordings (a walk: ATE 111 m against the batch graph's 8.8 m, the
hard iron wandering to -45 uT while few turns made it observable; psi0 and the hard iron join the
first marginal after one lag and their linearisation point is frozen there); at 10 s none did (9.7 m)
and the 12 ATEs summed 71.6 against 177.6 m (61.9 against 66.5 m without that walk), on fresh
seeds 9901-9906 (sensor start) 22.5 against 24.6 m; on the speed benchmark's recording (seed 3) 8.53
against 7.75 m. The update time about doubles (p99 16-29 ms against 7.5-12 ms; docs/graph.md)."""


@dataclass
class GraphConfig:
    """What the classical graph contains and how much it trusts each sensor.

    Units: Hz, s, m, m/s, rad, rad/s, m/s^2. ``imu_noise_scale`` inflates the datasheet noise
    densities for what the model leaves out: a 0.4 % scale-factor error at 1 rad/s is 4e-3
    rad/s, i.e. about 10x the white-noise density integrated over a 0.1 s keyframe interval.
    ``accel_noise_factor`` multiplies the accelerometer's noise density and bias walk (both IMUs)
    on top of that, the gyro's untouched: a platform that shakes the accelerometer far beyond its
    datasheet (a quadrotor's rotors) needs a looser accelerometer, and inflating the gyro with it
    hands the attitude to the learned factors (Blackbird: ``scripts/blackbird_benchmark.py``).
    ``gyro_bias_walk_factor`` (0.2) multiplies the gyro bias random walk on top of the noise scale,
    so that by default it is the recording's own spec (the scale is for what the white-noise model
    leaves out, not for the bias): x5 let the gyro bias bend the heading by ~7 deg (1 sigma) over a
    160-s sit, and the magnetometer, disturbed beside the seat, took it (``mag_cell_m`` below).
    ``align_imu2_clock`` estimates the second IMU's clock offset from the gyros first
    (``preprocess.time_offset``): a few ms of offset makes two stiff IMU factors disagree.
    ``zupt`` is off by default: a worn head is rarely still, and zero-velocity factors on head
    sway (seen at 0.02-0.2 m/s in simulated standing) let the accelerometer bias absorb the
    conflict and made the estimate worse; the gait cues of the pose prior replace it.
    ``max_iterations`` / ``rel_tol`` bound each Levenberg-Marquardt solve (``mario_fg.solver``):
    on IMU graphs the error falls by > 90 % in the first few iterations, then crawls (< 0.5 %
    per iteration) along poorly observable directions, and heading is one of them: the
    magnetometer's azimuth psi0 and the heading settle last. On a held-out 5-min office
    recording graph-fused EqNIO +all reached heading RMSE 13.1 / 4.2 / 1.0 / 0.56 / 0.47 / 0.43
    deg at rel_tol 1e-3 / 1e-4 / 1e-5 / 1e-6 / 1e-7 / 1e-9 (10 / 19 / 26 / 28 / 29 / 31
    iterations), TLIO +all 5.0 deg at 1e-3 and 0.63 at 1e-5, so the learned graphs stop at
    1e-6. The classical graph (``CLASSICAL``) stops at 1e-4: on a 90 s walk +all was at heading
    RMSE 3.2 deg (rotation 9.8 deg) at 1e-3, 1.7 / 6.1 deg at 1e-4, 1.6 / 5.5 deg at 1e-7.
    ``gap_rel_tol`` (None: off; default 1e-6): the tolerance where the graph bridges a
    primary-IMU gap (``bridge_gaps``; ``smoother.solve_tolerance``): across the hole the state is
    loosely tied, and the classical solve at 1e-4 stopped on that flat mode (a 2-s dropout at 150 s
    of the 300-s ``mixed`` recording 9402, ``scripts/robustness.py``: cost 18 416.1 after 17
    iterations, ATE 15.33 m; at 1e-5 / 1e-6 18 413.3 / 18 413.2 after 21 / 22 iterations, 11.83 /
    11.59 m; 9403's dropout 5.19 m at every tolerance). Recordings without gaps are untouched; a
    tighter tolerance everywhere (1e-5) gained nothing on the validation split (+all / +baro / Base
    5.766 / 6.438 / 8.370 -> 5.760 / 6.450 / 8.386 m, 4 % more iterations).
    ``max_iterations`` is only a safety cap: the solves run to ``rel_tol`` (a cap of 30 / 100
    stopped 5-min graphs early); one that reaches the cap warns, and ``GraphSolution.solver``
    reports the iterations used.
    ``preintegration_hz`` (None: every sample): the IMU sample pieces of each keyframe interval
    are merged to about this rate before preintegration (``builder.interval_pieces``: each group's
    integral kept), a fifth of the 1-kHz calls. Each piece's specific force is turned to the piece's
    midpoint rotation first (``builder.midpoint_specific_force``; GTSAM applies it at the piece's
    start, a first-order error: noise-free 20-s walk, IMU-only, 1-kHz pieces 6.3 mm of horizontal
    error, 200-Hz pieces 31 mm; turned: 0.0 / 0.2 mm). On a noise-free walk merged 200-Hz pieces
    moved the preintegrated rotation, position and velocity of 0.1-s intervals by at most 0.025 of
    their modelled noise sigmas. On 300-s ``mixed`` recordings (dev seeds 880005 / 880006), CPU-s
    of the graph stage and ATE, every sample -> 200 Hz: graph-fused TLIO +all 3.58 / 3.77 -> 2.45 /
    2.26 s, 2.380 / 3.704 -> 2.380 / 3.706 m (2.399 / 3.707 m before the midpoint turn); classical
    +all 3.97 / 4.98 -> 3.67 / 3.41 s, 6.585 / 6.901 -> 6.612 / 6.863 m (same LM iterations). On
    the speed benchmark's recording (seed 101, ``walk``, 300 s; ``scripts/speed_benchmark.py`` with
    a ``preintegration_hz=none`` variant side by side) graph-fused went 25.5x -> 30.1x real time at
    ATE 8.07 m both, classical 10.88 -> 11.24 m at more CPU (61.9 -> 71.9 s) when the classical
    solve started from chunk solves; from the chained guess its build dominates, and held out (fresh
    300-s seeds 9887-9890 x mixed / walk / office / stairs x Base / +baro / +all, sensor start,
    yaw-aligned; 200-Hz pieces and bias nodes together against every sample and a bias per
    keyframe) the LM iterations were the same on all 12 runs (152 in all), ATE within 0.01 m,
    build + solve CPU 72.0 -> 58.1 s, so ``CLASSICAL`` now merges to 200 Hz too.
    ``bias_node_s`` (None: off; default 1 s): in a graph with the
    magnetometer the two IMUs' biases are states every ``bias_node_s`` seconds only
    (``builder.bias_keyframes``): ``ImuFactor`` on the interval's node bias, a bias random walk
    ``BetweenFactorConstantBias`` between nodes (sigma density x sqrt(spacing), widened into the next
    node where the bias-jump test flags an interval), instead of a ``CombinedImuFactor`` bias state
    at every 10-Hz keyframe: 12 of the 22 dimensions per keyframe gone. On fresh 300-s recordings
    (seeds 9831-9834 x mixed / office / walk / stairs, sensor start, 56 graph-fused runs: TLIO +all
    and +mag on all 16, AirIO / EqNIO / RoNIN +all on 8, side by side) the LM iterations were the
    same on every run, the solve's CPU 0.75x, the whole estimate's 0.87x, the end points within
    1.2 mm and the ATE within 0.03 %.
    Without the magnetometer the heading drifts with the gyro bias and LM crawls along that mode
    where the biases are held per node (dev seeds 9811-9813: Base 9 -> 53, +sec. IMU 9 -> 32, +pose
    9 -> 52 iterations, same optimum; 0.2- and 0.5-s nodes too, a bias per keyframe does not), so
    those graphs keep a bias per keyframe; so do the incremental smoothers (``graph.incremental``:
    their lag and window hand-over are per keyframe). The classical +all graph takes the nodes
    (the held-out runs above).
    ``baro_bias_rw`` (m/sqrt(s)): the simulated barometer's weather walk is 0.1 Pa/sqrt(s) =
    0.008 m/sqrt(s), its random door / HVAC steps (2 Pa at 0.3 per minute) add about
    0.012 m/sqrt(s); 0.02 covers both (0.05 let the graph move the bias by tens of metres).
    ``initial_pose_sigma`` (rad, m) / ``initial_velocity_sigma`` (m/s): priors on the first
    keyframe for a start state from ground truth (the benchmark protocol); a start from the
    sensors carries its own attitude and velocity sigmas (``estimate.strapdown.static_alignment``).
    ``attitude_prior`` (with the magnetometer): the orientation smoother's attitude as loose
    rotation priors (``graph.attitude``). Off by default since the graphs converge (LM to its
    tolerance, no false bias jumps, the pedestrian model in the classical graph): the smoother's
    heading was worse than gyro integration on the fresh recordings checked (RMSE 19 / 26 deg
    against 11 / 13 deg, seeds 9101 / 9201), and the 3-deg priors pulled the graphs to it
    (classical +all 60 s: heading 17.9 -> 1.2 deg, ATE 5.1 -> 2.7 m without them; graph-fused
    TLIO +all 90 s: 24.8 -> 2.9 deg, 8.7 -> 4.6 m). It had been on because psi0, the hard iron
    and the gyro bias traded against each other when the solves stopped early.

    ``initial_guess``: where a graph's solve starts, ``chained`` (default: the trajectory chained
    from the graph's displacement, velocity, step and stillness rows at the attitude estimate,
    ``graph.chained``; the classical graph chains its pedestrian model's steps at the primary
    IMU's own attitude, ``graph.attitude.attitude_at``) or ``chunks`` (chunk-wise solves of
    ``chunk_s``, ``graph.smoother``). For the classical graph the chunks' heading ran off on a
    20-min walk (-105 deg at the end; 89 LM iterations to ATE 64 m), where the chained guess
    converged in 4 to 24.8 m (docs/graph.md).
    Solved to 1e-6, both reach the same answer where both converge (51 graph-fused cells of the
    protocol ablation compared: ATE within a few per cent per recording), chained at 2-10x less CPU,
    and the chunks put psi0 in a wrong basin on one (AirIO +all subj016: 68979 m at the
    iteration cap against 6.9 m; TLIO / RoNIN Base there 58.6 / 39.2 m against 12.8 / 11.4 m).
    ``bias_prefix_s`` (0: off; default 30 s): the chained guess first solves the graph's first
    ``bias_prefix_s`` seconds, then chains again with the primary gyro's bias found there as
    every keyframe's guess and the attitudes turned by the heading drift the prefix showed
    (recordings shorter than four times the prefix are chained once; ``graph.smoother.chained_values``).
    The IMU attitude's yaw follows the uncorrected gyro: on a 300-s recording with a 5e-3 rad/s
    bias the chained guess was 85 deg off at the end and LM spent 67 iterations turning it.
    The pipeline turns it off where the chained attitude is the orientation smoother's (networks
    that read the magnetometer): that heading does not drift with the gyro bias, and on fresh seed
    880003 network-fused TLIO +all took 10 LM iterations with the prefix and 5 without it (same optimum).
    ``mag_heading_knot_s`` (None: off; default 30 s): with the magnetometer in the graph, the chained
    guess's attitudes are turned by the heading drift the magnetometer shows, piecewise linear
    with a knot every ``mag_heading_knot_s`` seconds, fitted with psi0 and the hard iron
    (``graph.chained.mag_globals``); it replaces the bias prefix there. The prefix's drift rate
    from 30 s is no guide to 5 minutes: the head's pitch changes how a gyro bias shows in heading,
    and the guess was still 60 deg off at the end of a 300-s recording, which LM spent 17 iterations
    turning (57 on a ``walk``). On 16 fresh 300-s recordings (seeds 9721-9724 x mixed / office / walk /
    stairs, sensor start, graph-fused TLIO +all and +mag, 32 runs) the main solve took 4-5 LM
    iterations (before: mean 20.9 with the prefix's, at most 80), total CPU 402 -> 193 s, mean
    ATE 4.857 -> 4.859 m (every run within -0.7 / +1.8 %), heading RMSE 2.91 deg both; the prefix
    kept in front of the knots added 10 % CPU and changed nothing.
    ``heading_restart_mag_error`` (None: off; default 0.5): a solve from that magnetometer-turned
    guess whose mean error per magnetometer field-heading factor is above this is solved again
    from the bias prefix's guess and the lower final cost kept (``graph.smoother._unwrap_heading``:
    the magnetometer residuals are periodic in heading, and on a 20-min walk the solve settled
    where the heading had turned a whole circle over 8 minutes; docs/graph.md, docs/robustness.md).

    ``mag_cell_m`` (None: off): the magnetometer's heading error is a disturbance that follows
    the place, not the time (``graph.mag_disturbance``): in a batch solve each field-heading row
    gets sigma sqrt(``mag_white_sigma_rad``^2 + n ``mag_disturbance_sigma_rad``^2), n the rows in
    its grid cell of ``mag_cell_m`` at the initial guess's 1-s mean positions, so that a minute spent
    sitting beside a disturbance counts as one place, not as 600 independent samples. The two
    sigmas and the cell length are measured on the protocol's train split
    (``scripts/calibrate_mag_disturbance.py``). ``mag_sigma_rad`` is the per-sample sigma where
    the path is not known yet: the chunk-wise initialisation and the fixed-lag smoother.

    ``learned_vertical_with_baro``: keep the learned factors' vertical component when the
    barometer is in the graph (off: the barometer governs the vertical, ``graph.learned``).

    ``pedestrian`` (on in ``CLASSICAL``): the analytic pedestrian model of ``graph.pedestrian``
    (step displacements every ``ped_window_s`` along the walking direction in the heading frame,
    step length ``ped_step_length`` = (L0, alpha) of L = L0 (f / 1.8)^alpha, f the step
    frequency (steps/s), one tread ``ped_stair_tread_m`` per step on
    stairs found by the barometer, fitted by ``scripts/calibrate_pedestrian.py`` on the
    protocol's train split; stillness windows with zero displacement and zero velocity; quiet
    windows, the reference of the baro drift test); the learned graphs have learned displacements instead.

    Fault protections (``graph.gating``; on by default,
    ``without_protection()`` turns them off, by name of ``PROTECTIONS``, for comparisons;
    ``docs/robustness.md``):

    * ``mag_gate_field``: magnetometer samples are kept only if, after a robust sphere fit of
      the hard iron, the field norm is within ``mag_gate_norm_tol_frac`` and its dip angle
      within ``mag_gate_dip_tol_deg`` of the recording's robust median (not the site field:
      with the little tilt of a worn head the hard iron along up is poorly observed, which
      shifts every sample's norm and dip alike). Independent of the raw-norm gate
      ``mag_max_norm_dev_frac`` and the robust kernel ``mag_robust``.
    * ``baro_step_test``: a keyframe-to-keyframe baro altitude jump the IMU does not explain
      (over ``baro_step_k_sigma`` robust sigmas and ``baro_step_min_m``) lets the baro bias
      jump there (random-walk sigma ``baro_step_sigma_m`` for that interval).
    * ``baro_drift_test`` (every graph with a barometer): the reference is the pedestrian model's
      quiet windows (no steps, specific-force spread under ``ped_quiet_accel_std``: a standing or
      sitting head does not climb; primary IMU only, whether or not the model's factors are in the
      graph). The drift rate is the weighted median of the baro slopes over the quiet runs within
      ``baro_drift_window_s`` (``gating.baro_drift_rate``), interpolated across walks; where it
      exceeds ``baro_drift_min_rate_mps`` the drift is removed from the barometer before the
      stairs of the pedestrian model and the baro factors read it (``gating.baro_drift_correction``;
      over walks without quiet runs near, at the median baro rate of the walking seconds, most
      walking being level), and the baro bias walks with ``baro_drift_corrected_sigma_m`` there.
      Freeing the bias instead left the IMU alone to hold the altitude, and the front's apparent
      0.08 m per step turned level walking into stairs with short steps (classical +all with a
      300-Pa front 22.84 m against 8.59 m clean on 9402 / 9403; removed: 8.71 m;
      ``results/baro_drift_check.md``: 0 of 48 fresh clean recordings flagged, 46 of 48 fronts
      found). Level walks only follow a drift, never find one (walks can be stairs): a front
      during a walk without pauses is not found. The learned graphs used to compare the baro
      with the networks' integrated vertical instead (freeing the bias and keeping the network's
      vertical inside): that fired on clean recordings for the velocity networks (AirIO's
      vertical strays by up to 0.11 m/s over 60 s: 4 of 40 clean test-split cells, ATE-V up to
      1.56 m; 1 of 64 fresh runs, 1.83 m, at 0.1 m/s), where the quiet windows fired on none of 32
      fresh clean runs (9861 / 9862 x mixed / stairs / office / walk x TLIO / AirIO +all, sensor
      start: ATE and ATE-V unchanged, neither fired) and on the 1.83-m run; with a 300-Pa front
      on the same 16 recordings the quiet windows give mean ATE 2.47 m / ATE-V 0.66 m (largest
      1.10 m) against 2.36 / 0.59 m (largest 1.60 m) and 6.1 against 10.6 LM iterations (without
      the test ATE-V is ~19 m, ``results/robustness.md``).
    * ``bias_jump_test`` (with the second IMU): a jump of the two IMUs' gyro or accelerometer bias
      difference lets that sensor's bias jump in that interval (sigmas ``bias_jump_gyro_sigma``
      rad/s, ``bias_jump_accel_sigma`` m/s^2); floors ``bias_jump_min_*``; not within 2 s of a
      dropout. No false alarm on 18 fault-free 5-min recordings (9001-9008, 9301-9306, 9411-9414).
      With ``bias_jump_attribution_window_s`` (s; None: off) the jump is given to the IMU whose
      gyro bias, measured against the up direction and the magnetic field over windows of that
      length before and after it, changed (``gating.attribute_bias_jumps``); one not told apart
      widens both IMUs. Widening both had made the classical graph diverge (dev seed 880005, IMU2
      gyro jump of 0.02 rad/s at 150 s of 300 s: 677 m, protection off 12.42 m, clean 6.59 m):
      two free gyro biases leave the heading to the magnetometer, whose Cauchy kernel then lets it
      go. Attributed, on dev seeds 880005 / 880006: IMU2 gyro jump 6.56 / 6.67 m (off 12.42 /
      9.56), primary-IMU jump 6.93 / 6.96 m (off 9.16 / 10.31); of 12 jumps (0.02 and 0.012 rad/s,
      either IMU, tilt axis or about up, seeds 880005, 880006, 9401) every one went to the right IMU. On in ``CLASSICAL`` (10 s), off in the learned graphs, whose
      displacements tell the IMUs apart: graph-fused TLIO +all on the same four runs 2.48 / 2.86 /
      3.69 / 3.46 m attributed against 2.06 / 2.79 / 3.75 / 3.42 m with both widened.
    * ``bridge_gaps``: keyframes continue every 1/keyframe_hz s through a primary-IMU
      dropout; IMU intervals overlapping a hole of over ``gap_factor`` sample periods are
      preintegrated with the noise densities of unknown head motion (``gap_*_noise_density``);
      keyframes without baro samples get no baro factor (not an interpolated one).
    * ``imu2_max_offset_s``: search range of the second-IMU clock alignment.
    """

    keyframe_hz: float = 10.0
    sensors: frozenset[str] = field(default_factory=lambda: SENSOR_SETS["all"])
    imu_noise_scale: float = 5.0
    imu2_noise_scale: float = 5.0
    accel_noise_factor: float = 1.0
    gyro_bias_walk_factor: float = 0.2
    align_imu2_clock: bool = True
    integration_sigma: float = 1e-3
    preintegration_hz: float | None = 200.0
    initial_pose_sigma: tuple[float, float] = (1e-3, 1e-3)
    initial_velocity_sigma: float = 1e-2
    initial_accel_bias_sigma: float = 0.1
    initial_gyro_bias_sigma: float = 0.01
    baro_sigma_m: float = 0.3
    baro_bias_rw: float = 0.02
    baro_bias_initial_sigma: float = 5.0
    mag_sigma_rad: float = 0.15
    mag_cell_m: float | None = 1.0
    mag_white_sigma_rad: float = 0.035
    mag_disturbance_sigma_rad: float = 0.05
    mag_robust: str | None = "cauchy"
    mag_max_norm_dev_frac: float = 0.5
    hard_iron_sigma_ut: float = 20.0
    zupt: bool = False
    zupt_window_s: float = 0.5
    zupt_gyro_std_max: float = 0.02
    zupt_accel_std_max: float = 0.1
    zupt_sigma: float = 0.05
    mag_gate_field: bool = True
    mag_gate_norm_tol_frac: float = 0.15
    mag_gate_dip_tol_deg: float = 10.0
    baro_step_test: bool = True
    baro_step_k_sigma: float = 6.0
    baro_step_min_m: float = 0.3
    baro_step_sigma_m: float = 5.0
    baro_drift_test: bool = True
    baro_drift_window_s: float = 60.0
    baro_drift_min_rate_mps: float = 0.05
    baro_drift_corrected_sigma_m: float = 0.05
    bias_jump_test: bool = True
    bias_jump_k_sigma: float = 6.0
    bias_jump_min_gyro_rads: float = 0.01
    bias_jump_min_accel_mps2: float = 0.16
    bias_jump_accel_sigma: float = 0.5
    bias_jump_gyro_sigma: float = 0.05
    bias_jump_attribution_window_s: float | None = None
    bridge_gaps: bool = True
    gap_factor: float = 3.0
    gap_accel_noise_density: float = 1.0
    gap_gyro_noise_density: float = 0.3
    imu2_max_offset_s: float = 0.1
    learned_vertical_with_baro: bool = False
    pedestrian: bool = False
    ped_window_s: float = 1.0
    ped_lowpass_hz: float = 3.0
    ped_peak_mps2: float = 0.6
    ped_min_step_s: float = 0.25
    ped_max_step_s: float = 1.2
    ped_max_interval_ratio: float = 1.5
    ped_min_run_steps: int = 4
    ped_min_steps: float = 1.0
    ped_step_length: tuple[float, float] = (0.627, 0.520)
    ped_stair_rise_m: tuple[float, float] = (0.05, 0.12)
    ped_stair_tread_m: float = 0.302
    ped_direction_band_hz: tuple[float, float] = (0.6, 4.0)
    ped_direction_margin_s: float = 1.0
    ped_direction_min_ratio: float = 3.0
    ped_max_step_length_m: float = 1.2
    ped_sigma_frac: float = 0.2
    ped_lateral_frac: float = 0.1
    ped_sigma_m: float = 0.05
    ped_quiet_accel_std: float = 0.5
    ped_still_accel_std: float = 0.3
    ped_still_gyro_std: float = 0.1
    ped_still_sigma_m: float = 0.1
    ped_still_velocity_sigma: float = 0.1
    ped_robust: str | None = None
    attitude_prior: bool = False
    attitude_prior_sigma_deg: float = 3.0
    attitude_prior_every_s: float = 1.0
    chunk_s: float = 5.0
    bias_node_s: float | None = 1.0
    initial_guess: str = "chained"
    bias_prefix_s: float = 30.0
    mag_heading_knot_s: float | None = 30.0
    heading_restart_mag_error: float | None = 0.5
    max_iterations: int = 300
    rel_tol: float = 1e-6
    gap_rel_tol: float | None = 1e-6

    def without_protection(self, *names: str) -> GraphConfig:
        """This config with the named fault protections (``PROTECTIONS``; all when none named) off."""
        off: dict = {}
        for name in names or PROTECTIONS:
            off.update(PROTECTIONS[name])
        return replace(self, **off)


PROTECTIONS: dict[str, dict] = {
    "mag": {"mag_robust": None, "mag_max_norm_dev_frac": float("inf"), "mag_gate_field": False},
    "baro_step": {"baro_step_test": False},
    "baro_drift": {"baro_drift_test": False},
    "bias_jump": {"bias_jump_test": False},
    "gaps": {"bridge_gaps": False},
    "clock": {"align_imu2_clock": False},
}
"""Each fault protection and the ``GraphConfig`` values that switch it off."""


CLASSICAL = GraphConfig(keyframe_hz=5.0, rel_tol=1e-4, pedestrian=True, bias_jump_attribution_window_s=10.0)
"""The classical estimator's batch graph (``--method classical``): keyframes at 5 Hz, tighter
convergence, the analytic pedestrian model, bias jumps given to the IMU that jumped.

5 Hz rather than the learned graphs' 10 (whose network windows end on 10-Hz keyframes): on the
protocol's validation split (12 recordings of 300 s, benchmark protocol) the mean ATE of +all / +baro /
Base went 5.779 / 6.466 / 8.356 -> 5.766 / 6.438 / 8.370 m (ATE-V of Base 1.77 -> 1.86 m) at
0.82 / 0.49 / 0.49 of the CPU time; held out (fresh 20-min recordings, sensor start, yaw-aligned)
+all 9891 mixed 20.11 -> 20.04 m at 12.0 -> 7.7 CPU-s, 9892 walk 7.14 -> 7.18 m; fresh 300-s
recordings 9893-9896 (office / stairs / mixed / walk) Base / +baro / +all mean ATE 3.782 / 1.875 /
1.592 -> 3.780 / 1.960 / 1.585 m (+baro's walk 4.13 -> 4.47 m) at 0.55 / 0.31 / 0.62 of the CPU.
The fixed-lag smoother (5-s lag) on fresh 300-s recordings 9897-9900 (mixed / walk / office /
stairs) +all: ATE 2.21 / 11.41 / 0.82 / 1.19 -> 2.20 / 11.53 / 0.85 / 1.15 m at 0.23-0.33 of the
CPU (the benchmark's seed 3: 6.04 -> 4.42 m)."""
