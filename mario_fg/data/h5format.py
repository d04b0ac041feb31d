"""The mario-fg recording file: HDF5, format version 1 (documented in ``docs/recording_format.md``).

Layout::

    /                attrs: format="mario-fg-recording", version=1, start_ns (int64),
                            metadata (JSON string)
    /imu, /imu2      attrs: name; datasets: t_ns (int64), gyro (N,3) rad/s,
                            accel (N,3) m/s^2, T_B_S (4,4), [temperature (N,) degC];
                            attrs gyro_noise_density, accel_noise_density,
                            gyro_bias_random_walk, accel_bias_random_walk (when known)
    /mag             attrs: name, [noise_std uT]; datasets: t_ns, field (N,3) uT, T_B_S
    /baro            attrs: name, [noise_std Pa]; datasets: t_ns, pressure (N,) Pa,
                            [temperature (N,) degC], T_B_S
    /ground_truth    datasets: t_ns, p (N,3) m, q (N,4) wxyz q_W_B, [v (N,3) m/s],
                            [activity (N,) int16]; attr activity_names (JSON list)
    /ground_truth/lower_body   datasets: t_ns, joint_pos (M,9,3) m, joint_rot (M,9,4) wxyz

Times on disk are int64 nanoseconds on the device clock; in memory they are float64
seconds from ``start_ns``. Values are stored as float64, so save -> load is exact for
values and exact to the nanosecond for times.
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from collections.abc import Iterator

import h5py
import numpy as np

from mario_fg.atomic import atomic_path
from mario_fg.data.files import available_memory_bytes, require_input
from mario_fg.data.recording import (
    BaroStream,
    GroundTruth,
    ImuNoise,
    ImuStream,
    LowerBodyPose,
    MagStream,
    Recording,
)
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError

FORMAT_NAME = "mario-fg-recording"
FORMAT_VERSION = 1
INT64_MAX = 2**63 - 1
SIZE_CHECK_MIN_BYTES = 64 * 2**20
"""Datasets above this size (bytes) are checked against their storage and the free memory before reading."""
MAX_COMPRESSION = 1000
"""A dataset storing less than 1/``MAX_COMPRESSION`` of its claimed bytes is taken as a corrupt header
(sensor noise compresses a few times at most; an all-constant stream is the only thing that would beat this)."""
_NOISE_KEYS = ("gyro_noise_density", "accel_noise_density", "gyro_bias_random_walk", "accel_bias_random_walk")


def _to_ns(t: np.ndarray, start_ns: int) -> np.ndarray:
    return start_ns + np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _from_ns(t_ns: np.ndarray, start_ns: int) -> np.ndarray:
    return (np.asarray(t_ns, dtype=np.int64) - start_ns).astype(np.float64) * 1e-9


def _write_times_and_arrays(g: h5py.Group, t: np.ndarray, start_ns: int, arrays: dict) -> None:
    g.create_dataset("t_ns", data=_to_ns(t, start_ns))
    for key, value in arrays.items():
        if value is not None:
            g.create_dataset(key, data=np.asarray(value, dtype=np.float64))


def save_recording(rec: Recording, path: str | os.PathLike) -> None:
    """Write ``rec`` to ``path`` atomically (temporary file, then rename)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT_NAME
        f.attrs["version"] = FORMAT_VERSION
        f.attrs["start_ns"] = np.int64(rec.start_ns)
        f.attrs["metadata"] = json.dumps(rec.metadata, sort_keys=True)
        for role in ("imu", "imu2"):
            s: ImuStream | None = getattr(rec, role)
            if s is None:
                continue
            g = f.create_group(role)
            g.attrs["name"] = s.name
            _write_times_and_arrays(
                g, s.t, rec.start_ns, {"gyro": s.gyro, "accel": s.accel, "T_B_S": s.T_B_S, "temperature": s.temperature}
            )
            if s.noise is not None:
                for key in _NOISE_KEYS:
                    g.attrs[key] = float(getattr(s.noise, key))
        if rec.mag is not None:
            g = f.create_group("mag")
            g.attrs["name"] = rec.mag.name
            if rec.mag.noise_std is not None:
                g.attrs["noise_std"] = float(rec.mag.noise_std)
            _write_times_and_arrays(g, rec.mag.t, rec.start_ns, {"field": rec.mag.field, "T_B_S": rec.mag.T_B_S})
        if rec.baro is not None:
            b = rec.baro
            g = f.create_group("baro")
            g.attrs["name"] = b.name
            if b.noise_std is not None:
                g.attrs["noise_std"] = float(b.noise_std)
            _write_times_and_arrays(
                g, b.t, rec.start_ns, {"pressure": b.pressure, "temperature": b.temperature, "T_B_S": b.T_B_S}
            )
        gt = rec.ground_truth
        if gt is not None:
            g = f.create_group("ground_truth")
            _write_times_and_arrays(g, gt.t, rec.start_ns, {"p": gt.p, "q": gt.q, "v": gt.v})
            if gt.activity is not None:
                g.create_dataset("activity", data=np.asarray(gt.activity, dtype=np.int16))
            g.attrs["activity_names"] = json.dumps(list(gt.activity_names))
            if gt.lower_body is not None:
                lb = g.create_group("lower_body")
                _write_times_and_arrays(
                    lb, gt.lower_body.t, rec.start_ns, {"joint_pos": gt.lower_body.joint_pos, "joint_rot": gt.lower_body.joint_rot}
                )


class _Reader:
    """Reads datasets from an open file, turning every missing or malformed field into one line."""

    def __init__(self, f: h5py.File, source: str):
        self.f = f
        self.source = source

    def fail(self, where: str, problem: str) -> InputError:
        return InputError(f"{self.source}: stream '{where}': {problem}")

    def array(self, group: str, key: str, required: bool = True, rows: slice = slice(None)) -> np.ndarray | None:
        """Dataset ``group/key`` (only ``rows`` of it, for per-sample datasets)."""
        g = self.f.get(group)
        if g is None or key not in g:
            if required:
                raise self.fail(group, f"missing required dataset '{key}'")
            return None
        obj = g[key]
        if not isinstance(obj, h5py.Dataset):
            raise self.fail(group, f"'{key}' is not a dataset")
        if not (np.issubdtype(obj.dtype, np.number) or np.issubdtype(obj.dtype, np.bool_)):
            raise self.fail(group, f"dataset '{key}' is not numeric (dtype {obj.dtype})")
        if rows == slice(None) or obj.ndim == 0:
            self._check_size(group, key, obj)
        try:
            return obj[()] if rows == slice(None) or obj.ndim == 0 else obj[rows]
        except (OSError, ValueError) as exc:
            raise self.fail(group, f"dataset '{key}' is unreadable ({exc})") from exc
        except MemoryError:
            raise self.fail(group, f"dataset '{key}' of shape {obj.shape} does not fit in memory") from None

    def _check_size(self, group: str, key: str, obj: h5py.Dataset) -> None:
        """Refuse a dataset whose claimed size its storage cannot back, or that cannot fit in memory.

        A header can claim any shape (a bit flip, a broken converter): an unallocated or
        nearly empty dataset claiming 10^12 samples must not turn into a 7 TiB allocation.
        """
        nbytes = int(obj.size) * obj.dtype.itemsize
        if nbytes <= SIZE_CHECK_MIN_BYTES:
            return
        stored = obj.id.get_storage_size()
        if stored * MAX_COMPRESSION < nbytes:
            raise self.fail(
                group,
                f"dataset '{key}' claims shape {obj.shape} ({nbytes / 2**30:.3g} GiB) but stores {stored / 2**20:.3g} MiB "
                "(corrupt header or truncated file?)",
            )
        free = available_memory_bytes()
        if free is not None and nbytes > free:
            raise self.fail(
                group,
                f"dataset '{key}' ({nbytes / 2**30:.3g} GiB) is larger than the free memory ({free / 2**30:.3g} GiB): "
                "read it in windows (mario_fg.data.windows.FileWindows)",
            )

    def times(self, group: str, start_ns: int, rows: slice = slice(None)) -> np.ndarray:
        t_ns = self.array(group, "t_ns", rows=rows)
        if not np.issubdtype(t_ns.dtype, np.integer):
            raise self.fail(group, f"'t_ns' must be integer nanoseconds, got {t_ns.dtype}")
        if t_ns.ndim != 1 or len(t_ns) == 0:
            raise self.fail(group, f"'t_ns' must be a non-empty 1-D array, got shape {t_ns.shape}")
        lo, hi = int(t_ns.min()), int(t_ns.max())
        if hi > INT64_MAX or lo - start_ns < -INT64_MAX or hi - start_ns > INT64_MAX:
            raise self.fail(group, f"'t_ns' values [{lo}, {hi}] are out of the int64 nanosecond range from start_ns {start_ns}")
        return _from_ns(t_ns, start_ns)

    def per_sample_length(self, group: str, key: str) -> int | None:
        """Rows claimed by ``group/key`` without reading it (None when absent)."""
        g = self.f.get(group)
        if g is None or key not in g or not isinstance(g[key], h5py.Dataset) or g[key].ndim == 0:
            return None
        return int(g[key].shape[0])

    def check_lengths(self, group: str, keys: tuple[str, ...]) -> None:
        """Every per-sample dataset of ``group`` claims as many rows as ``t_ns`` (checked before reading)."""
        n = self.per_sample_length(group, "t_ns")
        for key in keys:
            m = self.per_sample_length(group, key)
            if n is not None and m is not None and m != n:
                raise self.fail(group, f"'{key}' has {m} rows, 't_ns' has {n}")

    def extrinsic(self, group: str) -> np.ndarray:
        T = self.array(group, "T_B_S", required=False)
        return np.eye(4) if T is None else T

    def attr(self, group: str, key: str, default=None):
        g = self.f[group]
        return g.attrs[key] if key in g.attrs else default

    def float_attr(self, group: str, key: str) -> float | None:
        """Attribute ``key`` of ``group`` as a float (None when absent); a non-number is an error."""
        value = self.attr(group, key)
        if value is None:
            return None
        try:
            return float(np.asarray(value).item())
        except (TypeError, ValueError):
            raise self.fail(group, f"attribute '{key}' is not a number (got {value!r:.40})") from None

    def name(self, group: str) -> str:
        value = self.attr(group, "name", group)
        return value.decode() if isinstance(value, bytes) else str(value)


def _read_imu(r: _Reader, role: str, start_ns: int, rows: slice) -> ImuStream:
    noise = None
    attrs = r.f[role].attrs
    if all(k in attrs for k in _NOISE_KEYS):
        noise = ImuNoise(**{k: r.float_attr(role, k) for k in _NOISE_KEYS})
    r.check_lengths(role, ("gyro", "accel", "temperature"))
    return ImuStream(
        name=r.name(role),
        t=r.times(role, start_ns, rows),
        gyro=r.array(role, "gyro", rows=rows),
        accel=r.array(role, "accel", rows=rows),
        T_B_S=r.extrinsic(role),
        noise=noise,
        temperature=r.array(role, "temperature", required=False, rows=rows),
    )


def read_times(f: h5py.File, source: str, start_ns: int, ground_truth: bool = True) -> dict[str, np.ndarray]:
    """The timestamps (s from ``start_ns``) of every stream of an open file (and the ground truth
    unless ``ground_truth=False``: then ``/ground_truth`` is not opened), by role."""
    if "imu" not in f:
        raise InputError(f"{source}: stream 'imu': missing (the primary IMU is required)")
    r = _Reader(f, source)
    roles = ("imu", "imu2", "mag", "baro") + (("ground_truth",) if ground_truth else ())
    return {role: r.times(role, start_ns) for role in roles if role in f}


def read_names(f: h5py.File, source: str, roles) -> dict[str, str]:
    """The ``name`` attribute of each role's group (the role when unnamed)."""
    r = _Reader(f, source)
    return {role: r.name(role) for role in roles}


def read_sensors(
    f: h5py.File, source: str, start_ns: int, metadata: dict, rows: dict[str, slice] | None = None, roles: tuple[str, ...] | None = None
) -> Recording:
    """The sensor streams of an open file (``rows``: per role, the samples to read; default all;
    ``roles``: the auxiliary streams to read, default every one in the file).

    A malformed primary IMU is an :class:`InputError`; a malformed second IMU, magnetometer or
    barometer is left out with a warning (like :func:`mario_fg.data.validation.validate_recording`).
    """
    r = _Reader(f, source)
    rows = rows or {}
    every = slice(None)
    if "imu" not in r.f:
        raise InputError(f"{r.source}: stream 'imu': missing (the primary IMU is required)")
    rec = Recording(imu=_read_imu(r, "imu", start_ns, rows.get("imu", every)), start_ns=start_ns, metadata=metadata)
    readers = {"imu2": _read_imu, "mag": _read_mag, "baro": _read_baro}
    for role, read in readers.items():
        if role not in r.f or (roles is not None and role not in roles):
            continue
        try:
            setattr(rec, role, read(r, role, start_ns, rows.get(role, every)))
        except InputError as exc:
            warnings.warn(f"{exc}: left out (fix the stream to use it)", stacklevel=2)
    return rec


def _read_mag(r: _Reader, role: str, start_ns: int, sel: slice) -> MagStream:
    r.check_lengths(role, ("field",))
    return MagStream(
        name=r.name(role),
        t=r.times(role, start_ns, sel),
        field=r.array(role, "field", rows=sel),
        T_B_S=r.extrinsic(role),
        noise_std=r.float_attr(role, "noise_std"),
    )


def _read_baro(r: _Reader, role: str, start_ns: int, sel: slice) -> BaroStream:
    r.check_lengths(role, ("pressure", "temperature"))
    return BaroStream(
        name=r.name(role),
        t=r.times(role, start_ns, sel),
        pressure=r.array(role, "pressure", rows=sel),
        temperature=r.array(role, "temperature", required=False, rows=sel),
        T_B_S=r.extrinsic(role),
        noise_std=r.float_attr(role, "noise_std"),
    )


def read_ground_truth(f: h5py.File, source: str, start_ns: int, rows: slice | None = None) -> GroundTruth:
    """``/ground_truth`` of an open file; with ``rows``, only those poses and no lower body or labels."""
    r = _Reader(f, source)
    g = "ground_truth"
    r.check_lengths(g, ("p", "q", "v", "activity"))
    if rows is not None:
        return GroundTruth(
            t=r.times(g, start_ns, rows), p=r.array(g, "p", rows=rows), q=r.array(g, "q", rows=rows), v=r.array(g, "v", False, rows)
        )
    try:
        names = json.loads(r.attr(g, "activity_names", "[]"))
    except (json.JSONDecodeError, TypeError):
        raise r.fail(g, "attribute 'activity_names' is not a JSON list") from None
    if not isinstance(names, list):
        raise r.fail(g, "attribute 'activity_names' is not a JSON list")
    lower_body = None
    if "lower_body" in f[g]:
        lbg = "ground_truth/lower_body"
        lower_body = LowerBodyPose(t=r.times(lbg, start_ns), joint_pos=r.array(lbg, "joint_pos"), joint_rot=r.array(lbg, "joint_rot"))
    activity = r.array(g, "activity", required=False)
    return GroundTruth(
        t=r.times(g, start_ns),
        p=r.array(g, "p"),
        q=r.array(g, "q"),
        v=r.array(g, "v", required=False),
        lower_body=lower_body,
        activity=None if activity is None else activity.astype(np.int64),
        activity_names=tuple(names),
    )


def _integer_attr(f: h5py.File, key: str, default: int, source: str) -> int:
    """Root attribute ``key`` as an exact integer; :class:`InputError` for strings, fractions, NaN."""
    value = f.attrs.get(key, default)
    try:
        x = np.asarray(value).item()
        if isinstance(x, float) and not (np.isfinite(x) and x == int(x)):
            raise ValueError
        return int(x)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{source}: {key} attribute is not an integer (got {value!r:.40})") from None


@contextlib.contextmanager
def open_recording(path: str | os.PathLike) -> Iterator[tuple[h5py.File, int, dict]]:
    """The open file of a recording with its ``start_ns`` and metadata, header checked (:class:`InputError`)."""
    source = str(path)
    p = require_input(path)
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise InputError(f"{source}: not a readable HDF5 file (truncated or corrupt?): {exc}") from exc
    with f:
        try:
            fmt = f.attrs.get("format")
            fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
            if fmt != FORMAT_NAME:
                raise InputError(f"{source}: not a mario-fg recording (format attribute {fmt!r})")
            version = _integer_attr(f, "version", -1, source)
            if version != FORMAT_VERSION:
                raise InputError(f"{source}: unsupported recording format version {version} (this reader: {FORMAT_VERSION})")
            start_ns = _integer_attr(f, "start_ns", 0, source)
            if not -INT64_MAX <= start_ns <= INT64_MAX:
                raise InputError(f"{source}: start_ns attribute {start_ns} is out of the int64 nanosecond range")
            try:
                metadata = json.loads(f.attrs.get("metadata", "{}"))
            except (json.JSONDecodeError, TypeError) as exc:
                raise InputError(f"{source}: metadata attribute is not valid JSON ({getattr(exc, 'msg', exc)})") from exc
            if not isinstance(metadata, dict):
                raise InputError(f"{source}: metadata attribute is JSON but not an object (got {type(metadata).__name__})")
            yield f, start_ns, metadata
        except InputError:
            raise
        except (KeyError, RuntimeError, OSError, ValueError, TypeError) as exc:
            # h5py's errors on a damaged object tree (bad B-tree, misaligned messages, ...)
            raise InputError(f"{source}: corrupt HDF5 structure ({type(exc).__name__}: {exc})") from exc


def load_recording(path: str | os.PathLike, validate: bool = True, ground_truth: bool = True) -> Recording:
    """Read a recording file; raise :class:`InputError` (one line) on any problem.

    ``ground_truth=False`` skips ``/ground_truth`` (an estimator does not need it, and on a
    2-hour recording it is the largest group: about 1 GB of poses at 1 kHz).
    """
    source = str(path)
    with open_recording(path) as (f, start_ns, metadata):
        rec = read_sensors(f, source, start_ns, metadata)
        if ground_truth and "ground_truth" in f:
            rec.ground_truth = read_ground_truth(f, source, start_ns)
    if validate:
        validate_recording(rec, source)
    return rec
