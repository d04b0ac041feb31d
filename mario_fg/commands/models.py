"""``mario-fg models``: list the shipped network weights with their validation figures; the Base network
the pipeline runs for each backbone (``nets.registry.base_model``) is marked."""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("models", help="list the shipped network weights")
    p.add_argument("--json", action="store_true", help="print the full index as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mario_fg.nets.registry import base_model, shipped_index

    index = shipped_index()
    if args.json:
        print(json.dumps(index, indent=2))
        return 0
    if not index:
        print("no shipped models")
        return 0
    bases = {base_model(rec["arch"]): rec["arch"] for rec in index.values() if "arch" in rec}
    for name, rec in sorted(index.items()):
        val = rec.get("validation", {})
        figures = ", ".join(f"{k}={v:.4g}" for k, v in val.items() if isinstance(v, float))
        role = f"  (the Base of {bases[name]})" if name in bases else ""
        print(f"{name:16s} {rec.get('params', 0):>8d} params  {figures}{role}")
    return 0
