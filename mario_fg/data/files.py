"""Input paths: one-line errors that say what a path really is (missing, a symlink loop, a FIFO, ...).

``Path.exists()`` / ``is_file()`` answer False for a symlink loop, a FIFO or a device alike, so
"file not found" would blame the wrong thing; reading a FIFO or ``/dev/zero`` would block or
never end. :func:`require_input` stats the path once and names the problem.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from mario_fg.errors import InputError

_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def path_kind(st: os.stat_result) -> str:
    """What a stat result describes: ``file``, ``folder`` or e.g. ``a FIFO (named pipe)``."""
    if stat.S_ISREG(st.st_mode):
        return "file"
    if stat.S_ISDIR(st.st_mode):
        return "folder"
    for test, name in _KINDS:
        if test(st.st_mode):
            return name
    return "not a regular file"


def require_input(path: str | os.PathLike, folder: bool = False, what: str = "") -> Path:
    """``path`` as a :class:`Path` if it is a readable regular file (or, with ``folder``, a folder).

    :class:`InputError` naming ``what`` (e.g. ``--est``) and the path otherwise: empty, not
    found, a broken symlink, a symlink loop, no permission, a FIFO/device/socket, a folder
    where a file is needed.
    """
    label = f"{what} " if what else ""
    if str(path) == "":
        raise InputError(f"{label or 'input path'}: empty path")
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        if os.path.lexists(p):
            raise InputError(f"{label}{p}: broken symlink (to {os.readlink(p)})") from None
        raise InputError(f"{label}{p}: file not found") from None
    except PermissionError:
        raise InputError(f"{label}{p}: permission denied") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{label}{p}: symlink loop") from None
        if exc.errno == errno.ENOTDIR:
            raise InputError(f"{label}{p}: a parent of this path is a file, not a folder") from None
        raise InputError(f"{label}{p}: cannot be read ({exc.strerror})") from None
    kind = path_kind(st)
    if kind == "file" or (folder and kind == "folder"):
        if not os.access(p, os.R_OK):
            raise InputError(f"{label}{p}: permission denied")
        return p
    if kind == "folder":
        raise InputError(f"{label}{p}: is a folder, expected a file")
    raise InputError(f"{label}{p}: is {kind}, not a regular file")


def available_memory_bytes() -> int | None:
    """Memory the kernel reports as available (``MemAvailable``, bytes); None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None
