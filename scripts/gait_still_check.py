"""Measure the PoseNet stillness cue with and without the head-IMU check -> results/gait_still_check.{md,json}.

Per recording (files, ``seed:N`` for a fresh 5-min ``mixed`` simulation, or ``--split val``),
on the primary IMU with the gyro + accelerometer attitude (that of +Pose), the calibrated gait
cues (``graph.gait.posenet_cues``) with ``imu_check`` off and on: the fraction of detections
while the head moves faster than ``FAST`` m/s (false alarms that become wrong zero-velocity
factors), the precision against a true horizontal head speed under ``STILL`` m/s, and the
recall of such samples.

    python scripts/gait_still_check.py --split val seed:770001 seed:770021
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from _common import load_or_simulate, provenance

from mario_fg.atomic import write_report
from mario_fg.graph.gait import GaitConfig, posenet_cues
from mario_fg.graph.learned import recording_streams
from mario_fg.train.dataset import DataConfig, benchmark_root, split_files

FAST, STILL = 0.3, 0.1


def counts(rec, check: bool) -> np.ndarray:
    """(detections, detections faster than FAST, detections slower than STILL, samples slower than STILL)."""
    st = recording_streams(rec, "imu", q0=rec.ground_truth.q[0])
    speed = np.linalg.norm(st.v[:, :2], axis=1)
    still = posenet_cues(st, dataclasses.replace(GaitConfig.calibrated(), imu_check=check)).still
    return np.array([still.sum(), (still & (speed > FAST)).sum(), (still & (speed < STILL)).sum(), (speed < STILL).sum()], float)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="*")
    parser.add_argument("--split", choices=("val",), help="add the benchmark protocol's validation split")
    parser.add_argument("--out", default="results/gait_still_check")
    a = parser.parse_args()
    names = [str(f) for f in split_files(benchmark_root(DataConfig(root="protocol")), a.split)] if a.split else []
    names += a.recordings
    rows, total = [], {False: np.zeros(4), True: np.zeros(4)}
    for name in names:
        rec = load_or_simulate(name)
        for check in (False, True):
            c = counts(rec, check)
            total[check] += c
            rows.append({"recording": name.rsplit("/", 1)[-1], "imu_check": check, "false_fraction": c[1] / max(c[0], 1),
                         "precision": c[2] / max(c[0], 1), "recall": c[2] / max(c[3], 1)})
            print(rows[-1], flush=True)
    lines = ["# PoseNet stillness cue with and without the head-IMU check", "",
             f"Command: `python scripts/gait_still_check.py {'--split val ' if a.split else ''}{' '.join(a.recordings)}`. "
             f"Calibrated cue (`weights/calibration.json`, entry posenet-gait), gyro + accelerometer attitude. "
             f"false: detections at > {FAST} m/s true head speed; precision / recall against < {STILL} m/s.", "",
             "| recording | false off | false on | precision off | precision on | recall off | recall on |", "|---|---|---|---|---|---|---|"]
    for off, on in zip(rows[::2], rows[1::2]):
        lines.append(f"| {off['recording']} | {off['false_fraction']:.3f} | {on['false_fraction']:.3f} | {off['precision']:.3f} | "
                     f"{on['precision']:.3f} | {off['recall']:.3f} | {on['recall']:.3f} |")
    agg = {str(k): {"false_fraction": v[1] / v[0], "precision": v[2] / v[0], "recall": v[2] / v[3]} for k, v in total.items()}
    lines.append(f"| all | {agg['False']['false_fraction']:.3f} | {agg['True']['false_fraction']:.3f} | {agg['False']['precision']:.3f} | "
                 f"{agg['True']['precision']:.3f} | {agg['False']['recall']:.3f} | {agg['True']['recall']:.3f} |")
    payload = {"_source": provenance(data=", ".join(r.rsplit("/", 1)[-1] for r in names), seed="per recording"), "rows": rows, "all": agg}
    write_report(a.out, payload, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
