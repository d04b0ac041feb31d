"""``mario-fg`` / ``python -m mario_fg``: the command line, with Ctrl-C covered while it loads.

The console script imports this module (only the standard library), which then imports
:mod:`mario_fg.cli`; a Ctrl-C that arrives while that loads exits with one line
(130) instead of a traceback; nothing has been written at that point. A signal during the
interpreter's own start-up (``site``: before any of this project's code runs) is Python's.
"""

from __future__ import annotations

import sys


def main() -> int:
    """Load :mod:`mario_fg.cli` and run its ``main`` on ``sys.argv``."""
    try:
        from mario_fg.cli import main as cli_main
    except KeyboardInterrupt:
        print("mario-fg: interrupted", file=sys.stderr)
        return 130
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
