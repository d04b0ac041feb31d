"""The sensor-set vocabulary: what each of the paper's columns (Base, +Pose, +sec. IMU, +Baro,
+Mag, +All) reads, for the networks, the analytic graph factors and the PoseNet gait cues.

Streams: ``imu`` (primary IMU), ``imu2`` (secondary IMU), ``baro``, ``mag``, and ``pose`` (the
frozen PoseNet's output, itself computed from the primary IMU only). A set reads exactly the
streams it names; Base reads the primary IMU only, everywhere in the chain
(``mario_fg.pipeline`` removes every other stream from the recording before estimating).
"""

from __future__ import annotations

SENSOR_SETS: tuple[str, ...] = ("base", "pose", "sec-imu", "baro", "mag", "all")
READS: dict[str, frozenset[str]] = {
    "base": frozenset({"imu"}),
    "pose": frozenset({"imu", "pose"}),
    "sec-imu": frozenset({"imu", "imu2"}),
    "baro": frozenset({"imu", "baro"}),
    "mag": frozenset({"imu", "mag"}),
    "all": frozenset({"imu", "imu2", "baro", "mag", "pose"}),
}
"""Streams each sensor set reads."""
STREAM_ORDER: tuple[str, ...] = ("imu", "imu2", "baro", "mag", "pose")
"""Order of the network input streams (the fusion module concatenates in this order)."""
AUXILIARY_SENSORS: frozenset[str] = frozenset({"imu2", "baro", "mag"})
"""Recording streams besides the primary IMU."""


def check_sensor_set(name: str) -> None:
    """ValueError naming the choices if ``name`` is not a sensor set."""
    if name not in READS:
        raise ValueError(f"unknown sensor set {name!r} (choose from {', '.join(SENSOR_SETS)})")


def network_inputs(name: str) -> tuple[str, ...]:
    """The input streams of a network trained on sensor set ``name``, in :data:`STREAM_ORDER`."""
    check_sensor_set(name)
    return tuple(s for s in STREAM_ORDER if s in READS[name])


def auxiliary_sensors(name: str) -> frozenset[str]:
    """The recording streams besides the primary IMU that ``name`` reads (its analytic factors in the graph)."""
    check_sensor_set(name)
    return READS[name] & AUXILIARY_SENSORS


def gait_cues(name: str) -> bool:
    """Whether ``name`` includes the PoseNet pose prior (its gait cues in a graph that gets analytic factors)."""
    check_sensor_set(name)
    return "pose" in READS[name]
