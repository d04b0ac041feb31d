"""Linearize time per factor type (us), Python CustomFactors side by side with built-ins.

Usage (from the repository root):  python scripts/factor_timing.py [--out timing.json]
Each entry is the best of ``--repeat`` runs of ``--number`` linearize calls at one random,
pitched and rolled state; ``batched_residual_us_per_state`` times the plain numpy residual
+ Jacobian functions on ``--batch`` states at once. Prints JSON; numbers depend on the machine
and its load, so compare entries of one run only.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import platform
import timeit
from collections.abc import Callable
from pathlib import Path

import gtsam
import numpy as np

import factors

X0, X1, V0, B0, PSI0 = (gtsam.symbol(c, i) for c, i in (("x", 0), ("x", 1), ("v", 0), ("b", 0), ("m", 0)))


def _head(rng: np.random.Generator) -> np.ndarray:
    level = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    yaw, pitch, roll = rng.uniform(-np.pi, np.pi), rng.uniform(-1.0, 1.0), rng.uniform(-0.7, 0.7)
    return gtsam.Rot3.Rz(yaw).matrix() @ level @ gtsam.Rot3.Rx(pitch).matrix() @ gtsam.Rot3.Rz(roll).matrix()


def _factors(rng: np.random.Generator) -> dict[str, gtsam.NonlinearFactor]:
    cov = np.array([[0.02, 0.005, 0.0], [0.005, 0.03, 0.0], [0.0, 0.0, 0.01]])
    return {
        "BetweenFactorPose3 (built-in reference)": gtsam.BetweenFactorPose3(
            X0, X1, gtsam.Pose3(gtsam.Rot3.Rz(0.1), np.array([1.0, 0.0, 0.0])), gtsam.noiseModel.Isotropic.Sigma(6, 0.1)
        ),
        "PriorFactorPose3 (built-in reference)": gtsam.PriorFactorPose3(
            X0, gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 0.1)
        ),
        "mag_yaw_factor (CustomFactor)": factors.mag_yaw_factor(X0, PSI0, 0.3, 0.05),
        "mag_yaw_factor huber (CustomFactor)": factors.mag_yaw_factor(X0, PSI0, 0.3, 0.05, robust="huber"),
        "mag_pose_factor (built-in MagPoseFactorPose3)": factors.mag_pose_factor(
            X0, rng.normal(size=3) * 30.0, np.array([0.0, 25.0, -43.0]), 1.0
        ),
        "baro_altitude_factor (built-in BarometricFactor)": factors.baro_altitude_factor(X0, B0, 12.0, 0.3),
        "random_walk_factor (built-in BetweenFactorDouble)": factors.random_walk_factor(B0, PSI0, 0.01, 0.1),
        "displacement_factor (CustomFactor)": factors.displacement_factor(X0, X1, rng.normal(size=3), cov),
        "body_velocity_factor (CustomFactor)": factors.body_velocity_factor(X0, V0, rng.normal(size=3), cov),
        "heading_velocity_factor (CustomFactor)": factors.heading_velocity_factor(X0, V0, rng.normal(size=3), cov),
        "speed_factor (CustomFactor)": factors.speed_factor(V0, 1.2, 0.1),
        "zero_velocity_factor (built-in PriorFactorVector)": factors.zero_velocity_factor(V0, 0.01),
    }


def _batched(rng: np.random.Generator, n: int) -> dict[str, Callable[[], object]]:
    R_i = np.array([_head(rng) for _ in range(n)])
    R_j = np.array([_head(rng) for _ in range(n)])
    p_i, p_j, m = (rng.normal(size=(n, 3)) for _ in range(3))
    psi0, psi = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    return {
        "mag_yaw_residual": lambda: factors.mag_yaw_residual(R_i, psi0, psi),
        "displacement_residual": lambda: factors.displacement_residual(R_i, p_i, R_j, p_j, m),
        "body_velocity_residual": lambda: factors.body_velocity_residual(R_i, p_j, m),
        "heading_velocity_residual": lambda: factors.heading_velocity_residual(R_i, p_j, m),
        "speed_residual": lambda: factors.speed_residual(p_j, np.abs(psi)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000, help="linearize calls per timing run")
    parser.add_argument("--repeat", type=int, default=7, help="timing runs; the best is reported")
    parser.add_argument("--batch", type=int, default=10000, help="states per batched residual call")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    values = gtsam.Values()
    values.insert(X0, gtsam.Pose3(gtsam.Rot3(_head(rng)), rng.normal(size=3)))
    values.insert(X1, gtsam.Pose3(gtsam.Rot3(_head(rng)), rng.normal(size=3)))
    values.insert(V0, rng.normal(size=3))
    values.insert(B0, 0.4)
    values.insert(PSI0, 1.5)

    linearize = {}
    for name, factor in _factors(rng).items():
        runs = timeit.repeat(lambda f=factor: f.linearize(values), number=args.number, repeat=args.repeat)
        linearize[name] = round(min(runs) / args.number * 1e6, 3)
    batched = {}
    for name, fn in _batched(rng, args.batch).items():
        runs = timeit.repeat(fn, number=3, repeat=args.repeat)
        batched[name] = round(min(runs) / 3 / args.batch * 1e6, 4)

    report = {
        "linearize_us": linearize,
        "batched_residual_us_per_state": batched,
        "settings": vars(args) | {"out": str(args.out) if args.out else None},
        "environment": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "gtsam": importlib.metadata.version("gtsam"),
            "machine": platform.machine(),
            "processor": platform.processor(),
        },
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
