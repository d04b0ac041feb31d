"""Simulated subjects: body dimensions scaled from height, gait and head-motion style.

Segment lengths follow Winter's anthropometric proportions (Biomechanics and Motor Control
of Human Movement): hip joint 0.530 H, knee 0.285 H, ankle 0.039 H, shoulder 0.818 H,
eyes 0.936 H, foot length 0.152 H. Lengths in metres, speeds in m/s, cadence in steps/s,
angles in radians.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Subject:
    """One simulated person (all lengths m, speeds m/s, cadence steps/s, angles rad)."""

    subject_id: int
    height: float
    thigh: float
    shank: float
    ankle_height: float
    foot_length: float
    hip_half_width: float
    pelvis_above_hip: float
    trunk: float
    eye_up: float
    eye_forward: float
    preferred_speed: float
    cadence: float
    asymmetry: float
    """Relative step-length difference between the left and right leg (signed)."""
    trunk_lean: float
    head_pitch_bias: float
    look_around_std: float
    look_rate_hz: float
    nod_std: float
    bob_gain: float

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def leg_length(self) -> float:
        return self.thigh + self.shank


def make_subject(subject_id: int, height: float = 1.75, **overrides: float) -> Subject:
    """A subject of the given height with average (population-mean) style parameters."""
    s = 1.0 if height <= 0 else height / 1.75
    params = dict(
        subject_id=subject_id,
        height=height,
        thigh=0.245 * height,
        shank=0.246 * height,
        ankle_height=0.039 * height,
        foot_length=0.152 * height,
        hip_half_width=0.05 * height,
        pelvis_above_hip=0.03 * height,
        trunk=0.818 * height - 0.56 * height,
        eye_up=0.118 * height,
        eye_forward=0.055 * height,
        preferred_speed=1.35 * np.sqrt(s),
        cadence=1.85,
        asymmetry=0.0,
        trunk_lean=0.05,
        head_pitch_bias=0.12,
        look_around_std=0.45,
        look_rate_hz=0.25,
        nod_std=0.08,
        bob_gain=1.0,
    )
    params.update(overrides)
    return Subject(**params)


def sample_subject(subject_id: int, population_seed: int = 0) -> Subject:
    """Draw a subject deterministically from ``(subject_id, population_seed)``.

    Height ~ N(1.72, 0.09) m clipped to [1.50, 1.98]; speed, cadence, asymmetry and
    head style are drawn around population means.
    """
    rng = np.random.default_rng([subject_id, population_seed, 0x5B])
    height = float(np.clip(rng.normal(1.72, 0.09), 1.50, 1.98))
    s = height / 1.75
    return make_subject(
        subject_id,
        height,
        preferred_speed=float(np.clip(rng.normal(1.33, 0.12), 1.0, 1.7) * np.sqrt(s)),
        cadence=float(np.clip(rng.normal(1.85, 0.08), 1.6, 2.1)),
        asymmetry=float(rng.normal(0.0, 0.02)),
        trunk_lean=float(rng.normal(0.05, 0.03)),
        head_pitch_bias=float(rng.normal(0.12, 0.06)),
        look_around_std=float(rng.uniform(0.2, 0.7)),
        look_rate_hz=float(rng.uniform(0.1, 0.45)),
        nod_std=float(rng.uniform(0.03, 0.12)),
        bob_gain=float(rng.uniform(0.7, 1.3)),
    )
