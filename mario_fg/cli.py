"""The ``mario-fg`` command line: one entry point, one module per subcommand.

Each subcommand module exposes ``register(subparsers)`` that adds its parser and sets
``func`` to a callable taking the parsed ``argparse.Namespace`` and returning an exit code.
Bad input raises :class:`mario_fg.errors.InputError`, printed here as one line (exit 2).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from mario_fg.errors import InputError

SUBCOMMAND_MODULES: tuple[str, ...] = (
    "mario_fg.commands.info",
    "mario_fg.commands.evaluate",
    "mario_fg.commands.simulate",
    "mario_fg.commands.estimate",
    "mario_fg.commands.demo",
    "mario_fg.commands.orient",
    "mario_fg.commands.train",
    "mario_fg.commands.models",
    "mario_fg.commands.ablate",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mario-fg",
        description="Camera-free head tracking from head-worn IMUs, magnetometer and barometer.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _one_line_warnings(command: str) -> None:
    """Show warnings as ``mario-fg COMMAND: warning: message`` on stderr."""

    def show(message, *_location, **_extra) -> None:
        print(f"mario-fg {command}: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _one_line_warnings(args.command)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"mario-fg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mario-fg {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
