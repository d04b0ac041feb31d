"""The issue's done-criterion run: a 20-min ``mixed`` recording passes the physics checks (slow)."""

from __future__ import annotations

import pytest
from sim import test_physics as physics

from mario_fg.data.h5format import load_recording, save_recording
from mario_fg.sim import SimConfig, simulate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def mixed():
    return simulate(SimConfig(scenario="mixed", duration=1200.0, seed=1, noise_free=True))


def test_long_mixed_recording_loads(tmp_path, mixed):
    path = tmp_path / "mixed.h5"
    save_recording(mixed.recording, path)
    back = load_recording(path)
    assert back.duration == pytest.approx(1200.0, abs=0.01)
    assert set(back.ground_truth.activity_names[i] for i in set(back.ground_truth.activity.tolist())) >= {
        "walk",
        "sit",
        "stairs_up",
        "stairs_down",
        "jog",
    }


@pytest.mark.parametrize(
    "check",
    [
        physics.test_gyro_integration_reproduces_orientation,
        physics.test_double_integration_of_specific_force_reproduces_position,
        physics.test_imu_difference_equals_lever_arm_terms,
        physics.test_barometer_altitude_round_trip,
        physics.test_stance_foot_is_fixed_in_world,
        physics.test_joint_chain_is_rigid_and_fk_reproduces_positions,
        physics.test_foot_height_matches_ground_including_stairs,
        physics.test_vertical_head_acceleration_peaks_at_step_frequency,
    ],
    ids=lambda f: f.__name__.removeprefix("test_"),
)
def test_physics_on_long_mixed_recording(mixed, check):
    check(mixed)
