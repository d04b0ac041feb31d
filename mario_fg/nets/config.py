"""Model names, sensor sets and :class:`ModelConfig` (no torch: the command line parses with these)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from mario_fg.sensors import SENSOR_SETS as ALL_SENSOR_SETS
from mario_fg.sensors import network_inputs

ARCHS: tuple[str, ...] = ("posenet", "tlio", "airio", "ronin", "eqnio")
SENSOR_SETS: dict[str, tuple[str, ...]] = {s: network_inputs(s) for s in ALL_SENSOR_SETS}
"""Each sensor set's network input streams (``mario_fg.sensors``)."""
FUSIONS: tuple[str, ...] = ("gated", "mid", "early", "xattn")
POSENET_ARCHS: tuple[str, ...] = ("gait", "v1")
N_JOINTS = 9
POSE_IN_CHANNELS = 9
"""PoseNet input: body gyro (3), body specific force (3), world up in the body frame (3)."""


def stream_channels(arch: str) -> dict[str, int]:
    """Channels per stream for ``arch``: AirIO's primary IMU carries the attitude log (+3),
    EqNIO's the device forward axis (+3)."""
    return {"imu": 9 if arch in ("airio", "eqnio") else 6, "imu2": 6, "baro": 1, "mag": 2, "pose": POSE_IN_CHANNELS}


@dataclass
class ModelConfig:
    """Architecture and sizes. ``width``: backbone base width; ``enc_width``: channels of each
    stream encoder; ``fused_width``: channels after the fusion MLP (the backbone's input)."""

    arch: str = "tlio"
    sensors: str = "base"
    fusion: str = "gated"
    width: int = 16
    enc_width: int = 16
    fused_width: int = 32
    pose_hidden: int = 64
    posenet_arch: str = "gait"

    def check(self) -> None:
        if self.arch not in ARCHS:
            raise ValueError(f"unknown model {self.arch!r} (choose from {', '.join(ARCHS)})")
        if self.sensors not in SENSOR_SETS:
            raise ValueError(f"unknown sensor set {self.sensors!r} (choose from {', '.join(SENSOR_SETS)})")
        if self.fusion not in FUSIONS:
            raise ValueError(f"unknown fusion {self.fusion!r} (choose from {', '.join(FUSIONS)})")
        if self.posenet_arch not in POSENET_ARCHS:
            raise ValueError(f"unknown PoseNet architecture {self.posenet_arch!r} (choose from {', '.join(POSENET_ARCHS)})")
        if self.arch == "posenet" and self.sensors != "base":
            raise ValueError("PoseNet takes the primary IMU only (sensors 'base')")

    def to_dict(self) -> dict:
        return asdict(self)
