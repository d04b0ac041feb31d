"""The ``mario-fg`` command line: one entry point, one module per subcommand.

Each subcommand module exposes ``register(subparsers)`` that adds its parser and sets
``func`` to a callable taking the parsed ``argparse.Namespace`` and returning an exit code.
Bad input raises :class:`mario_fg.errors.InputError`, printed here as one line (exit 2); so
are bad input/output paths (:mod:`mario_fg.commands.options`), checked before the command runs.
Ctrl-C (also while the modules load) exits 130 and SIGTERM/SIGHUP 128 + the signal, both with
one line and after the temporary outputs are removed (``mario_fg.atomic``); a Ctrl-C while this
module loads is caught by the console script's entry (:mod:`mario_fg.__main__`). Before ``main``
installs the handlers this module imports only the standard library and ``mario_fg.errors``.
"""

from __future__ import annotations

import argparse
import importlib
import signal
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


class OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (``mario-fg CMD: error: argument --x: ...``, exit 2), no usage dump."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or of ``command`` alone (only its module is imported: a
    call does not pay for the imports of the others, e.g. torch for ``info``)."""
    parser = OneLineParser(
        prog="mario-fg",
        description="Camera-free head tracking from head-worn IMUs, magnetometer and barometer.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    names = [f"mario_fg.commands.{command}"] if f"mario_fg.commands.{command}" in SUBCOMMAND_MODULES else SUBCOMMAND_MODULES
    for name in names:
        importlib.import_module(name).register(sub)
    return parser


def _subcommand(argv: list[str]) -> str | None:
    """The subcommand named by ``argv`` (its first argument when that is not an option)."""
    return argv[0] if argv and not argv[0].startswith("-") else None


def _one_line_warnings(command: str) -> None:
    """Show warnings as ``mario-fg COMMAND: warning: message`` on stderr."""

    def show(message, *_location, **_extra) -> None:
        print(f"mario-fg {command}: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


class Terminated(BaseException):
    """SIGTERM / SIGHUP as an exception, so that ``finally`` blocks (temporary outputs) run."""


_RECEIVED: list[int] = []
"""Signals received during this ``main`` (an import may turn the exception into another one)."""


def _terminate(signum, _frame) -> None:
    _RECEIVED.append(signum)
    raise Terminated(signum)


def _interrupt(signum, _frame) -> None:
    _RECEIVED.append(signum)
    raise KeyboardInterrupt


def _install_signal_handlers() -> dict:
    """SIGTERM and SIGHUP raise :class:`Terminated`, SIGINT KeyboardInterrupt; returns the previous handlers."""
    _RECEIVED.clear()
    previous = {}
    for sig, handler in ((signal.SIGTERM, _terminate), (signal.SIGHUP, _terminate), (signal.SIGINT, _interrupt)):
        try:
            previous[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):  # not the main thread
            pass
    return previous


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns the exit status (2: bad input, 130: Ctrl-C, 143: terminated)."""
    previous = _install_signal_handlers()
    prog = "mario-fg"
    try:
        argv = sys.argv[1:] if argv is None else argv
        parser = build_parser(_subcommand(argv))
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help (0) or a bad option (2), already printed
            return int(exc.code or 0)
        prog = f"mario-fg {args.command}"
        _one_line_warnings(args.command)
        from mario_fg.commands.options import check_declared_paths

        check_declared_paths(args)
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"{prog}: terminated by signal {exc.args[0]}", file=sys.stderr)
        return 128 + int(exc.args[0])
    except BrokenPipeError:
        sys.stderr.close()  # the reader went away (``mario-fg info ... | head``): nothing left to say
        return 141
    except BaseException:
        if not _RECEIVED:
            raise
        # a signal raised inside a module being imported (or a C extension) comes out as another exception
        sig = _RECEIVED[0]
        print(f"{prog}: interrupted" if sig == signal.SIGINT else f"{prog}: terminated by signal {sig}", file=sys.stderr)
        return 130 if sig == signal.SIGINT else 128 + sig
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
