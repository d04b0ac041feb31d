"""Activities and their random schedules; named scenarios.

A schedule is a list of :class:`Segment` (activity, duration s, travel speed m/s, total
heading change rad, and per-activity geometry such as stair risers). Scenarios:

* ``walk``: walking at varying speed along curves, turns in place, short stops.
* ``stairs``: walking between flights of stairs up and down (risers 0.15-0.18 m).
* ``office``: standing, sitting down at a desk, long sitting with head motion, standing up,
  short walks.
* ``mixed``: everything chained at random (long Nymeria-like sessions).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from mario_fg.errors import InputError
from mario_fg.sim.config import SCENARIOS
from mario_fg.sim.person import Subject

ACTIVITY_NAMES: tuple[str, ...] = (
    "stand",
    "walk",
    "turn",
    "sit_down",
    "sit",
    "stand_up",
    "stairs_up",
    "stairs_down",
    "ramp_up",
    "ramp_down",
    "jog",
    "side_step",
)
GAIT_ACTIVITIES = frozenset({"walk", "turn", "stairs_up", "stairs_down", "ramp_up", "ramp_down", "jog", "side_step"})


@dataclass
class Segment:
    """One activity bout: ``duration`` s, ``speed`` m/s along the travel direction,
    ``turn`` rad of heading change, ``cadence`` steps/s, ``lateral`` (+1 left, -1 right,
    0 forward travel), ``riser``/``tread`` m for stairs, ``slope`` rad for ramps."""

    activity: str
    duration: float
    speed: float = 0.0
    turn: float = 0.0
    cadence: float = 0.0
    lateral: float = 0.0
    riser: float = 0.0
    tread: float = 0.0
    slope: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def _walk(rng: np.random.Generator, s: Subject, dur: tuple[float, float] = (6.0, 40.0)) -> Segment:
    v = s.preferred_speed * rng.uniform(0.7, 1.2)
    return Segment(
        "walk",
        rng.uniform(*dur),
        speed=v,
        turn=rng.normal(0.0, 0.8),
        cadence=s.cadence * (v / s.preferred_speed) ** 0.5,
    )


def _stand(rng: np.random.Generator, dur: tuple[float, float] = (2.0, 12.0)) -> Segment:
    return Segment("stand", rng.uniform(*dur))


def _turn(rng: np.random.Generator) -> Segment:
    angle = rng.choice([-1.0, 1.0]) * rng.uniform(np.pi / 2, np.pi)
    return Segment("turn", 1.0 + abs(angle) / 1.6, turn=float(angle), cadence=1.7)


def _sit_block(rng: np.random.Generator, dur: tuple[float, float] = (10.0, 90.0)) -> list[Segment]:
    return [
        Segment("stand", 1.0),
        Segment("sit_down", rng.uniform(1.8, 2.6)),
        Segment("sit", rng.uniform(*dur)),
        Segment("stand_up", rng.uniform(1.8, 2.6)),
        Segment("stand", rng.uniform(1.0, 3.0)),
    ]


def _stairs(rng: np.random.Generator, s: Subject, up: bool) -> Segment:
    riser, tread = rng.uniform(0.15, 0.18), rng.uniform(0.27, 0.31)
    n = int(rng.integers(8, 17))
    cadence = s.cadence * rng.uniform(0.8, 0.9) * (1.0 if up else 1.05)
    return Segment(
        "stairs_up" if up else "stairs_down",
        (n + 0.5) / cadence,
        speed=tread * cadence,
        cadence=cadence,
        riser=riser,
        tread=tread,
        extra={"treads": n},
    )


def _ramp(rng: np.random.Generator, s: Subject, up: bool) -> Segment:
    v = s.preferred_speed * rng.uniform(0.8, 1.0)
    return Segment(
        "ramp_up" if up else "ramp_down",
        rng.uniform(5.0, 12.0) / v,
        speed=v,
        cadence=s.cadence * (v / s.preferred_speed) ** 0.5,
        slope=np.deg2rad(rng.uniform(3.0, 7.0)) * (1 if up else -1),
    )


def _jog(rng: np.random.Generator, s: Subject) -> Segment:
    v = rng.uniform(2.2, 3.0) * s.height / 1.75
    return Segment("jog", rng.uniform(5.0, 20.0), speed=v, turn=rng.normal(0.0, 0.4), cadence=rng.uniform(2.5, 2.85))


def _side_step(rng: np.random.Generator) -> Segment:
    return Segment("side_step", rng.uniform(2.0, 4.0), speed=0.45, cadence=1.6, lateral=float(rng.choice([-1.0, 1.0])))


def _stairs_block(rng: np.random.Generator, s: Subject) -> list[Segment]:
    up = bool(rng.random() < 0.5)
    return [
        _walk(rng, s, (3.0, 6.0)),
        _stairs(rng, s, up),
        _walk(rng, s, (2.0, 4.0)),
        _stand(rng, (1.0, 3.0)),
        _turn(rng),
        _walk(rng, s, (2.0, 4.0)),
        _stairs(rng, s, not up),
        _walk(rng, s, (3.0, 6.0)),
    ]


def _ramp_block(rng: np.random.Generator, s: Subject) -> list[Segment]:
    up = bool(rng.random() < 0.5)
    return [_walk(rng, s, (3.0, 6.0)), _ramp(rng, s, up), _walk(rng, s, (3.0, 8.0))]


def _block(scenario: str, rng: np.random.Generator, s: Subject) -> list[Segment]:
    """One random chunk of the scenario's activity mix."""
    if scenario == "walk":
        r = rng.random()
        if r < 0.6:
            return [_walk(rng, s)]
        if r < 0.8:
            return [_stand(rng, (1.0, 5.0)), _turn(rng)]
        return [_stand(rng, (2.0, 8.0))]
    if scenario == "stairs":
        return _stairs_block(rng, s) + [_stand(rng, (1.0, 4.0))]
    if scenario == "office":
        r = rng.random()
        if r < 0.4:
            return _sit_block(rng, (20.0, 120.0))
        if r < 0.75:
            return [_walk(rng, s, (3.0, 12.0)), _stand(rng, (2.0, 6.0)), _turn(rng)]
        return [_stand(rng, (5.0, 25.0))]
    choices = ("walk", "stand", "turn", "sit", "stairs", "ramp", "jog", "side_step")
    weights = np.array([0.30, 0.10, 0.10, 0.12, 0.14, 0.08, 0.08, 0.08])
    kind = choices[int(rng.choice(len(choices), p=weights / weights.sum()))]
    if kind == "walk":
        return [_walk(rng, s)]
    if kind == "stand":
        return [_stand(rng)]
    if kind == "turn":
        return [_stand(rng, (1.0, 3.0)), _turn(rng)]
    if kind == "sit":
        return _sit_block(rng)
    if kind == "stairs":
        return _stairs_block(rng, s)
    if kind == "ramp":
        return _ramp_block(rng, s)
    if kind == "jog":
        return [_walk(rng, s, (2.0, 4.0)), _jog(rng, s), _walk(rng, s, (2.0, 4.0))]
    return [_stand(rng, (1.0, 2.0)), _side_step(rng), _stand(rng, (1.0, 2.0))]


def make_schedule(scenario: str, duration: float, subject: Subject, rng: np.random.Generator) -> list[Segment]:
    """A random activity schedule of exactly ``duration`` seconds (the last bout is cut).

    Every schedule starts with 2 s of standing (a still start, as recordings usually have).
    """
    if scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {scenario!r} (choose from {', '.join(SCENARIOS)})")
    if not duration > 0:
        raise InputError(f"duration must be positive, got {duration}")
    segs = [Segment("stand", 2.0)]
    total = 2.0
    while total < duration:
        for seg in _block(scenario, rng, subject):
            segs.append(seg)
            total += seg.duration
    excess = total - duration
    while excess > 0:
        last = segs[-1]
        if last.duration > excess:
            last.duration -= excess
            break
        excess -= last.duration
        segs.pop()
    return segs
