"""Project Aria VRS recordings (Gen1 and Gen2) as :class:`~mario_fg.data.recording.Recording`.

Needs the optional extra ``projectaria-tools`` (``pip install 'mario-fg[aria]'``), imported
only when a VRS file is read. What is read, and how (see ``docs/real_data.md``):

* ``imu-right`` (primary, Gen1 ~1 kHz, Gen2 800 Hz) and ``imu-left`` (secondary, 800 Hz):
  rectified with the factory calibration, rectified = M⁻¹ (raw − b) per sensor (the model
  of projectaria-tools' ``raw_to_rectified_accel/gyro``, vectorised); m/s², rad/s, °C when
  the sensor reports a temperature (Gen2).
* Time offsets (projectaria-tools, "Temporal Alignment of Aria Sensor Data"): the true value
  at device time t is the sample series at t + dt_Device_Sensor + 0.5 Δt (Δt the nominal
  sampling period), dt from the factory calibration per accelerometer and gyroscope. Each IMU's
  times are moved to the gyroscope's valid instants, t = stamp − dt_gyro − 0.5 Δt, and the
  accelerometer is interpolated onto them. On the Gen1 sample this predicts imu-right 2.16 ms
  behind imu-left; the gyros' cross-fit finds 2.25 ms (``scripts/aria_sensor_check.py``).
  ``mag0``: Gen1 t = stamp − 5 ms (the documented estimate); Gen2 none documented. ``baro0``:
  undetermined, none applied. The shifts added to the stamps (s) are in ``metadata["time_shifts_s"]``.
* ``mag0``: rectified the same way, Tesla → µT.
* ``baro0``: rectified with the factory linear model (slope, offset), Pa; its temperature °C
  when the sensor reports one (Gen2 writes zeros: dropped).
* Extrinsics in the CPF body frame: T_B_S = T_CPF_Device · T_Device_S with T_CPF_Device the
  inverse of the factory ``get_transform_device_cpf()``. The magnetometer and barometer have
  no factory extrinsic. Gen1: ``mag0`` is taken as the device frame turned 180° about its y
  axis (x and z reversed), at the device origin: of the 48 signed axis permutations of the
  device and IMU frames this keeps the Gen1 sample's field most constant while the head
  turns, and gives a dip of +60° (northern mid-latitudes: +50° to +70°); the former
  ``imu-left`` assumption left a 3.7x larger spread and a −12° dip (``results/aria_sensor_check.md``).
  Gen2: ``mag0`` is taken as aligned with the device frame, the frame in which the shared Gen2
  sample's field stays constant while the glasses turn by 36° (its dip, about −8° in a
  65 µT indoor field, cannot confirm the sign).
  The barometer sits at the device origin (only its height matters).
* Times: ``capture_timestamp_ns`` on the device clock; ``Recording.start_ns`` is the first
  sample of any stream read, so every stream starts at t >= 0 s.
* Ground truth: an MPS closed-loop (else open-loop) trajectory found beside the VRS
  (:func:`mario_fg.data.mps.find_mps_files`), converted to the CPF in a Z-up world and
  aligned by the shared device clock (``tracking_timestamp_us``).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mario_fg.data.mps import find_mps_files, ground_truth_from_mps, read_mps_trajectory
from mario_fg.data.recording import BaroStream, ImuStream, MagStream, Recording
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError

PRIMARY_IMU = "imu-right"
SECONDARY_IMU = "imu-left"
MAG_LABEL = "mag0"
BARO_LABEL = "baro0"
TESLA_TO_MICROTESLA = 1e6
INSTALL_HINT = "pip install 'mario-fg[aria]'"


def require_projectaria():
    """The ``projectaria_tools.core`` module; a one-line :class:`InputError` when it is not installed."""
    try:
        from projectaria_tools import core
    except ImportError:
        raise InputError(f"reading Aria VRS files needs projectaria-tools: {INSTALL_HINT}") from None
    return core


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence the C++ log lines projectaria-tools writes to stdout/stderr (file descriptors 1, 2)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


@dataclass
class LinearModel:
    """raw = M · rectified + b (the Aria linear rectification model), vectorised."""

    M: np.ndarray
    b: np.ndarray

    def rectify(self, raw: np.ndarray) -> np.ndarray:
        """Rectified (N,3) values from raw (N,3) readings."""
        return np.linalg.solve(self.M, (raw - self.b).T).T


def _model(m) -> LinearModel:
    return LinearModel(M=np.asarray(m.get_rectification(), dtype=np.float64), b=np.asarray(m.get_bias(), dtype=np.float64))


def open_vrs(path: str | os.PathLike):
    """A projectaria-tools ``VrsDataProvider`` for ``path``; one-line :class:`InputError` if unreadable."""
    core = require_projectaria()
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        with _quiet():
            provider = core.data_provider.create_vrs_data_provider(str(p))
    except RuntimeError as exc:
        raise InputError(f"{p}: not a readable Aria VRS file (truncated or corrupt?): {str(exc).splitlines()[0]}") from None
    if provider is None:
        raise InputError(f"{p}: not a readable Aria VRS file")
    return provider


def factory_extrinsics(calib, device_version: str) -> dict[str, np.ndarray]:
    """T_B_S (4x4, B = CPF) of both IMUs, the magnetometer and the barometer from a device calibration.

    ``device_version`` (``Gen1`` or ``Gen2``) selects the magnetometer frame assumption (module docstring).
    """
    T_cpf_device = np.linalg.inv(calib.get_transform_device_cpf().to_matrix())
    out = {label: T_cpf_device @ calib.get_imu_calib(label).get_transform_device_imu().to_matrix() for label in calib.get_imu_labels()}
    out[MAG_LABEL] = T_cpf_device @ (GEN1_T_DEVICE_MAG if device_version == "Gen1" else np.eye(4))
    out[BARO_LABEL] = T_cpf_device
    return out


GEN1_T_DEVICE_MAG = np.diag([-1.0, 1.0, -1.0, 1.0])
"""Gen1 ``mag0`` in the device frame: turned 180° about device y (module docstring)."""
MAG_FRAME_ASSUMPTION = {"Gen1": "device frame turned 180° about y, at its origin", "Gen2": "aligned with the device frame, at its origin"}
MAG_TIME_OFFSET_S = {"Gen1": 0.005}
"""dt_Device_Mag: the measurement valid at t is the sample stamped t + dt (Gen1 documentation)."""


def _stream_id(provider, label: str):
    sid = provider.get_stream_id_from_label(label)
    if sid is None or provider.get_num_data(sid) == 0:
        return None
    return sid


def _temperature(values: np.ndarray) -> np.ndarray | None:
    """Temperatures (°C) when the sensor reports them, else None (NaN or all zero = not reported)."""
    if len(values) == 0 or not np.all(np.isfinite(values)) or np.all(values == 0.0):
        return None
    return values


def imu_valid_times(stamp_ns: np.ndarray, accel: np.ndarray, dt_accel: float, dt_gyro: float, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Device times (ns) at which the gyro samples are valid, and the accelerometer interpolated there.

    Valid time of a sample stamped s: s − dt − 0.5 ``period_s`` (module docstring), dt per sensor (s).
    """
    t_gyro = stamp_ns - int(round((dt_gyro + 0.5 * period_s) * 1e9))
    if len(stamp_ns) < 2:
        return t_gyro, accel
    shift_ns = (dt_accel - dt_gyro) * 1e9
    t_accel = (stamp_ns - stamp_ns[0]) - shift_ns
    grid = (t_gyro - t_gyro[0]).astype(np.float64)
    return t_gyro, np.column_stack([np.interp(grid, t_accel, accel[:, k]) for k in range(3)])


def _read_imu(provider, calib, label: str, sid, T_B_S: np.ndarray) -> tuple[np.ndarray, ImuStream]:
    n = provider.get_num_data(sid)
    t_ns = np.empty(n, dtype=np.int64)
    raw = np.empty((n, 6))
    temp = np.empty(n)
    valid = np.empty(n, dtype=bool)
    for i in range(n):
        d = provider.get_imu_data_by_index(sid, i)
        t_ns[i] = d.capture_timestamp_ns
        raw[i, :3] = d.accel_msec2
        raw[i, 3:] = d.gyro_radsec
        temp[i] = d.temperature
        valid[i] = d.accel_valid and d.gyro_valid
    ic = calib.get_imu_calib(label)
    accel = _model(ic.get_accel_model()).rectify(raw[valid, :3])
    gyro = _model(ic.get_gyro_model()).rectify(raw[valid, 3:])
    period = 1.0 / float(provider.get_nominal_rate_hz(sid))
    t_valid, accel = imu_valid_times(
        t_ns[valid], accel, float(ic.get_time_offset_sec_device_accel()), float(ic.get_time_offset_sec_device_gyro()), period
    )
    stream = ImuStream(name=label, t=np.empty(0), gyro=gyro, accel=accel, T_B_S=T_B_S, temperature=_temperature(temp[valid]))
    return t_valid, stream


def _read_mag(provider, calib, sid, T_B_S: np.ndarray, offset_s: float) -> tuple[np.ndarray, MagStream]:
    n = provider.get_num_data(sid)
    t_ns = np.empty(n, dtype=np.int64)
    raw = np.empty((n, 3))
    valid = np.empty(n, dtype=bool)
    for i in range(n):
        d = provider.get_magnetometer_data_by_index(sid, i)
        t_ns[i] = d.capture_timestamp_ns
        raw[i] = d.mag_tesla
        valid[i] = d.mag_valid
    field = _model(calib.get_magnetometer_calib(MAG_LABEL).get_model()).rectify(raw[valid]) * TESLA_TO_MICROTESLA
    return t_ns[valid] - int(round(offset_s * 1e9)), MagStream(name=MAG_LABEL, t=np.empty(0), field=field, T_B_S=T_B_S)


def _read_baro(provider, calib, sid, T_B_S: np.ndarray) -> tuple[np.ndarray, BaroStream]:
    n = provider.get_num_data(sid)
    t_ns = np.empty(n, dtype=np.int64)
    pressure = np.empty(n)
    temp = np.empty(n)
    for i in range(n):
        d = provider.get_barometer_data_by_index(sid, i)
        t_ns[i] = d.capture_timestamp_ns
        pressure[i] = d.pressure
        temp[i] = d.temperature
    bc = calib.get_barometer_calib(BARO_LABEL)
    pressure = pressure * bc.get_slope() + bc.get_offset_pa()
    return t_ns, BaroStream(name=BARO_LABEL, t=np.empty(0), pressure=pressure, temperature=_temperature(temp), T_B_S=T_B_S)


def _calibration_metadata(calib) -> dict:
    imus = {}
    for label in calib.get_imu_labels():
        ic = calib.get_imu_calib(label)
        imus[label] = {
            "accel_bias": np.asarray(ic.get_accel_model().get_bias()).tolist(),
            "gyro_bias": np.asarray(ic.get_gyro_model().get_bias()).tolist(),
            "time_offset_s_device_accel": float(ic.get_time_offset_sec_device_accel()),
            "time_offset_s_device_gyro": float(ic.get_time_offset_sec_device_gyro()),
        }
    return {
        "T_device_cpf": calib.get_transform_device_cpf().to_matrix().tolist(),
        "origin": calib.get_origin_label(),
        "imu_factory": imus,
    }


def load_vrs(
    path: str | os.PathLike,
    mps_folder: str | os.PathLike | None = None,
    ground_truth: str = "closed_loop",
    validate: bool = True,
) -> Recording:
    """Read an Aria VRS file (Gen1 or Gen2) with its factory calibration.

    MPS ground truth comes from ``mps_folder`` when given, else from the MPS files found
    beside the VRS (``ground_truth``: ``closed_loop`` falls back to ``open_loop``; ``none``
    skips it). :class:`InputError` (one line) on unreadable files, missing streams, or an MPS
    trajectory that does not overlap the recording in device time.
    """
    if ground_truth not in ("closed_loop", "open_loop", "none"):
        raise ValueError(f"ground_truth must be closed_loop, open_loop or none, got {ground_truth!r}")
    source = str(path)
    provider = open_vrs(path)
    with _quiet():
        calib = provider.get_device_calibration()
        if calib is None:
            raise InputError(f"{source}: no device calibration in the VRS file")
        version = str(provider.get_device_version()).split(".")[-1]
        ext = factory_extrinsics(calib, version)
        sids = {label: _stream_id(provider, label) for label in (PRIMARY_IMU, SECONDARY_IMU, MAG_LABEL, BARO_LABEL)}
        if sids[PRIMARY_IMU] is None:
            raise InputError(f"{source}: stream '{PRIMARY_IMU}': missing or empty (the primary IMU is required)")
        times: dict[str, np.ndarray] = {}
        streams: dict[str, ImuStream | MagStream | BaroStream] = {}
        times["imu"], streams["imu"] = _read_imu(provider, calib, PRIMARY_IMU, sids[PRIMARY_IMU], ext[PRIMARY_IMU])
        if sids[SECONDARY_IMU] is not None:
            times["imu2"], streams["imu2"] = _read_imu(provider, calib, SECONDARY_IMU, sids[SECONDARY_IMU], ext[SECONDARY_IMU])
        if sids[MAG_LABEL] is not None:
            times["mag"], streams["mag"] = _read_mag(provider, calib, sids[MAG_LABEL], ext[MAG_LABEL], MAG_TIME_OFFSET_S.get(version, 0.0))
        if sids[BARO_LABEL] is not None:
            times["baro"], streams["baro"] = _read_baro(provider, calib, sids[BARO_LABEL], ext[BARO_LABEL])
        nominal = {label: float(provider.get_nominal_rate_hz(sid)) for label, sid in sids.items() if sid is not None}
        meta_calib = _calibration_metadata(calib)
    shifts = {label: f["time_offset_s_device_gyro"] + 0.5 / nominal[label] for label, f in meta_calib["imu_factory"].items() if label in nominal}
    shifts[MAG_LABEL] = MAG_TIME_OFFSET_S.get(version, 0.0)
    if len(times["imu"]) == 0:
        raise InputError(f"{source}: stream '{PRIMARY_IMU}': no valid samples")
    start_ns = int(min(t[0] for t in times.values() if len(t)))
    for role, s in streams.items():
        s.t = (times[role] - start_ns) * 1e-9
    metadata = {
        "source": f"aria vrs ({source})",
        "device_version": version,
        "nominal_rate_hz": nominal,
        "rectification": "factory",
        "calibration": meta_calib,
        "time_shifts_s": {k: -v for k, v in shifts.items()},
        "assumptions": {"mag0": MAG_FRAME_ASSUMPTION.get(version, MAG_FRAME_ASSUMPTION["Gen2"]), "baro0": "at the device origin"},
    }
    rec = Recording(start_ns=start_ns, metadata=metadata, **streams)
    if ground_truth != "none":
        _attach_mps(rec, Path(path), mps_folder, ground_truth, np.asarray(meta_calib["T_device_cpf"]))
    if validate:
        validate_recording(rec, source)
    return rec


def _attach_mps(rec: Recording, vrs: Path, mps_folder: str | os.PathLike | None, kind: str, T_device_cpf: np.ndarray) -> None:
    """Attach the MPS trajectory found for ``vrs`` as ground truth (nothing when none is found)."""
    if mps_folder is not None:
        files = find_mps_files(mps_folder, vrs.stem)
        if not files:
            raise InputError(f"{mps_folder}: no MPS trajectory files found")
    else:
        files = find_mps_files(vrs.parent, vrs.stem) or find_mps_files(vrs.parent.parent, vrs.stem)
    order = ("closed_loop", "open_loop") if kind == "closed_loop" else ("open_loop",)
    path = next((files[k] for k in order if k in files), None)
    if path is None:
        return
    traj = read_mps_trajectory(path)
    gt, meta = ground_truth_from_mps(traj, T_device_cpf, rec.start_ns)
    t0, t1 = rec.imu.t[0], rec.imu.t[-1]
    if gt.t[-1] < t0 or gt.t[0] > t1:
        raise InputError(
            f"{path}: MPS trajectory (device time {traj.t_ns[0] * 1e-9:.3f}-{traj.t_ns[-1] * 1e-9:.3f} s) does not overlap "
            f"the VRS recording ({(rec.start_ns * 1e-9 + t0):.3f}-{(rec.start_ns * 1e-9 + t1):.3f} s): not the same recording?"
        )
    rec.ground_truth = gt
    rec.metadata["ground_truth"] = {"file": str(path), **meta}
    if "online_calibration" in files:
        rec.metadata["online_calibration_file"] = str(files["online_calibration"])
