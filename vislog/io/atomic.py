"""Atomic output files and ``-`` for stdout.

Every file vislog writes goes through :func:`atomic_output`: the data is written to a temporary
file in the target directory and renamed into place only when the writer finished without an
exception, so a crash or a ``Ctrl-C`` never leaves a half-written output behind (a reader sees
either the old file or the complete new one). ``-`` means standard output; the stream is wrapped
so that ``tell()`` counts the bytes written, which the MCAP writer needs (a pipe cannot ``tell``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from vislog.errors import InputError

__all__ = ["CountingWriter", "atomic_output", "is_stdio"]


def is_stdio(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is ``-`` (standard input or output)."""
    return isinstance(path, str) and path == "-"


class CountingWriter:
    """A write-only wrapper of a stream whose ``tell()`` counts the bytes (or chars) written.

    Parameters
    ----------
    stream : file object
        The stream to forward to (``sys.stdout.buffer``, a pipe, a socket file).
    """

    def __init__(self, stream: IO[Any]) -> None:
        self._stream = stream
        self._count = 0

    def write(self, data: Any) -> int:
        self._stream.write(data)
        self._count += len(data)
        return len(data)

    def tell(self) -> int:
        return self._count

    def flush(self) -> None:
        self._stream.flush()

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readable(self) -> bool:
        return False

    def close(self) -> None:
        """Flush only: the wrapped stream belongs to the caller."""
        self.flush()

    @property
    def closed(self) -> bool:
        return bool(getattr(self._stream, "closed", False))


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], *, binary: bool = True) -> Iterator[Any]:
    """Open ``path`` for writing atomically (temporary file + rename), or stdout for ``-``.

    Parameters
    ----------
    path : str or PathLike
        Target file, or ``"-"`` for standard output.
    binary : bool
        Yield a binary stream (default) or a UTF-8 text stream with ``\\n`` line ends.

    Yields
    ------
    file object
        Writable; for ``-`` a :class:`CountingWriter` around ``sys.stdout(.buffer)``.

    Raises
    ------
    InputError
        When the target directory does not exist or is not writable.
    """
    if is_stdio(path):
        stream: IO[Any] = sys.stdout.buffer if binary else sys.stdout
        writer = CountingWriter(stream)
        yield writer
        writer.flush()
        return
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise InputError(
            f"cannot write {target}: directory {directory} does not exist; create it first"
        )
    if target.is_dir():
        raise InputError(f"cannot write {target}: it is a directory; give a file name")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as err:
        raise InputError(f"cannot write {target}: {err.strerror}; check the permissions") from None
    tmp = Path(tmp_name)
    try:
        if binary:
            fh: IO[Any] = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates 0600 files; give the output the usual umask-based permissions.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
