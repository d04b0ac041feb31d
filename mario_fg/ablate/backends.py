"""Executors for the grid's tasks: serial, a local process pool, or Ray (optional dependency)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import TypeVar

from mario_fg.errors import InputError

BACKENDS: tuple[str, ...] = ("process", "serial", "ray")
T = TypeVar("T")


def run_all(fn: Callable[[T], dict], tasks: Sequence[T], backend: str = "process", workers: int = 1) -> Iterator[tuple[T, dict]]:
    """Yield (task, fn(task)) as tasks finish. ``fn`` must be a module-level function (pickled)."""
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r} (choose from {', '.join(BACKENDS)})")
    if workers < 1:
        raise InputError(f"--workers {workers} must be >= 1")
    if backend == "serial" or not tasks:
        for task in tasks:
            yield task, fn(task)
    elif backend == "process":
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(fn, task): task for task in tasks}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
    else:
        yield from _run_ray(fn, tasks, workers)


def _run_ray(fn: Callable[[T], dict], tasks: Sequence[T], workers: int) -> Iterator[tuple[T, dict]]:
    """Tasks as Ray remote calls (a running cluster if ``RAY_ADDRESS`` is set, else a local one)."""
    try:
        import ray
    except ImportError:
        raise InputError("--backend ray needs the 'ray' package, which is not installed (pip install 'ray>=2'); "
                         "use --backend process") from None
    ray.init(num_cpus=None if os.environ.get("RAY_ADDRESS") else workers, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(fn)
    pending = {remote.remote(task): task for task in tasks}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            yield pending.pop(ref), ray.get(ref)

