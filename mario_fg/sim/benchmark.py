"""Synthetic benchmark: recordings for many subjects and seeds, split train/val/test by subject.

Layout of the output folder: ``<split>/<name>.h5`` recordings, TLIO-style split lists
``train_list.txt``, ``val_list.txt``, ``test_list.txt`` (one ``<split>/<name>`` per line) and
``manifest.json`` (subjects per split, scenario mix, durations, seeds). A subject appears in
exactly one split, so test subjects are unseen in training.

With ``BenchmarkSpec.vary`` every recording also draws, from (master seed, subject, index), the
person's leg length independently of height (x N(1, 0.04)), the device fit (roll, pitch, yaw
offsets N(0, 2 / 4 / 2 deg)) and the sensor errors' spread (turn-on biases of both IMUs x
lognormal(0, 0.5), white noise x U(0.8, 1.5)). :data:`PROTOCOL` is the project's benchmark
protocol (``protocol_root``): 30 training, 6 validation and 10 test subjects, 2 recordings of
300 s each (7.7 h in all; the test split: 10 unseen people x 2 x 5 min, the scenarios
cycling over mixed / walk / stairs / office, which cover walking, turning, stairs, ramps, standing,
sitting down and up, side-stepping and jogging).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mario_fg.atomic import write_text_atomic
from mario_fg.data.h5format import save_recording
from mario_fg.errors import InputError
from mario_fg.sim.config import SCENARIOS, ImuConfig, SimConfig
from mario_fg.sim.simulate import simulate_recording

SPLITS = ("train", "val", "test")


@dataclass
class BenchmarkSpec:
    """Subjects, recordings per subject, duration (s), scenarios cycled, split fractions, master seed."""

    subjects: int = 10
    recordings_per_subject: int = 2
    duration: float = 600.0
    scenarios: tuple[str, ...] = ("mixed", "walk", "stairs", "office")
    fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
    seed: int = 0
    vary: bool = False
    """Per-recording leg length, device fit and sensor-error spread (module docstring)."""
    split_counts: tuple[int, int, int] | None = None
    """Subjects in (train, val, test), overriding ``fractions`` (their sum must be ``subjects``)."""


PROTOCOL = BenchmarkSpec(subjects=46, recordings_per_subject=2, duration=300.0, seed=1, vary=True, split_counts=(30, 6, 10))
"""The benchmark protocol: 30 / 6 / 10 subjects (train / val / test) x 2 recordings x 300 s, varied."""


def _scaled_imu(imu: ImuConfig, bias: float, noise: float) -> ImuConfig:
    return replace(
        imu,
        gyro_turn_on_bias_std=imu.gyro_turn_on_bias_std * bias,
        accel_turn_on_bias_std=imu.accel_turn_on_bias_std * bias,
        gyro_noise_density=imu.gyro_noise_density * noise,
        accel_noise_density=imu.accel_noise_density * noise,
    )


def recording_config(spec: BenchmarkSpec, subject: int, seed: int, scenario: str) -> SimConfig:
    """The simulator configuration of one benchmark recording (with ``spec.vary``: drawn variations)."""
    cfg = SimConfig(scenario=scenario, duration=spec.duration, seed=seed, subject_id=subject)
    if not spec.vary:
        return cfg
    rng = np.random.default_rng([spec.seed, subject, seed, 0xF17])
    leg = float(np.clip(rng.normal(1.0, 0.04), 0.9, 1.1))
    fit = (float(rng.normal(0.0, 2.0)), float(rng.normal(0.0, 4.0)), float(rng.normal(0.0, 2.0)))
    bias = float(np.exp(rng.normal(0.0, 0.5)))
    noise = float(rng.uniform(0.8, 1.5))
    return replace(cfg, leg_scale=leg, fit_rpy_deg=fit, imu=_scaled_imu(cfg.imu, bias, noise), imu2=_scaled_imu(cfg.imu2, bias, noise))


def split_subjects(
    n: int, fractions: tuple[float, float, float], seed: int, counts: tuple[int, int, int] | None = None
) -> dict[str, list[int]]:
    """Assign subject ids 0..n-1 to splits (shuffled by ``seed``); val and test get at least one each when n >= 3
    (``counts``: exactly that many subjects per split)."""
    if n < 1:
        raise InputError(f"need at least one subject, got {n}")
    ids = np.random.default_rng([seed, 0xB3]).permutation(n).tolist()
    n_val = max(1 if n >= 3 else 0, int(round(fractions[1] * n)))
    n_test = max(1 if n >= 2 else 0, int(round(fractions[2] * n)))
    n_train = max(0, n - n_val - n_test)
    if counts is not None:
        if sum(counts) != n or min(counts) < 0:
            raise InputError(f"split counts {counts} must be >= 0 and sum to the {n} subjects")
        n_train, n_val, n_test = counts
    return {
        "train": sorted(ids[:n_train]),
        "val": sorted(ids[n_train : n_train + n_val]),
        "test": sorted(ids[n_train + n_val :]),
    }


def generate_benchmark(folder: str | os.PathLike, spec: BenchmarkSpec, progress: bool = True) -> dict:
    """Simulate and save every recording of ``spec`` under ``folder``; returns the manifest."""
    for sc in spec.scenarios:
        if sc not in SCENARIOS:
            raise InputError(f"unknown scenario {sc!r} (choose from {', '.join(SCENARIOS)})")
    out = Path(folder)
    splits = split_subjects(spec.subjects, spec.fractions, spec.seed, spec.split_counts)
    jobs = []
    for split, ids in splits.items():
        for sid in ids:
            for k in range(spec.recordings_per_subject):
                seed = spec.seed * 100_000 + sid * 100 + k
                jobs.append((split, sid, seed, spec.scenarios[(sid + k) % len(spec.scenarios)]))
    lists: dict[str, list[str]] = {s: [] for s in SPLITS}
    entries = []
    for split, sid, seed, scenario in tqdm(jobs, desc="benchmark", unit="rec", disable=not progress):
        name = f"subj{sid:03d}_seed{seed}_{scenario}"
        cfg = recording_config(spec, sid, seed, scenario)
        save_recording(simulate_recording(cfg), out / split / f"{name}.h5")
        lists[split].append(f"{split}/{name}")
        entry = {"split": split, "subject": sid, "seed": seed, "scenario": scenario, "file": f"{split}/{name}.h5"}
        if spec.vary:
            entry["variation"] = {"leg_scale": cfg.leg_scale, "fit_rpy_deg": list(cfg.fit_rpy_deg),
                                  "gyro_turn_on_bias_std": cfg.imu.gyro_turn_on_bias_std,
                                  "accel_turn_on_bias_std": cfg.imu.accel_turn_on_bias_std,
                                  "gyro_noise_density": cfg.imu.gyro_noise_density}
        entries.append(entry)
    for split in SPLITS:
        write_text_atomic(out / f"{split}_list.txt", "".join(f"{x}\n" for x in lists[split]))
    manifest = {
        "subjects": splits,
        "recordings": entries,
        "duration_s": spec.duration,
        "scenarios": list(spec.scenarios),
        "master_seed": spec.seed,
        "spec": asdict(spec),
    }
    write_text_atomic(out / "manifest.json", json.dumps(manifest, indent=2))
    return manifest


def spec_key(spec: BenchmarkSpec) -> str:
    """Short hash of ``spec`` (the cache folder's name; the fields added later count only when set)."""
    d = asdict(spec)
    for k, default in (("vary", False), ("split_counts", None)):
        if d[k] == default:
            del d[k]
    return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:10]


def ensure_benchmark(folder: str | os.PathLike, spec: BenchmarkSpec, progress: bool = True) -> Path:
    """``folder`` holding ``spec``'s benchmark, generated on first use (a file lock keeps concurrent callers to one)."""
    out = Path(folder)
    if (out / "manifest.json").exists():
        return out
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "manifest.json").exists():
            generate_benchmark(out, spec, progress=progress)
    return out


def protocol_root(cache: str | os.PathLike, progress: bool = True) -> Path:
    """The benchmark protocol's folder (:data:`PROTOCOL`) under the cache folder ``cache``, generated on first use."""
    return ensure_benchmark(Path(cache) / f"protocol-{spec_key(PROTOCOL)}", PROTOCOL, progress)
