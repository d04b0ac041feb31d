"""The ablation grid (issue 6): estimator variants x backbones x sensor sets on the simulated
test split, run in parallel, cached per cell, written as the paper's tables and figures."""

from __future__ import annotations

import os
import time
from pathlib import Path

from mario_fg.ablate.config import AblateConfig

__all__ = ["AblateConfig", "GridResult", "run_ablation", "run_grid"]


def __getattr__(name: str):
    """``GridResult`` and ``run_grid`` (the estimators, torch) load on first use: the command line parses without them."""
    if name in ("GridResult", "run_grid"):
        from mario_fg.ablate import runner

        return getattr(runner, name)
    raise AttributeError(f"module 'mario_fg.ablate' has no attribute {name!r}")


def run_ablation(cfg: AblateConfig, command: str, figures: bool = True) -> dict:
    """Run the grid, write ``cfg.out`` + ``.json`` / ``.md`` and the figures (atomically); returns the JSON record."""
    from mario_fg.ablate.figures import rte_cdf_figures, trajectory_figures
    from mario_fg.ablate.report import markdown, payload
    from mario_fg.ablate.runner import run_grid
    from mario_fg.atomic import write_report

    t0 = time.perf_counter()
    grid = run_grid(cfg)
    record = payload(grid, cfg, command, time.perf_counter() - t0)
    written = rte_cdf_figures(grid, cfg.figures) + trajectory_figures(grid, cfg.figures, not cfg.init_from_truth) if figures else []
    links = [os.path.relpath(f, Path(cfg.out).parent) for f in written]
    record["figures"] = links
    write_report(cfg.out, record, markdown(record, links))
    return record
