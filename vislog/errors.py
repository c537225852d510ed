"""Exceptions meant for users, with the exit codes the CLI maps them to.

Library code raises these for problems a user can fix (a missing file, a bad column, an
unreadable calibration); programmer errors stay ``ValueError``/``TypeError``. The CLI turns a
``VislogError`` into one line on stderr and ``exit_code``; see ``docs/cli.md`` for the table.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_BAD_INPUT = 1
EXIT_USAGE = 2
EXIT_TRUNCATED = 3
EXIT_THRESHOLD = 4


class VislogError(Exception):
    """Base class of user-facing errors: the message says what, where, and what to do."""

    exit_code: int = EXIT_BAD_INPUT


class InputError(VislogError):
    """An input file or stream cannot be used (missing, empty, wrong format, bad values)."""


class ConfigError(VislogError):
    """A calibration, reference or scenario file is missing keys or has invalid values."""


class OutputError(InputError):
    """An output file or directory cannot be written: a part of its path is a file, the
    directory is read-only or missing, the disk is full. Exit code 1, like every bad path."""


class UsageError(VislogError):
    """Options that do not fit together."""

    exit_code = EXIT_USAGE


def printable(text: str, *, limit: int = 60) -> str:
    """``text`` for a one-line message: cut before its first character that is not printable
    ASCII (raw bytes of a damaged or binary file never reach the terminal) and after ``limit``
    characters, with ``...`` where it was cut."""
    n = 0
    for ch in text:
        if not " " <= ch <= "~":
            break
        n += 1
    shown = text[: min(n, limit)]
    return shown + ("..." if len(shown) < len(text) else "")


def shown_value(value: object, *, limit: int = 40) -> str:
    """``repr`` of a file's value for a message, or a description of it when it holds bytes
    that are not printable ASCII (or is longer than ``limit``)."""
    text = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
    if printable(text, limit=limit) == text:
        return repr(text)
    return f"a value of {len(text)} characters with binary or non-ASCII bytes"
