"""Atomic file output: write to a temporary file beside the target, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from mario_fg.errors import InputError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success.

    On any exception (and on SIGTERM / Ctrl-C, which the CLI turns into exceptions) the
    temporary file is removed and ``path`` is left untouched; concurrent writers each rename
    a whole file, so the last one wins. The result gets the mode a plain ``open()`` would give
    (0666 minus the umask), not ``mkstemp``'s private 0600. A target that cannot be written (an
    existing folder, a read-only or missing folder that cannot be made) is an
    :class:`InputError` naming it.
    """
    target = Path(path)
    if str(path) == "":
        raise InputError("output path is empty")
    if target.is_dir():
        raise InputError(f"{target}: is a folder, cannot write a file there")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise InputError(f"{target}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        try:
            os.replace(tmp_path, target)
        except OSError as exc:
            raise InputError(f"{target}: cannot write there ({exc.strerror or exc})") from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_report(stem: str | os.PathLike, payload: dict, text: str) -> None:
    """Write a benchmark's figures to ``stem.json`` and its Markdown report to ``stem.md`` (atomically)."""
    import json

    write_text_atomic(f"{stem}.json", json.dumps(payload, indent=2) + "\n")
    write_text_atomic(f"{stem}.md", text)
