"""Grid cells and the deduplicated estimates ("jobs") behind them.

A cell is (variant, backbone, sensor set) of Table 1, or an ablation model of the fusion /
gravity table (run the paper's way, ``network``). Several cells can need the same estimate:
what a learned graph depends on is the network it runs and what the graph adds (analytic
factors, PoseNet gait cues), so +Base of ``network-fused``, ``graph-fused`` and ``hybrid`` is
one job.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

from mario_fg.commands.estimate import GRAPH_VARIANTS, estimate
from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.graph.config import SENSOR_SETS as GRAPH_SENSOR_SETS
from mario_fg.graph.gait import GAIT_SENSOR_SETS
from mario_fg.nets.config import SENSOR_SETS as NET_SENSOR_SETS
from mario_fg.nets.inference import network_trajectory
from mario_fg.nets.registry import WEIGHTS_DIR, shipped_index


@dataclass(frozen=True)
class Job:
    """One estimate: ``method`` and ``sensors`` as for ``mario-fg estimate`` with ``backbone``;
    ``model``, if set, is a shipped ablation network run with method ``network``."""

    method: str
    sensors: str
    backbone: str
    model: str = ""

    @property
    def key(self) -> str:
        return f"{self.method}_{self.backbone}_{self.sensors}" + (f"_{self.model}" if self.model else "")

    def network(self) -> str:
        """The shipped network this job runs."""
        if self.model:
            return self.model
        sees = self.method == "network" or GRAPH_VARIANTS[self.method][0]
        return f"{self.backbone}-{self.sensors if sees else 'base'}"


def canonical_job(method: str, backbone: str, sensors: str) -> Job:
    """The job that computes Table 1's cell (``method``, ``backbone``, ``sensors``)."""
    if method == "network":
        return Job("network", sensors, backbone)
    sees, gets = GRAPH_VARIANTS[method]
    net = sensors if sees else "base"
    graph_adds = gets and (sensors in GRAPH_SENSOR_SETS and sensors != "base" or sensors in GAIT_SENSOR_SETS)
    if net == "base":
        return Job("graph-fused", sensors if graph_adds else "base", backbone)
    return Job("hybrid" if graph_adds else "network-fused", sensors, backbone)


def run_job(job: Job, rec: Recording, keyframe_hz: float) -> Trajectory:
    """The job's trajectory of ``rec``: :func:`estimate`, or an ablation network integrated as ``network`` does."""
    if not job.model:
        return estimate(rec, job.method, job.sensors, keyframe_hz, backbone=job.backbone)
    if job.method != "network":
        raise InputError(f"ablation model '{job.model}' runs with method 'network' only, not {job.method}")
    if job.model not in shipped_index():
        raise InputError(f"no shipped model '{job.model}'")
    return network_trajectory(rec, job.model, "orient" if rec.mag is not None else "gyro")


@lru_cache(maxsize=None)
def _file_sha1(name: str) -> str:
    return hashlib.sha1((WEIGHTS_DIR / name).read_bytes()).hexdigest()


def weights_used(job: Job) -> dict[str, dict]:
    """Shipped files the job reads, with sha1: its network, PoseNet for pose inputs or gait cues;
    for the graph variants the ``calibration.json`` entries that scale the learned factors."""
    index = shipped_index()
    net = job.network()
    gait = job.method in ("graph-fused", "hybrid") and job.sensors in GAIT_SENSOR_SETS
    names = [net] + (["posenet"] if gait or net in index and "pose" in NET_SENSOR_SETS[index[net]["sensors"]] else [])
    out: dict[str, dict] = {n: {"file": index[n]["file"], "sha1": _file_sha1(index[n]["file"])} if n in index else {"file": None} for n in names}
    if job.method != "network":
        cal = WEIGHTS_DIR / "calibration.json"
        entries = json.loads(cal.read_text()).get("models", {}) if cal.exists() else {}
        out[net]["calibration"] = entries.get(net)
        if gait:
            out["posenet"]["calibration"] = entries.get("posenet-gait")
    return out


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the estimator source (factors/ and every mario_fg module but the ablation and the CLI)."""
    root = Path(__file__).resolve().parent.parent
    files = sorted(root.parent.glob("factors/*.py")) + sorted(
        f for f in root.rglob("*.py") if f.parent.name not in ("ablate", "commands") or f.name == "estimate.py"
    )
    h = hashlib.sha1()
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def fingerprint(job: Job, sequence: dict, keyframe_hz: float) -> str:
    """Hash of the job, the sequence and the keyframe rate (the cache file's key; the weights a
    result used are recorded in it and compared with :func:`weights_used` when it is reused)."""
    blob = {"job": asdict(job), "sequence": sequence, "keyframe_hz": keyframe_hz}
    return hashlib.sha1(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]


def same_weights(recorded: dict | None, job: Job) -> bool:
    """Whether a result's recorded weights are those the job would read now."""
    return recorded is not None and json.dumps(recorded, sort_keys=True) == json.dumps(weights_used(job), sort_keys=True)
