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

from mario_fg.data.recording import Recording
from mario_fg.data.trajectory import Trajectory
from mario_fg.errors import InputError
from mario_fg.graph.gait import CALIBRATION_NAME as GAIT_CALIBRATION
from mario_fg.graph.gait import GaitConfig
from mario_fg.nets.registry import WEIGHTS_DIR, shipped_index
from mario_fg.pipeline import LEARNED_GRAPHS, EstimatorSpec, estimate
from mario_fg.sensors import auxiliary_sensors, gait_cues


@dataclass(frozen=True)
class Job:
    """One estimate: ``method`` and ``sensors`` as for ``mario-fg estimate`` with ``backbone``;
    ``model``, if set, is a shipped ablation network run with method ``network``. Run as
    :meth:`spec` through :func:`mario_fg.pipeline.estimate`."""

    method: str
    sensors: str
    backbone: str
    model: str = ""

    @property
    def key(self) -> str:
        return f"{self.method}_{self.backbone}_{self.sensors}" + (f"_{self.model}" if self.model else "")

    def spec(self, keyframe_hz: float = 10.0, init_from_truth: bool = True) -> EstimatorSpec:
        """The pipeline spec of this job (``init_from_truth``: the benchmark protocol's true start state)."""
        return EstimatorSpec(self.method, self.sensors, self.backbone, self.model, keyframe_hz=keyframe_hz, init_from_truth=init_from_truth)

    def network(self) -> str:
        """The shipped network this job runs."""
        return self.spec().network_name()


def canonical_job(method: str, backbone: str, sensors: str) -> Job:
    """The job that computes Table 1's cell (``method``, ``backbone``, ``sensors``)."""
    if method == "network":
        return Job("network", sensors, backbone)
    sees, gets = LEARNED_GRAPHS[method]
    net = sensors if sees else "base"
    graph_adds = gets and (bool(auxiliary_sensors(sensors)) or gait_cues(sensors))
    if net == "base":
        return Job("graph-fused", sensors if graph_adds else "base", backbone)
    return Job("hybrid" if graph_adds else "network-fused", sensors, backbone)


def run_job(job: Job, rec: Recording, keyframe_hz: float, init_from_truth: bool = True) -> Trajectory:
    """The job's trajectory of ``rec`` (:func:`mario_fg.pipeline.estimate` of :meth:`Job.spec`)."""
    if job.model and job.model not in shipped_index():
        raise InputError(f"no shipped model '{job.model}'")
    return estimate(rec, job.spec(keyframe_hz, init_from_truth)).trajectory


@lru_cache(maxsize=None)
def _file_sha1(name: str) -> str:
    return hashlib.sha1((WEIGHTS_DIR / name).read_bytes()).hexdigest()


def weights_used(job: Job) -> dict[str, dict]:
    """Shipped files the job reads, with sha1: its network (a fused network's file holds its frozen
    PoseNet) and, for gait cues, the PoseNet their calibration entry names; for the graph variants the
    ``calibration.json`` entries that scale the learned factors and gait cues."""
    index = shipped_index()
    net = job.network()
    gait = job.spec().graph_gets_sensors() and gait_cues(job.sensors)
    cal = WEIGHTS_DIR / "calibration.json"
    entries = json.loads(cal.read_text()).get("models", {}) if job.method != "network" and cal.exists() else {}
    posenet = (entries.get(GAIT_CALIBRATION) or {}).get("posenet", GaitConfig.posenet)
    names = [net] + ([posenet] if gait else [])
    out: dict[str, dict] = {n: {"file": index[n]["file"], "sha1": _file_sha1(index[n]["file"])} if n in index else {"file": None} for n in names}
    if job.method != "network":
        out[net]["calibration"] = entries.get(net)
        if gait:
            out[posenet]["calibration"] = entries.get(GAIT_CALIBRATION)
    return out


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the estimator source (factors/ and every mario_fg module but the ablation and the CLI)."""
    root = Path(__file__).resolve().parent.parent
    files = sorted(root.parent.glob("factors/*.py")) + sorted(f for f in root.rglob("*.py") if f.parent.name not in ("ablate", "commands"))
    h = hashlib.sha1()
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def fingerprint(job: Job, sequence: dict, keyframe_hz: float, init_from_truth: bool) -> str:
    """Hash of the job, the sequence, the keyframe rate and the start (the cache file's key; the weights a
    result used are recorded in it and compared with :func:`weights_used` when it is reused)."""
    blob = {"job": asdict(job), "sequence": sequence, "keyframe_hz": keyframe_hz, "init_from_truth": init_from_truth}
    return hashlib.sha1(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]


def same_weights(recorded: dict | None, job: Job) -> bool:
    """Whether a result's recorded weights are those the job would read now."""
    return recorded is not None and json.dumps(recorded, sort_keys=True) == json.dumps(weights_used(job), sort_keys=True)
