"""One unit of work: a job on one test sequence -> its metrics (a JSON-ready dict)."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from mario_fg.ablate.jobs import Job, code_version, run_job, weights_used
from mario_fg.ablate.sequences import Sequence
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.errors import InputError
from mario_fg.eval import evaluate_trajectories
from mario_fg.eval.association import aligned_to


@dataclass(frozen=True)
class Task:
    """``job`` on ``sequence`` with keyframes at ``keyframe_hz``, from the true start state or the sensors
    (``init_from_truth``, :class:`~mario_fg.ablate.config.AblateConfig`); ``keep_trajectory``: store the
    estimated positions as scored (for the trajectory figure)."""

    job: Job
    sequence: Sequence
    keyframe_hz: float
    keep_trajectory: bool = False
    init_from_truth: bool = True

    @property
    def align(self) -> str:
        """The metrics' alignment: none from the true start, yaw + translation from the sensors."""
        return "none" if self.init_from_truth else "yaw"


def run_task(task: Task) -> dict:
    """Estimate and evaluate (alignment :attr:`Task.align`). ``status``: ``ok``; ``n/a`` when the estimator
    refuses the input (InputError, e.g. a model that is not shipped); ``failed`` on any other
    error. Warnings raised on the way are kept under ``warnings``, the weights read (file sha1,
    calibration entries, as at the start) under ``weights``."""
    import torch

    torch.set_num_threads(1)
    t0, c0 = time.perf_counter(), time.process_time()
    weights = weights_used(task.job)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rec = task.sequence.load()
            est = run_job(task.job, rec, task.keyframe_hz, task.init_from_truth)
            gt = ground_truth_trajectory(rec.ground_truth)
            ev = evaluate_trajectories(est, gt, task.align)
        except InputError as exc:
            return {"status": "n/a", "reason": str(exc), "weights": weights}
        except Exception as exc:  # noqa: BLE001 - a failed cell is recorded, the grid goes on
            return {"status": "failed", "reason": f"{type(exc).__name__}: {exc}", "weights": weights}
    out = {
        "status": "ok",
        "metrics": ev.to_json(),
        "rte_5s_errors": np.round(ev.rte_errors["rte_5s"], 4).tolist(),
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
        "code": code_version(),
        "weights": weights,
        "recording_s": rec.duration,
        "warnings": sorted({str(w.message) for w in caught}),
    }
    if task.keep_trajectory:
        shown = aligned_to(est, gt, task.align)
        out["trajectory"] = {"t": np.round(shown.t, 3).tolist(), "p": np.round(shown.p, 3).tolist()}
    return out
