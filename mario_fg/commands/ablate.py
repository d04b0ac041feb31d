"""``mario-fg ablate``: the ablation grid over the simulated test split -> results/ tables and figures."""

from __future__ import annotations

import argparse
import os
import sys

from mario_fg.ablate.backends import BACKENDS
from mario_fg.ablate.config import ABLATION_MODELS, BACKBONE_ORDER, SENSOR_ORDER, VARIANTS, AblateConfig


def run(args: argparse.Namespace) -> int:
    from mario_fg.ablate import run_ablation

    cfg = AblateConfig(
        variants=tuple(args.variants), backbones=tuple(args.backbones), sensor_sets=tuple(args.sensors),
        ablation_models=tuple(m for m in args.ablation_models if m != "none"), root=args.data, sequences=args.sequences, per_subject=args.per_subject, duration=args.duration,
        keyframe_hz=args.keyframe_hz, init_from_truth=not args.sensor_start, backend=args.backend, workers=args.workers, cache_dir=args.cache,
        out=args.out, figures=args.figures, refresh=args.refresh, compute=not args.no_compute, progress=not args.quiet,
    )
    record = run_ablation(cfg, "mario-fg " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["ablate"] else "mario-fg ablate", not args.no_figures)
    t = record["timing"]
    print(f"{t['tasks_ok']}/{t['tasks']} sequence-cells ok ({t['computed_this_run']} computed now, {t['wall_s_this_run']:.0f} s) -> {cfg.out}.md, {cfg.out}.json")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ablate", help="run the ablation grid (variants x backbones x sensor sets) and write the tables")
    p.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS), help="estimator variants (default: all four)")
    p.add_argument("--backbones", nargs="+", choices=BACKBONE_ORDER, default=list(BACKBONE_ORDER), help="backbones (default: all four)")
    p.add_argument("--sensors", nargs="+", choices=SENSOR_ORDER, default=list(SENSOR_ORDER), help="sensor sets (default: all six)")
    p.add_argument("--ablation-models", nargs="*", default=list(ABLATION_MODELS), help="fusion / gravity ablation models (default: %(default)s; none, or the flag alone: no table)")
    p.add_argument("--data", default="", help="benchmark folder with test_list.txt (default: the shipped weights' simulated benchmark)")
    p.add_argument("--sequences", type=int, default=0, help="first N test recordings (default: 0 = all)")
    p.add_argument("--per-subject", type=int, default=0, help="at most N test recordings per simulated person (default: 0 = all)")
    p.add_argument("--duration", type=float, default=AblateConfig.duration, help="crop each to its first S seconds (0: whole; default: %(default)g)")
    p.add_argument("--keyframe-hz", type=float, default=AblateConfig.keyframe_hz, help="graph keyframe rate (default: %(default)g)")
    p.add_argument("--sensor-start", action="store_true",
                   help="every estimator starts from the sensors (no ground truth read), scored after yaw + translation alignment "
                        "(default: the benchmark protocol, true start state, no alignment)")
    p.add_argument("--backend", choices=BACKENDS, default="process", help="process pool (default), serial, or ray (needs the ray package)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel workers (default: cores = %(default)s)")
    p.add_argument("--cache", default="", help="per-cell cache folder (default: ~/.cache/mario-fg/ablate)")
    p.add_argument("--refresh", action="store_true", help="recompute cached cells made with another estimator source version")
    p.add_argument("--out", default=AblateConfig.out, help="report stem: STEM.md and STEM.json (default: %(default)s)")
    p.add_argument("--figures", default=AblateConfig.figures, help="figure folder (default: %(default)s)")
    p.add_argument("--no-compute", action="store_true", help="write the tables from the cached cells only (the rest: pending)")
    p.add_argument("--no-figures", action="store_true", help="tables only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
