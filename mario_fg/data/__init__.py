"""Recording data model, on-disk format, validation and resampling."""

from mario_fg.data.h5format import load_recording, save_recording
from mario_fg.data.recording import (
    LOWER_BODY_JOINTS,
    LOWER_BODY_PARENTS,
    BaroStream,
    GroundTruth,
    ImuNoise,
    ImuStream,
    LowerBodyPose,
    MagStream,
    Recording,
)

__all__ = [
    "LOWER_BODY_JOINTS",
    "LOWER_BODY_PARENTS",
    "BaroStream",
    "GroundTruth",
    "ImuNoise",
    "ImuStream",
    "LowerBodyPose",
    "MagStream",
    "Recording",
    "load_recording",
    "save_recording",
]
