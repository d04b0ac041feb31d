"""Run the ablation grid: the deduplicated jobs x test sequences, cached per cell on disk.

A task's result is cached as ``<cache>/<job>--<sequence>--<fingerprint>.json`` (n/a and
failed results too, for the tables, but they are retried); the fingerprint covers the job, the
sequence and the keyframe rate, and each result records the weights it read (sha1, calibration
entries), so a rerun computes only missing, failed or n/a cells and cells whose weights
changed. Each result also records the estimator source version it ran with
(:func:`mario_fg.ablate.jobs.code_version`); ``refresh`` recomputes cached cells of another version.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from mario_fg.ablate.backends import run_all
from mario_fg.ablate.config import BENCHMARK, AblateConfig
from mario_fg.ablate.jobs import Job, canonical_job, code_version, fingerprint, same_weights
from mario_fg.ablate.sequences import Sequence, split_sequences
from mario_fg.ablate.task import Task, run_task
from mario_fg.atomic import write_text_atomic
from mario_fg.errors import InputError
from mario_fg.train.config import default_cache_dir

REFERENCE_MODEL = "tlio-all"
"""The fusion / gravity table's reference: TLIO +All, mid fusion, gravity removed (Table 1's network cell)."""


@dataclass
class GridResult:
    """Per job key, one result dict per sequence (``sequences`` order); the cells' jobs."""

    sequences: list[Sequence]
    table1: dict[tuple[str, str, str], Job]
    ablation: dict[str, Job]
    results: dict[str, list[dict]] = field(default_factory=dict)
    computed: int = 0

    def jobs(self) -> list[Job]:
        return list(dict.fromkeys([*self.table1.values(), *self.ablation.values()]))


def grid_cells(cfg: AblateConfig) -> tuple[dict[tuple[str, str, str], Job], dict[str, Job]]:
    """Table 1 cells (variant, backbone, sensors) -> job, and fusion / gravity rows (model) -> job."""
    table1 = {(v, b, s): canonical_job(v, b, s) for v in cfg.variants for b in cfg.backbones for s in cfg.sensor_sets}
    ablation = {}
    if cfg.ablation_models:
        ablation = {REFERENCE_MODEL: Job("network", "all", "tlio")} | {m: Job("network", "all", "tlio", m) for m in cfg.ablation_models}
    return table1, ablation


def sequences_of(cfg: AblateConfig) -> list[Sequence]:
    """The test sequences: ``cfg.root``'s test split, or the shipped weights' simulated benchmark."""
    if cfg.root:
        root = Path(cfg.root)
    else:
        from mario_fg.train.dataset import benchmark_root

        root = benchmark_root(BENCHMARK, progress=cfg.progress)
    return split_sequences(root, cfg.sequences, cfg.duration, cfg.per_subject)


def _sequence_id(seq: Sequence, keep_trajectory: bool) -> dict:
    return {"name": seq.name, "bytes": Path(seq.path).stat().st_size, "duration": seq.duration, "trajectory": keep_trajectory}


def run_grid(cfg: AblateConfig) -> GridResult:
    """Every cell of ``cfg``'s grid on every test sequence, from the cache where possible."""
    if cfg.keyframe_hz <= 0:
        raise InputError(f"--keyframe-hz {cfg.keyframe_hz:g} must be > 0")
    if cfg.duration < 0:
        raise InputError(f"--duration {cfg.duration:g} must be >= 0 (0: whole recordings)")
    table1, ablation = grid_cells(cfg)
    grid = GridResult(sequences_of(cfg), table1, ablation)
    cache = Path(cfg.cache_dir).expanduser() if cfg.cache_dir else default_cache_dir() / "ablate"
    cache.mkdir(parents=True, exist_ok=True)
    todo: list[tuple[Task, Path]] = []
    for job in grid.jobs():
        grid.results[job.key] = []
        for k, seq in enumerate(grid.sequences):
            task = Task(job, seq, cfg.keyframe_hz, keep_trajectory=k == 0, init_from_truth=cfg.init_from_truth)
            path = cache / f"{job.key}--{seq.name}--{fingerprint(job, _sequence_id(seq, k == 0), cfg.keyframe_hz, cfg.init_from_truth)}.json"
            cached = json.loads(path.read_text()) if path.exists() else {"status": "pending", "reason": "not computed"}
            done = cached["status"] == "ok" and same_weights(cached.get("weights"), job)
            done = done and not (cfg.refresh and cached.get("code") != code_version())
            grid.results[job.key].append(cached)
            if not done and cfg.compute:
                todo.append((task, path))
    todo.sort(key=lambda tp: grid.sequences.index(tp[0].sequence))  # sequence-major: a stopped run leaves whole sequences
    where = {task: (task.job.key, grid.sequences.index(task.sequence), path) for task, path in todo}
    bar = tqdm(total=len(todo), desc="ablate", unit="cell", disable=not cfg.progress)
    for task, result in run_all(run_task, [t for t, _ in todo], cfg.backend, cfg.workers):
        key, k, path = where[task]
        grid.results[key][k] = result
        write_text_atomic(path, json.dumps(result))
        bar.set_postfix_str(f"{task.job.key} {task.sequence.name}: {result['status']}")
        bar.update()
    bar.close()
    grid.computed = len(todo)
    return grid
