"""One entry point for every recording format the project reads: :func:`load_any`.

Dispatch by what ``path`` is:

* ``.h5`` / ``.hdf5`` file: a mario-fg recording (:func:`mario_fg.data.h5format.load_recording`);
* ``.vrs`` file: an Aria recording (:func:`mario_fg.data.aria.load_vrs`, MPS ground truth
  found beside it);
* folder with ``imu0_resampled.npy``: a TLIO sequence (:func:`mario_fg.data.tlio.recording_from_tlio`);
* folder with ``data.hdf5`` and ``stamped_groundtruth_imu.txt``: a Blackbird sequence
  (:func:`mario_fg.data.blackbird.load_blackbird`);
* any other folder: an Aria sequence, its VRS file auto-detected (:func:`find_sequence_vrs`):
  AEA ``recording.vrs``, Nymeria ``recording_head/data/motion.vrs`` (else ``data.vrs``), or the
  only ``*.vrs`` in the folder; MPS files below the sequence folder.
"""

from __future__ import annotations

import os
from pathlib import Path

from mario_fg.data.blackbird import GROUND_TRUTH_FILE as BLACKBIRD_GT_FILE
from mario_fg.data.blackbird import IMU_FILE as BLACKBIRD_IMU_FILE
from mario_fg.data.blackbird import load_blackbird
from mario_fg.data.files import require_input
from mario_fg.data.h5format import load_recording
from mario_fg.data.mps import find_mps_files
from mario_fg.data.recording import Recording
from mario_fg.data.tlio import is_tlio_folder, load_tlio, recording_from_tlio
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError

RECORDING_SUFFIXES: tuple[str, ...] = (".h5", ".hdf5")
VRS_SUFFIX = ".vrs"
SEQUENCE_VRS_CANDIDATES: tuple[str, ...] = (
    "recording.vrs",
    "recording_head/data/motion.vrs",
    "recording_head/data/data.vrs",
    "data/motion.vrs",
    "data/data.vrs",
)
"""Where a sequence folder keeps its head-worn VRS, in order (AEA, Nymeria sequence, Nymeria recording)."""


def find_sequence_vrs(folder: str | os.PathLike) -> Path:
    """The head-worn VRS file of an Aria sequence folder; :class:`InputError` if none or ambiguous."""
    d = Path(folder)
    for rel in SEQUENCE_VRS_CANDIDATES:
        if (d / rel).is_file():
            return d / rel
    found = sorted(d.glob("*.vrs"))
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise InputError(f"{d}: {len(found)} VRS files, pass one of them ({', '.join(f.name for f in found[:3])})")
    if find_mps_files(d):
        raise InputError(f"{d}: MPS outputs but no VRS recording (pass the sequence folder that holds the VRS)")
    raise InputError(f"{d}: not a recording folder (no VRS, TLIO imu0_resampled.npy or mario-fg .h5 found)")


def load_any(path: str | os.PathLike, validate: bool = True, ground_truth: bool = True) -> Recording:
    """Read any supported recording (see the module docstring); one-line :class:`InputError` on failure.

    ``ground_truth=False`` reads no ground truth at all (what an estimator must do): an HDF5
    recording's ``/ground_truth`` group is not opened, an Aria recording's MPS files are not
    read, a Blackbird sequence reads only the first timestamp of its ground-truth file (the
    recording's time origin). A TLIO folder stores its IMU rotated into the world with the
    ground-truth attitude, so the loader needs that attitude to rotate it back; only the
    ground-truth positions and velocities are left out there.
    """
    p = require_input(path, folder=True)
    if p.is_dir():
        if is_tlio_folder(p):
            rec = recording_from_tlio(load_tlio(p))
            if not ground_truth:
                rec.ground_truth = None
            if validate:
                validate_recording(rec, str(p))
            return rec
        if (p / BLACKBIRD_IMU_FILE).is_file() and (p / BLACKBIRD_GT_FILE).is_file():
            return load_blackbird(p, validate=validate, ground_truth=ground_truth)
        vrs = find_sequence_vrs(p)
        return _load_vrs(vrs, validate, ground_truth)
    suffix = p.suffix.lower()
    if suffix == VRS_SUFFIX:
        return _load_vrs(p, validate, ground_truth)
    if suffix in RECORDING_SUFFIXES:
        return load_recording(p, validate=validate, ground_truth=ground_truth)
    raise InputError(f"{p}: unknown recording type '{suffix}' (expected .h5, .vrs, an Aria sequence or a TLIO folder)")


def _load_vrs(vrs: Path, validate: bool, ground_truth: bool = True) -> Recording:
    from mario_fg.data.aria import load_vrs

    return load_vrs(vrs, ground_truth="closed_loop" if ground_truth else "none", validate=validate)
