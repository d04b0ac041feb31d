"""Synthetic benchmark: recordings for many subjects and seeds, split train/val/test by subject.

Layout of the output folder: ``<split>/<name>.h5`` recordings, TLIO-style split lists
``train_list.txt``, ``val_list.txt``, ``test_list.txt`` (one ``<split>/<name>`` per line) and
``manifest.json`` (subjects per split, scenario mix, durations, seeds). A subject appears in
exactly one split, so test subjects are unseen in training.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mario_fg.atomic import write_text_atomic
from mario_fg.data.h5format import save_recording
from mario_fg.errors import InputError
from mario_fg.sim.config import SCENARIOS, SimConfig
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


def split_subjects(n: int, fractions: tuple[float, float, float], seed: int) -> dict[str, list[int]]:
    """Assign subject ids 0..n-1 to splits (shuffled by ``seed``); val and test get at least one each when n >= 3."""
    if n < 1:
        raise InputError(f"need at least one subject, got {n}")
    ids = np.random.default_rng([seed, 0xB3]).permutation(n).tolist()
    n_val = max(1 if n >= 3 else 0, int(round(fractions[1] * n)))
    n_test = max(1 if n >= 2 else 0, int(round(fractions[2] * n)))
    n_train = max(0, n - n_val - n_test)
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
    splits = split_subjects(spec.subjects, spec.fractions, spec.seed)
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
        cfg = SimConfig(scenario=scenario, duration=spec.duration, seed=seed, subject_id=sid)
        save_recording(simulate_recording(cfg), out / split / f"{name}.h5")
        lists[split].append(f"{split}/{name}")
        entries.append(
            {"split": split, "subject": sid, "seed": seed, "scenario": scenario, "file": f"{split}/{name}.h5"}
        )
    for split in SPLITS:
        write_text_atomic(out / f"{split}_list.txt", "".join(f"{x}\n" for x in lists[split]))
    manifest = {
        "subjects": splits,
        "recordings": entries,
        "duration_s": spec.duration,
        "scenarios": list(spec.scenarios),
        "master_seed": spec.seed,
    }
    write_text_atomic(out / "manifest.json", json.dumps(manifest, indent=2))
    return manifest
