"""IMU-bias nodes (``GraphConfig.bias_node_s``, graphs with the magnetometer): bias states every
node, ImuFactor inside, a bias random walk between nodes; against the CombinedImuFactor graph with
a bias state per keyframe."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from gtsam.symbol_shorthand import B
from synthetic import graph_with_true_displacements, kinematic_recording

from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.estimate.strapdown import initial_state
from mario_fg.graph.builder import bias_keyframes, bias_walk_factors
from mario_fg.graph.config import SENSOR_SETS, GraphConfig
from mario_fg.graph.gating import BiasJumps
from mario_fg.graph.smoother import solve_graph


def test_bias_keyframes_start_a_node_every_bias_node_s_with_the_magnetometer_only():
    assert bias_keyframes(25, GraphConfig(bias_node_s=1.0)).tolist() == [0] * 10 + [10] * 10 + [20] * 5
    assert bias_keyframes(7, GraphConfig(bias_node_s=None)).tolist() == list(range(7))
    assert bias_keyframes(5, GraphConfig(bias_node_s=0.3, keyframe_hz=10.0)).tolist() == [0, 0, 0, 3, 3]
    assert bias_keyframes(7, GraphConfig(bias_node_s=1.0), has_mag=False).tolist() == list(range(7))


def test_bias_walk_between_nodes_widens_only_the_jumped_sensor_into_the_next_node():
    kf_t = np.arange(31) * 0.1
    gyro = np.zeros(30, dtype=bool)
    gyro[14] = True  # inside the node starting at keyframe 10
    jumps = BiasJumps(gyro=gyro, accel=np.zeros(30, dtype=bool))
    config = GraphConfig(bias_jump_gyro_sigma=0.05)
    walk = (1e-3, 1e-4)
    out = bias_walk_factors(B, kf_t, np.array([0, 10, 20, 30]), walk, config, jumps)
    assert [k for k, _ in out] == [9, 19, 29]  # each with the interval that ends at its later node
    assert [f.keys() for _, f in out] == [[B(0), B(10)], [B(10), B(20)], [B(20), B(30)]]
    plain = np.r_[[1e-3] * 3, [1e-4] * 3]
    for i, (_, factor) in enumerate(out):
        sigmas = factor.noiseModel().sigmas()
        expected = plain.copy()
        if i == 1:
            expected[3:] = np.sqrt(1e-4**2 * 1.0 + 0.05**2)
        np.testing.assert_allclose(sigmas, expected, rtol=1e-9)


def test_bias_nodes_give_the_answer_of_a_bias_state_per_keyframe():
    """A 30-s exact walk with a constant gyro and accelerometer bias, the magnetometer and true 1-s
    displacements: the graph with 1-s bias nodes (30 bias states instead of 300) finds the path and
    the biases of the graph with a bias state at every keyframe, to a millimetre and 1e-4."""
    rec = kinematic_recording(duration=30.0, seed=2, noise=True)
    gyro_S, accel_S = np.array([0.004, -0.003, 0.002]), np.array([0.05, -0.04, 0.03])
    rec = replace(rec, imu=replace(rec.imu, gyro=rec.imu.gyro + gyro_S, accel=rec.imu.accel + accel_S))
    start = initial_state(rec)
    gt = ground_truth_trajectory(rec.ground_truth)
    runs, nodes = {}, {}
    for node in (1.0, None):
        cg, p, _ = graph_with_true_displacements(rec, start, gt, sensors="mag", bias_node_s=node)
        nodes[node] = cg.bias_keyframe
        runs[node] = sol = solve_graph(rec, cg, start, GraphConfig(sensors=SENSOR_SETS["mag"], bias_node_s=node))
        assert sol.solver["stop"] == "tolerance"
        assert np.abs(sol.trajectory.p - p).max() < 0.1, node
    assert len(np.unique(nodes[1.0])) == 30 and len(np.unique(nodes[None])) == 300
    lean, full = runs[1.0], runs[None]
    assert np.array_equal(lean.gyro_bias, lean.gyro_bias[nodes[1.0]])  # each keyframe reports its node's bias
    assert np.abs(lean.trajectory.p - full.trajectory.p).max() < 1e-3
    assert np.abs(lean.gyro_bias - full.gyro_bias).max() < 1e-4
    assert np.abs(lean.accel_bias - full.accel_bias).max() < 1e-3
