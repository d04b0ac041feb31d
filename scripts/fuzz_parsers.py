"""Fuzz the file parsers: mutate valid files and check that loading gives a recording or
trajectory, or one :class:`InputError`, and never another exception.

Formats and their valid seeds: a mario-fg HDF5 recording (10 s simulated, ``--seed``), TUM
and CSV trajectories (its ground truth, 100 poses), and an Aria VRS file from the shared data
(``aria/gen1_aea_recording/recording.vrs``; skipped when absent). Mutations, drawn with
``--seed``: flips of 1-16 random bytes, truncation at a random length, and splices (a random
chunk of the file copied over another place, or random bytes inserted).

    nice -n 10 python scripts/fuzz_parsers.py --cases 300 --vrs-cases 40 --seed 0 --out results/fuzz_parsers.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
from _common import provenance

from mario_fg.atomic import write_text_atomic
from mario_fg.data.h5format import load_recording, save_recording
from mario_fg.data.load import load_any
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory, read_trajectory, write_csv, write_tum
from mario_fg.errors import InputError
from mario_fg.paths import data_root
from mario_fg.sim import SimConfig, simulate_recording

ARIA_VRS = "aria/gen1_aea_recording/recording.vrs"
MUTATIONS = ("flip", "truncate", "splice")


def mutate(data: bytes, kind: str, rng: np.random.Generator) -> tuple[bytes, str]:
    """A mutated copy of ``data`` and a description of the mutation."""
    b = bytearray(data)
    n = len(b)
    if kind == "flip":
        where = rng.integers(0, n, int(rng.integers(1, 17)))
        for i in where:
            b[i] ^= int(rng.integers(1, 256))
        return bytes(b), f"flip {len(where)} bytes at {sorted(int(i) for i in where)[:4]}..."
    if kind == "truncate":
        cut = int(rng.integers(0, n))
        return bytes(b[:cut]), f"truncate to {cut} of {n} bytes"
    size = int(rng.integers(1, max(2, n // 20)))
    dst = int(rng.integers(0, n))
    if rng.random() < 0.5:
        src = int(rng.integers(0, max(1, n - size)))
        b[dst : dst + size] = data[src : src + size]
        return bytes(b), f"copy {size} bytes from {src} to {dst}"
    b[dst:dst] = rng.bytes(size)
    return bytes(b), f"insert {size} random bytes at {dst}"


def fuzz(name: str, data: bytes, suffix: str, load, cases: int, rng: np.random.Generator, workdir: Path) -> dict:
    """Load ``cases`` mutations of ``data``; count the outcomes, keep every crash."""
    counts: Counter = Counter()
    crashes = []
    messages: Counter = Counter()
    t0 = time.perf_counter()
    for i in range(cases):
        kind = MUTATIONS[i % len(MUTATIONS)]
        mutated, how = mutate(data, kind, rng)
        path = workdir / f"{name}_{i}{suffix}"
        path.write_bytes(mutated)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                load(path)
            counts["loaded"] += 1
        except InputError as exc:
            counts["input_error"] += 1
            text = str(exc).replace(str(path), "FILE")
            assert "\n" not in text, text
            messages[text.split(":")[1].strip()[:60] if ":" in text else text[:60]] += 1
        except Exception as exc:  # noqa: BLE001 - the point: anything else is a crash to report
            counts["crash"] += 1
            crashes.append({"case": i, "mutation": how, "exception": f"{type(exc).__name__}: {str(exc)[:200]}"})
        path.unlink()
    return {
        "cases": cases,
        "loaded": counts["loaded"],
        "input_error": counts["input_error"],
        "crash": counts["crash"],
        "crashes": crashes,
        "top_messages": dict(messages.most_common(8)),
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=300, help="mutations per format (HDF5, TUM, CSV)")
    parser.add_argument("--vrs-cases", type=int, default=40, help="mutations of the VRS file (slower to parse)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/fuzz_parsers.json")
    a = parser.parse_args()
    rng = np.random.default_rng(a.seed)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rec = simulate_recording(SimConfig(scenario="walk", duration=10.0, seed=a.seed))
        save_recording(rec, work / "seed.h5")
        gt = ground_truth_trajectory(rec.ground_truth)
        idx = np.linspace(0, len(gt) - 1, 100).astype(int)
        traj = Trajectory(t=gt.t[idx], p=gt.p[idx], q=gt.q[idx], v=gt.v[idx])
        write_tum(work / "seed.tum", traj)
        write_csv(work / "seed.csv", traj)
        seeds = [
            ("hdf5", (work / "seed.h5").read_bytes(), ".h5", load_recording, a.cases),
            ("tum", (work / "seed.tum").read_bytes(), ".tum", read_trajectory, a.cases),
            ("csv", (work / "seed.csv").read_bytes(), ".csv", read_trajectory, a.cases),
        ]
        vrs = data_root() / ARIA_VRS
        if vrs.is_file() and a.vrs_cases > 0:
            seeds.append(("vrs", vrs.read_bytes(), ".vrs", load_any, a.vrs_cases))
        for name, data, suffix, load, cases in seeds:
            results[name] = fuzz(name, data, suffix, load, cases, rng, work)
            print(name, {k: v for k, v in results[name].items() if k not in ("crashes", "top_messages")}, flush=True)
    payload = {
        **provenance(),
        "data": f"seeds: simulated 'walk' 10 s seed {a.seed} (HDF5; ground truth as TUM/CSV, 100 poses); {ARIA_VRS} from the shared data",
        "mutations": "cycled flip / truncate / splice, drawn from numpy default_rng(seed)",
        "fixed": (
            "the first runs crashed on damaged HDF5 object trees (h5py KeyError / RuntimeError while opening groups) "
            "and could on non-numeric or 0-d datasets; mario_fg.data.h5format now turns those into InputError"
        ),
        "formats": results,
        "crashes_total": sum(r["crash"] for r in results.values()),
    }
    write_text_atomic(a.out, json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
