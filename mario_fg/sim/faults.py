"""Sensor faults injected into a simulated recording on request (``SimConfig.faults``).

Each fault is a small dataclass with working defaults; times are seconds from the
recording start. They are applied after the sensors are simulated, in this order: value
faults (IMU bias jump, magnetic disturbance, weather front, pressure step), then clock
offsets, then dropouts. Typical magnitudes and their physical reasons: ``docs/simulator.md``
("Injected faults").

* ``MagDisturbance``: an extra field ``field_w_ut`` (uT, in W) with raised-cosine edges of
  ``ramp_s``, as when walking past a steel beam, an elevator or a radiator; the sensor sees
  ``R_W_S^T B`` (soft iron neglected).
* ``WeatherFront``: a linear pressure ramp of ``delta_pa`` (Pa) over ``duration_s``.
* ``PressureStep``: a persistent pressure step of ``step_pa`` (Pa) at ``t_s`` (door, HVAC).
* ``ImuBiasJump``: a persistent additive jump of the accel (m/s^2) and gyro (rad/s) bias of
  one IMU, in its sensor frame, from ``t_s`` on.
* ``Dropout``: no samples of ``stream`` in [``t_s``, ``t_s + duration_s``).
* ``TimeOffset``: the stamps of ``stream`` are late by ``offset_s`` (stamp = true time +
  offset); samples stamped outside the stream's original span are dropped.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Callable, ClassVar

import numpy as np

from mario_fg.data.recording import Recording
from mario_fg.errors import InputError

STREAMS: tuple[str, ...] = ("imu", "imu2", "mag", "baro")


@dataclass
class MagDisturbance:
    """Strong local magnetic field (uT, in W) for ``duration_s`` from ``t_start_s``."""

    kind: ClassVar[str] = "mag-steel"
    t_start_s: float = 20.0
    duration_s: float = 8.0
    field_w_ut: tuple[float, float, float] = (40.0, -30.0, 20.0)
    ramp_s: float = 1.0


@dataclass
class WeatherFront:
    """Linear pressure ramp of ``delta_pa`` (Pa) over ``duration_s`` from ``t_start_s``."""

    kind: ClassVar[str] = "weather-front"
    t_start_s: float = 10.0
    duration_s: float = 180.0
    delta_pa: float = -300.0


@dataclass
class PressureStep:
    """Persistent pressure step of ``step_pa`` (Pa) at ``t_s``."""

    kind: ClassVar[str] = "pressure-step"
    t_s: float = 30.0
    step_pa: float = 12.0


@dataclass
class ImuBiasJump:
    """Persistent bias jump of one IMU (sensor frame): accel m/s^2, gyro rad/s, from ``t_s``."""

    kind: ClassVar[str] = "imu-bias-jump"
    stream: str = "imu"
    t_s: float = 30.0
    accel_mps2: tuple[float, float, float] = (0.3, 0.0, 0.0)
    gyro_rads: tuple[float, float, float] = (0.0, 0.02, 0.0)


@dataclass
class Dropout:
    """No samples of ``stream`` in [``t_s``, ``t_s + duration_s``)."""

    kind: ClassVar[str] = "dropout"
    stream: str = "imu"
    t_s: float = 30.0
    duration_s: float = 2.0


@dataclass
class TimeOffset:
    """Stamps of ``stream`` late by ``offset_s`` (s)."""

    kind: ClassVar[str] = "time-offset"
    stream: str = "imu2"
    offset_s: float = 0.03


Fault = MagDisturbance | WeatherFront | PressureStep | ImuBiasJump | Dropout | TimeOffset
FAULT_TYPES: dict[str, type] = {c.kind: c for c in (MagDisturbance, WeatherFront, PressureStep, ImuBiasJump, Dropout, TimeOffset)}
_ORDER = {"imu-bias-jump": 0, "mag-steel": 0, "weather-front": 0, "pressure-step": 0, "time-offset": 1, "dropout": 2}
_FIXED_STREAM = {"mag-steel": "mag", "weather-front": "baro", "pressure-step": "baro"}


def fault_stream(fault: Fault) -> str:
    """The stream role (imu, imu2, mag, baro) that ``fault`` changes."""
    return _FIXED_STREAM.get(fault.kind) or fault.stream


def fault_to_dict(fault: Fault) -> dict:
    """JSON-serialisable form, ``{"kind": ..., **fields}``."""
    return {"kind": fault.kind, **asdict(fault)}


def fault_from_dict(d: dict) -> Fault:
    """Inverse of :func:`fault_to_dict`."""
    d = dict(d)
    cls = FAULT_TYPES[d.pop("kind")]
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def parse_fault(spec: str) -> Fault:
    """A fault from ``KIND[:key=value,...]`` (vectors as ``a/b/c``), e.g. ``pressure-step:step_pa=20``."""
    kind, _, rest = spec.partition(":")
    if kind not in FAULT_TYPES:
        raise InputError(f"--fault {spec!r}: unknown fault {kind!r} (choose from {', '.join(FAULT_TYPES)})")
    cls = FAULT_TYPES[kind]
    names = {f.name: f for f in fields(cls)}
    kwargs: dict = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or key not in names:
            raise InputError(f"--fault {spec!r}: expected key=value with key in {', '.join(names)}")
        try:
            if key == "stream":
                kwargs[key] = value
            elif "/" in value:
                kwargs[key] = tuple(float(x) for x in value.split("/"))
            else:
                kwargs[key] = float(value)
        except ValueError:
            raise InputError(f"--fault {spec!r}: {key} must be a number (vectors as a/b/c)") from None
    fault = cls(**kwargs)
    check_fault(fault)
    return fault


def check_fault(fault: Fault) -> None:
    """:class:`InputError` on an unknown stream, a wrong vector length or a negative duration."""
    stream = getattr(fault, "stream", None)
    if stream is not None and stream not in STREAMS:
        raise InputError(f"fault {fault.kind}: unknown stream {stream!r} (choose from {', '.join(STREAMS)})")
    if isinstance(fault, ImuBiasJump) and stream not in ("imu", "imu2"):
        raise InputError(f"fault {fault.kind}: stream must be imu or imu2, got {stream!r}")
    for name in ("field_w_ut", "accel_mps2", "gyro_rads"):
        if hasattr(fault, name) and len(getattr(fault, name)) != 3:
            raise InputError(f"fault {fault.kind}: {name} needs 3 components")
    if getattr(fault, "duration_s", 0.0) < 0 or getattr(fault, "ramp_s", 0.0) < 0:
        raise InputError(f"fault {fault.kind}: durations must be >= 0")


def window_weight(t: np.ndarray, t0: float, duration: float, ramp: float) -> np.ndarray:
    """0..1 weight: 1 inside [t0, t0 + duration], raised-cosine edges of ``ramp`` s outside."""
    d = np.maximum(t0 - t, t - (t0 + duration))
    if ramp <= 0:
        return (d <= 0).astype(np.float64)
    return np.where(d <= 0, 1.0, np.where(d < ramp, 0.5 * (1.0 + np.cos(np.pi * np.clip(d, 0, ramp) / ramp)), 0.0))


def _apply(rec: Recording, fault: Fault, R_W_B: Callable[[np.ndarray], np.ndarray]) -> Recording:
    if isinstance(fault, ImuBiasJump):
        imu = getattr(rec, fault.stream)
        on = (imu.t >= fault.t_s)[:, None]
        new = replace(imu, accel=imu.accel + on * np.asarray(fault.accel_mps2), gyro=imu.gyro + on * np.asarray(fault.gyro_rads))
        return replace(rec, **{fault.stream: new})
    if isinstance(fault, MagDisturbance):
        mag = rec.mag
        w = window_weight(mag.t, fault.t_start_s, fault.duration_s, fault.ramp_s)
        R_W_S = R_W_B(mag.t) @ mag.T_B_S[:3, :3]
        extra_s = np.einsum("nji,j->ni", R_W_S, np.asarray(fault.field_w_ut, dtype=np.float64))
        return replace(rec, mag=replace(mag, field=mag.field + w[:, None] * extra_s))
    if isinstance(fault, WeatherFront):
        baro = rec.baro
        frac = np.clip((baro.t - fault.t_start_s) / max(fault.duration_s, 1e-9), 0.0, 1.0)
        return replace(rec, baro=replace(baro, pressure=baro.pressure + fault.delta_pa * frac))
    if isinstance(fault, PressureStep):
        baro = rec.baro
        return replace(rec, baro=replace(baro, pressure=baro.pressure + fault.step_pa * (baro.t >= fault.t_s)))
    stream = getattr(rec, fault.stream)
    if isinstance(fault, TimeOffset):
        t = stream.t + fault.offset_s
        keep = (t >= stream.t[0]) & (t <= stream.t[-1])
        return replace(rec, **{fault.stream: _subset(replace(stream, t=t), keep)})
    keep = (stream.t < fault.t_s) | (stream.t >= fault.t_s + fault.duration_s)
    return replace(rec, **{fault.stream: _subset(stream, keep)})


def _subset(stream, keep: np.ndarray):
    """The stream with only the samples where ``keep`` (every per-sample array is cut)."""
    n = len(stream.t)
    cut = {f.name: getattr(stream, f.name)[keep] for f in fields(stream) if isinstance(getattr(stream, f.name), np.ndarray) and f.name != "T_B_S" and len(getattr(stream, f.name)) == n}
    return replace(stream, **cut)


def apply_faults(rec: Recording, faults: list[Fault], R_W_B: Callable[[np.ndarray], np.ndarray]) -> Recording:
    """``rec`` with ``faults`` injected; ``R_W_B(t)`` gives the true (N,3,3) device attitude at times t (s).

    :class:`InputError` when a fault names a stream the recording lacks.
    """
    for fault in sorted(faults, key=lambda f: _ORDER[f.kind]):
        check_fault(fault)
        needs = fault_stream(fault)
        if getattr(rec, needs) is None:
            raise InputError(f"fault {fault.kind}: the recording has no {needs} stream")
        rec = _apply(rec, fault, R_W_B)
    return rec
