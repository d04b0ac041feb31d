"""Exceptions the CLI turns into one-line messages with a non-zero exit."""


class InputError(ValueError):
    """Bad input: missing/unreadable file, malformed content, implausible units.

    The message is one line that names the file (or stream) and the problem.
    """
