"""The data checks of issue 16 measured: false alarms on clean data, detections on faulty data, spike-repair gain.

1. False alarms: every clean recording (simulated walk/stairs/office/mixed with fresh seeds, and
   the shared real data: Aria Gen1/Gen2, Blackbird, BROAD) through ``validate_recording``;
   counts every warning and refusal the new checks give (spike repair, stuck axis, gyro tilt,
   streams left out) and any refusal at all.
2. The gyro tilt ratio (``quality.gyro_tilt_ratio``) of each clean IMU, and of the same IMU with
   its gyro in deg/s: the threshold ``GYRO_TILT_RATIO_MAX`` must separate them.
3. Memory of reading a ``--memory-minutes`` simulated walk (each way in a fresh process, peak
   RSS): ``load_any`` with and without the ground truth, and opening ``FileWindows`` (its
   whole-recording checks) without it.
4. Spike repair: on simulated walks (``--duration``), the classical graph +all
   (``mario_fg.pipeline.estimate``, benchmark protocol ``init_from_truth=True``) on the clean
   recording, with one accelerometer sample of 10^6 m/s^2 or one gyro sample of 10^3 rad/s left
   in (validation bypassed) and repaired (``validate_recording``): ATE of each.

    nice -n 10 python scripts/data_checks.py --seeds 3 --duration 30 --memory-minutes 20 --out results/data_checks.json
"""

from __future__ import annotations

import argparse
import copy
import glob
import json
import warnings
from pathlib import Path

import numpy as np
from _common import provenance, score, single_thread

from mario_fg.atomic import write_text_atomic
from mario_fg.data.broad import load_broad_trial
from mario_fg.data.load import load_any
from mario_fg.data.quality import GYRO_TILT_RATIO_MAX, gyro_tilt_ratio
from mario_fg.data.recording import ImuStream, Recording
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError
from mario_fg.paths import data_root
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sim import SCENARIOS, SimConfig, simulate_recording

NEW_CHECKS = ("replaced by their neighbours", "stuck at", "faster than the accelerometer", "left out")


def check_clean(name: str, rec: Recording) -> dict:
    """Warnings and refusals of ``validate_recording`` on a clean recording (a copy)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            validate_recording(copy.deepcopy(rec), name)
            refusal = None
        except InputError as exc:
            refusal = str(exc)
    texts = [str(w.message) for w in caught]
    return {"recording": name, "refusal": refusal, "warnings": texts, "new_check_alarms": [t for t in texts if any(k in t for k in NEW_CHECKS)]}


def tilt_ratios(name: str, imu: ImuStream) -> dict:
    deg = copy.deepcopy(imu)
    deg.gyro = np.degrees(deg.gyro)
    ratio, ratio_deg = gyro_tilt_ratio(imu), gyro_tilt_ratio(deg)
    return {"recording": name, "imu": imu.name, "rad_s": ratio, "deg_s": ratio_deg}


def spike_gain(seed: int, duration: float) -> dict:
    rec = simulate_recording(SimConfig(scenario="walk", duration=duration, seed=seed))
    spec = EstimatorSpec("classical", "all", init_from_truth=True)
    out = {"seed": seed, "clean": score(estimate(rec, spec).trajectory, rec)["ate"]}
    i = len(rec.imu.t) // 2
    for label, field, value in (("accel_1e6", "accel", 1e6), ("gyro_1e3", "gyro", 1e3)):
        bad = copy.deepcopy(rec)
        x = getattr(bad.imu, field).copy()
        x[i, 0] = value
        setattr(bad.imu, field, x)
        try:
            out[f"{label}_left_in"] = score(estimate(copy.deepcopy(bad), spec).trajectory, rec)["ate"]
        except Exception as exc:  # noqa: BLE001 - what the unrepaired spike does is the measurement
            out[f"{label}_left_in"] = f"{type(exc).__name__}: {str(exc)[:80]}"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            validate_recording(bad, "spiked")
        out[f"{label}_repaired"] = score(estimate(bad, spec).trajectory, rec)["ate"]
    return out


READERS = {
    "load_any(ground_truth=True)": "from mario_fg.data.load import load_any; load_any(PATH)",
    "load_any(ground_truth=False)": "from mario_fg.data.load import load_any; load_any(PATH, ground_truth=False)",
    "FileWindows(ground_truth=False)": "from mario_fg.data.windows import FileWindows; FileWindows(PATH, ground_truth=False)",
}


def reading_memory(minutes: float, folder: Path) -> dict:
    """Peak RSS (MB) of each way of reading a simulated walk of ``minutes``, each in a fresh process."""
    import subprocess
    import sys

    from mario_fg.data.h5format import save_recording

    path = folder / "long.h5"
    save_recording(simulate_recording(SimConfig(scenario="walk", duration=60.0 * minutes, seed=400)), path)
    base = "import warnings; warnings.simplefilter('ignore'); "
    out = {"minutes": minutes, "file_mb": path.stat().st_size / 2**20}
    for name, code in {"python + imports only": "import mario_fg.data.load, mario_fg.data.windows", **READERS}.items():
        # VmHWM: this process image's peak (ru_maxrss would carry the forking parent's peak over exec)
        probe = base + code.replace("PATH", repr(str(path))) + "; print(int(open('/proc/self/status').read().split('VmHWM:')[1].split()[0]) / 1024)"
        out[name] = float(subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()[-1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="fresh simulation seeds per scenario (from 200)")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--spike-seeds", type=int, default=2)
    ap.add_argument("--memory-minutes", type=float, default=20.0, help="length of the recording read for the memory figures (0: skip)")
    ap.add_argument("--out", default="results/data_checks.json")
    args = ap.parse_args()
    single_thread()
    clean, ratios = [], []
    for scenario in SCENARIOS:
        for seed in range(200, 200 + args.seeds):
            rec = simulate_recording(SimConfig(scenario=scenario, duration=args.duration, seed=seed))
            name = f"sim {scenario} seed {seed}"
            clean.append(check_clean(name, rec))
            ratios += [tilt_ratios(name, s) for s in (rec.imu, rec.imu2)]
    noise_free = simulate_recording(SimConfig(scenario="office", duration=args.duration, seed=200, noise_free=True))
    clean.append(check_clean("sim office noise-free", noise_free))
    root = data_root()
    for rel in ("aria/gen1_aea_recording", "aria/gen2_unit_test", "blackbird/train", "blackbird/val"):
        if (root / rel).exists():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rec = load_any(root / rel, validate=False)
            clean.append(check_clean(rel, rec))
            ratios += [tilt_ratios(rel, s) for s in (rec.imu, rec.imu2) if s is not None]
    for f in sorted(glob.glob(str(root / "broad" / "*.hdf5"))):
        trial = load_broad_trial(f)
        imu = ImuStream("broad", trial.t, trial.gyr, trial.acc)
        name = f"broad/{Path(f).name}"
        clean.append(check_clean(name, Recording(imu=imu)))
        ratios.append(tilt_ratios(name, imu))
    spikes = [spike_gain(seed, args.duration) for seed in range(300, 300 + args.spike_seeds)]
    memory = None
    if args.memory_minutes > 0:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            memory = reading_memory(args.memory_minutes, Path(tmp))

    def head(r: dict) -> bool:
        return not r["recording"].startswith("blackbird")

    rad = [r["rad_s"] for r in ratios if r["rad_s"] is not None and head(r)]
    deg = [r["deg_s"] for r in ratios if r["deg_s"] is not None and head(r)]
    summary = {
        "clean_recordings": len(clean),
        "clean_refused": sum(r["refusal"] is not None for r in clean),
        "clean_new_check_alarms": sum(len(r["new_check_alarms"]) for r in clean),
        "tilt_threshold": GYRO_TILT_RATIO_MAX,
        "tilt_head_rad_s_max": max(rad) if rad else None,
        "tilt_head_deg_s_min": min(deg) if deg else None,
        "tilt_head_deg_s_detected": f"{sum(x > GYRO_TILT_RATIO_MAX for x in deg)}/{len(deg)}",
        "tilt_head_rad_s_undecided": sum(r["rad_s"] is None for r in ratios if head(r)),
        "tilt_blackbird_rad_s": [r["rad_s"] for r in ratios if not head(r)],
        "spike_ate_m": spikes,
        "reading_peak_rss_mb": memory,
    }
    payload = {"_source": provenance(seeds=list(range(200, 200 + args.seeds)), duration_s=args.duration), "summary": summary, "clean": clean, "tilt": ratios}
    write_text_atomic(args.out, json.dumps(payload, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
