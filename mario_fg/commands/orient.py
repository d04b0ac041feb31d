"""``mario-fg orient TRIAL.hdf5 --out EST.csv``: offline IMU + magnetometer orientation.

Reads a BROAD trial (gyro rad/s, accelerometer m/s², magnetometer µT) and writes
``t,qw,qx,qy,qz`` for every IMU sample: t in s from the first sample, the quaternion of the
IMU frame w.r.t. ENU (Y = magnetic north), from the factor-graph smoother in mario_fg.orient.
"""

from __future__ import annotations

import argparse

import numpy as np

from mario_fg.atomic import atomic_path
from mario_fg.commands.options import declare_paths
from mario_fg.data.broad import load_broad_trial
from mario_fg.orient import smooth_orientation


def write_orientation_csv(path: str, t: np.ndarray, quat_wxyz: np.ndarray) -> None:
    """Write ``t,qw,qx,qy,qz`` rows atomically."""
    data = np.column_stack([t, quat_wxyz])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, data, delimiter=",", header="t,qw,qx,qy,qz", comments="", fmt=["%.6f"] + ["%.9f"] * 4)


def run(args: argparse.Namespace) -> int:
    trial = load_broad_trial(args.trial)
    result = smooth_orientation(trial.t, trial.gyr, trial.acc, trial.mag, progress=not args.quiet)
    write_orientation_csv(args.out, trial.t, result.quat_wxyz)
    if not args.quiet:
        print(f"wrote {len(trial.t)} orientations to {args.out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``orient`` subcommand."""
    p = subparsers.add_parser(
        "orient",
        help="offline orientation (IMU + magnetometer factor graph) of a BROAD trial",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("trial", help="BROAD trial HDF5 (imu_gyr, imu_acc, imu_mag, attr sampling_rate)")
    p.add_argument("--out", required=True, help="output CSV: t,qw,qx,qy,qz")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    p.set_defaults(func=run)
    declare_paths(p, inputs=("trial",), outputs=("out",))
