"""Recording data model, on-disk format, validation and resampling.

``load_recording`` / ``save_recording`` (h5py, scipy through the validation) are imported on
first use, so that the data model loads light (the command line parses with it).
"""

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


def __getattr__(name: str):
    if name in ("load_recording", "save_recording"):
        from mario_fg.data import h5format

        return getattr(h5format, name)
    raise AttributeError(f"module 'mario_fg.data' has no attribute {name!r}")
