"""Checks shared by the subcommands: option value types and input/output paths.

Option types (``type=`` of ``argparse``): :func:`positive_float`, :func:`non_negative_int`,
:func:`float_in` ... reject NaN, Inf, negative and out-of-range values as one argparse line
(``mario-fg CMD: error: argument --lag: ...``, exit 2).

Paths: a subcommand declares which arguments are inputs and which are outputs
(:func:`declare_paths` in its ``register``); :func:`check_declared_paths` (called by the CLI before
the command runs) refuses an output that is empty, an existing folder, in a folder that cannot
be written, the same file as an input (any spelling, symlink or hard link) or as another
output, or inside an output folder, so that no command overwrites what it reads.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from mario_fg.errors import InputError

OUTPUT_FILE = "file"
OUTPUT_FOLDER = "folder"
RESERVED_INPUT_NAMES = frozenset(
    {"imu0_resampled.npy", "imu0_resampled_description.json", "calibration.json", "data.hdf5", "stamped_groundtruth_imu.txt"}
)
"""Files the folder readers load (TLIO, Blackbird): an output may not replace them inside an input folder."""


# ---- option types ------------------------------------------------------------------------------


def _number(text: str, kind: type) -> float | int:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a{'n integer' if kind is int else ' number'}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def float_in(lo: float, hi: float, unit: str = "") -> Callable[[str], float]:
    """An argparse type: a finite float in [lo, hi]."""

    def parse(text: str) -> float:
        value = _number(text, float)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text} is out of range: must be in [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
        return value

    parse.__name__ = "number"
    return parse


def positive_float(text: str) -> float:
    """An argparse type: a finite float > 0."""
    value = _number(text, float)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be > 0")
    return value


def non_negative_float(text: str) -> float:
    """An argparse type: a finite float >= 0."""
    value = _number(text, float)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be >= 0")
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be >= 1")
    return value


def non_negative_int(text: str) -> int:
    """An argparse type: an integer >= 0 (seeds: numpy takes no negative seed)."""
    value = _number(text, int)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be >= 0")
    return value


KEYFRAME_HZ = float_in(0.1, 1000.0, "Hz")
"""``--keyframe-hz``: below 0.1 Hz a keyframe interval is longer than any IMU integrates well."""


# ---- paths -----------------------------------------------------------------------------------------


def declare_paths(parser: argparse.ArgumentParser, inputs: Iterable[str] = (), outputs: Iterable[str] = (), folders: Iterable[str] = ()) -> None:
    """Record which ``dest`` names of ``parser`` are input paths, output files and output folders."""
    parser.set_defaults(_path_inputs=tuple(inputs), _path_outputs=tuple(outputs), _path_folders=tuple(folders))


def _flag(dest: str) -> str:
    return dest if dest in ("recording", "trial", "file") else "--" + dest.replace("_", "-")


def _same_file(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    real, base = os.path.realpath(path), os.path.realpath(folder)
    return real != base and os.path.commonpath([real, base]) == base


def check_writable_folder(folder: Path, what: str) -> None:
    """``folder`` (made if missing) must accept a new file: a real test write, which root cannot bypass."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise InputError(f"{what} {folder}: {probe} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".mario-fg-write-test.", dir=probe)
    except OSError as exc:
        raise InputError(f"{what}: cannot write in {probe} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)


def check_output(path: str, what: str, folder: bool = False) -> Path:
    """One output path: not empty, not an existing folder (for a file; an existing file for a folder), writable."""
    if path is None or str(path).strip() == "":
        raise InputError(f"{what}: empty path")
    p = Path(path)
    if not folder and p.is_dir():
        raise InputError(f"{what} {p}: is an existing folder (give a file name)")
    if folder and p.exists() and not p.is_dir():
        raise InputError(f"{what} {p}: is an existing file (give a folder)")
    check_writable_folder(p if folder else p.parent, what)
    return p


def check_paths(inputs: dict[str, str], outputs: dict[str, str], folders: dict[str, str] | None = None) -> None:
    """Refuse outputs that would overwrite an input or each other (see the module docstring).

    ``inputs``, ``outputs`` (files) and ``folders`` (output folders) map an option label (e.g.
    ``--out``) to its path; absent options are left out by the caller.
    """
    folders = folders or {}
    ins = {k: Path(v) for k, v in inputs.items() if v not in (None, "")}
    outs = {k: check_output(v, k) for k, v in outputs.items()}
    dirs = {k: check_output(v, k, folder=True) for k, v in folders.items()}
    for o, op in outs.items():
        for i, ip in ins.items():
            if _same_file(op, ip):
                raise InputError(f"{o} {op}: is the input {i}; writing it would destroy the input (choose another path)")
            if ip.is_dir() and _inside(op, ip) and (op.name in RESERVED_INPUT_NAMES or op.suffix.lower() == ".vrs"):
                raise InputError(f"{o} {op}: would replace {op.name} of the input folder {i} (choose another path)")
        for d, dp in dirs.items():
            if _same_file(op, dp) or _inside(op, dp):
                raise InputError(f"{o} {op}: is inside the output folder {d} {dp}, which the command writes (choose another path)")
    labels = list(outs.items())
    for k, (a, ap) in enumerate(labels):
        for b, bp in labels[k + 1 :]:
            if _same_file(ap, bp):
                raise InputError(f"{b} {bp}: is the same file as {a}; each output needs its own path")
    for d, dp in dirs.items():
        for i, ip in ins.items():
            if _same_file(dp, ip) or (ip.exists() and _inside(ip, dp)):
                raise InputError(f"{d} {dp}: holds the input {i} {ip}; writing there could destroy it (choose another folder)")


def check_declared_paths(args: argparse.Namespace) -> None:
    """:func:`check_paths` over the arguments a subcommand declared with :func:`declare_paths`."""

    def present(names: tuple[str, ...]) -> dict[str, str]:
        return {_flag(n): getattr(args, n) for n in names if getattr(args, n, None) is not None}

    inputs = present(getattr(args, "_path_inputs", ()))
    outputs = present(getattr(args, "_path_outputs", ()))
    folders = present(getattr(args, "_path_folders", ()))
    if inputs or outputs or folders:
        check_paths(inputs, outputs, folders)
