"""Atomic output files and ``-`` for stdout: the one way vislog writes a file.

Every file vislog writes (tables, logs, YAML, TUM, plots, videos, annotated logs) goes through
:class:`AtomicFile`, directly or through :func:`atomic_output`, :func:`atomic_path`,
:func:`write_bytes_atomic` or :func:`write_text_atomic`. The policy, the same for all:

- **Temporary file, then rename.** The data is written to a temporary file
  ``.<name>.<random><suffix>`` in the target's directory (so the rename cannot cross file
  systems) and renamed over the target (``os.replace``) only when the writer finished without
  an exception. A crash, an exception or a ``Ctrl-C`` never leaves a partial output behind: a
  reader sees the old file or the complete new one, and the temporary file is removed.
- **fsync before the rename.** The file's data is flushed and ``fsync``-ed before it is
  renamed, so that after a power loss the target is never a renamed but empty file. The
  directory is not ``fsync``-ed: after a crash just at the rename the old file may come back,
  but never a partial new one.
- **Permissions as ``open()`` gives them.** ``0o666`` less the process's umask (``0o644`` with
  the usual umask ``022``), whatever the temporary file had (``mkstemp`` makes it ``0o600``)
  and whatever mode an old target had.
- **Directories** (a rosbag2 bag, :func:`atomic_directory`): staged in a hidden temporary
  directory beside the target, every file and the directory ``fsync``-ed, then renamed into
  place; an existing target is never replaced (like ``ros2 bag record``), and nothing is left
  behind on an exception.
- **Missing parent directories** are created when :func:`create_parents` is on (every ``vislog``
  command turns it on: one rule for the command line, docs/cli.md); the directories created for
  an output that is then not committed are removed again. Off (the library's default), a
  missing target directory is an error.
- **Errors.** A missing target directory, a target that is a directory, or a directory that
  cannot be written to raise :class:`vislog.errors.InputError` (one line, what to do).
- **Unusable paths and failed writes** (a path through a regular file, ``FILE/sub``; a read-only
  directory; a full disk, a read-only file system) raise :class:`vislog.errors.OutputError` (an
  ``InputError``: one line naming the path and what to do, exit code 1), never a bare
  ``OSError``; the file being written is removed. :func:`check_output_file` and
  :func:`ensure_directory` run these checks before a command starts its work, so that a bad
  second output fails before the first is written.

``-`` means standard output (:func:`atomic_output`); the stream is wrapped so that ``tell()``
counts the bytes written, which the MCAP writer needs (a pipe cannot ``tell``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextvars import ContextVar
from pathlib import Path
from typing import IO, Any

from vislog.errors import InputError, OutputError

__all__ = [
    "AtomicFile",
    "CountingWriter",
    "atomic_directory",
    "atomic_output",
    "atomic_path",
    "create_parents",
    "creates_parents",
    "file_mode",
    "is_stdio",
    "output_error",
    "write_bytes_atomic",
    "write_text_atomic",
]


#: Whether a missing target directory is created (:func:`create_parents`).
_CREATE_PARENTS: ContextVar[bool] = ContextVar("vislog_create_parents", default=False)


@contextlib.contextmanager
def create_parents(on: bool = True) -> Iterator[None]:
    """Within the block, create the missing parent directories of every output (the CLI's rule)."""
    token = _CREATE_PARENTS.set(on)
    try:
        yield
    finally:
        _CREATE_PARENTS.reset(token)


def creates_parents() -> bool:
    """Whether missing parent directories of outputs are created here (:func:`create_parents`)."""
    return _CREATE_PARENTS.get()


def _make_parents(directory: Path, target: Path) -> list[Path]:
    """Create ``directory`` and its missing parents when the policy is on; the created ones,
    deepest first (to remove if the output is not committed)."""
    if directory.is_dir() or not _CREATE_PARENTS.get():
        return []
    missing = [d for d in (directory, *directory.parents) if not d.exists()]
    try:
        directory.mkdir(parents=True)
    except OSError as err:
        for d in missing:  # deepest first: undo what this call created
            with contextlib.suppress(OSError):
                d.rmdir()
        raise InputError(
            f"cannot write {target}: cannot create the directory {directory} "
            f"({err.strerror or err}); choose another place"
        ) from None
    return missing


def _remove_created(created: list[Path]) -> None:
    for d in created:  # deepest first; only if still empty
        with contextlib.suppress(OSError):
            d.rmdir()


def is_stdio(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is ``-`` (standard input or output)."""
    return isinstance(path, str) and path == "-"


def file_mode() -> int:
    """The mode of a new output file: ``0o666`` less the umask (what ``open()`` gives)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def scratch_file() -> IO[bytes]:
    """An anonymous temporary file (removed when closed, never renamed into place): scratch
    space such as the CLI's capture of what C libraries print on stderr, not an output."""
    return tempfile.TemporaryFile()


#: ``errno`` values of a write that fails because of where it writes, not what it writes.
_WRITE_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO, errno.EACCES, errno.EPERM}
)


def _hint(err: OSError) -> str:
    if err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return "free some space or choose another place"
    if err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "check the permissions or choose another place"
    if err.errno == errno.ENOTDIR:
        return "a part of the path is a file, not a directory; choose another path"
    return "choose another path"


def output_error(path: str | os.PathLike[str], err: OSError, *, verb: str = "write") -> OutputError:
    """The one-line :class:`OutputError` for an ``OSError`` met writing ``path``.

    Parameters
    ----------
    path : str or PathLike
        The output the user named (not a temporary file).
    err : OSError
        What the operating system said.
    verb : str
        ``"write"`` or ``"create"`` (a directory).
    """
    reason = err.strerror or type(err).__name__
    return OutputError(f"cannot {verb} {path}: {reason}; {_hint(err)}")


def _file_in_path(directory: Path) -> Path | None:
    """The first existing ancestor of ``directory`` (itself included) when it is not a
    directory (a regular file, a dangling link), else ``None``."""
    for part in (directory, *directory.parents):
        if part.is_dir():
            return None
        if part.exists() or part.is_symlink():
            return part
    return None


def _check_directory(target: Path, directory: Path, *, verb: str = "write") -> None:
    if not directory.is_dir():
        blocker = _file_in_path(directory)
        if blocker is not None:
            raise OutputError(
                f"cannot {verb} {target}: cannot create the directory {directory} ({blocker} is "
                "a file, not a directory); choose another path"
            )
        raise OutputError(
            f"cannot {verb} {target}: directory {directory} does not exist; create it first"
        )
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot {verb} {target}: directory {directory} is not writable; "
            "check the permissions or choose another place"
        )


def check_output_file(path: str | os.PathLike[str], *, option: str | None = None) -> None:
    """Raise the :class:`OutputError` that writing the file ``path`` would meet, before any
    work is done (``-`` always passes): a target that is a directory, a regular file in its
    path, a directory that is not writable (the nearest existing one, when some are missing).

    Parameters
    ----------
    path : str or PathLike
        The output file.
    option : str, optional
        The option that named it (``"--video"``), for the message.
    """
    if is_stdio(path):
        return
    target = Path(path)
    label = Path(f"{option} {target}") if option else target
    if target.is_dir():
        raise OutputError(f"cannot write {label}: it is a directory; give a file name")
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir() and _file_in_path(directory) is None:
        # Missing directories: the writer creates them or says so; check where they would go.
        directory = next(p for p in (*directory.parents, Path(".")) if p.is_dir())
    _check_directory(label, directory)


def ensure_directory(
    path: str | os.PathLike[str], *, option: str | None = None, create: bool = True
) -> Path:
    """Create the output directory ``path`` (and its parents) if missing, or raise one
    :class:`OutputError` saying why it cannot be used.

    Parameters
    ----------
    path : str or PathLike
        The output directory.
    option : str, optional
        The option that named it (``"--csv-dir"``), for the message.
    create : bool
        Create it (default), or only check that it could be created (a preflight).

    Returns
    -------
    Path
        ``path``, which now exists (unless ``create`` is false) and is writable.
    """
    d = Path(path)
    label = Path(f"{option} {d}") if option else d
    if not d.is_dir() and (d.exists() or d.is_symlink()):
        raise OutputError(f"cannot use {label}: it is a file, not a directory; give a directory")
    if not d.is_dir():
        parent = d.parent if str(d.parent) else Path(".")
        blocker = _file_in_path(parent)
        if blocker is not None:
            raise OutputError(
                f"cannot create {label}: {blocker} is a file, not a directory; choose another path"
            )
        if not create:
            existing = next(p for p in (parent, *parent.parents, Path(".")) if p.is_dir())
            _check_directory(label, existing, verb="create")
            return d
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise output_error(label, err, verb="create") from None
    if not os.access(d, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write into {label}: it is not writable; "
            "check the permissions or choose another directory"
        )
    return d


def _is_write_failure(err: OSError, tmp: Path) -> bool:
    """Whether ``err``, raised inside a writer's block, is the output's (a full disk, a
    read-only file system) rather than, say, an input file's."""
    if err.filename is not None:
        return str(err.filename) == str(tmp)
    return err.errno in _WRITE_ERRNOS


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


class AtomicFile:
    """A temporary file beside ``path``: :meth:`commit` moves it into place, :meth:`abort`
    removes it (the module docstring gives the policy).

    Parameters
    ----------
    path : str or PathLike
        The target file.
    suffix : str
        Suffix of the temporary file's name (``".mp4"`` where the writer picks its format from
        the name).

    Attributes
    ----------
    target, tmp : Path
        The target and the temporary file.

    Raises
    ------
    InputError
        The directory does not exist or is not writable, or the target is a directory.
    """

    def __init__(self, path: str | os.PathLike[str], *, suffix: str = ".tmp") -> None:
        check_output_file(path)  # a file in the path, a read-only directory: OutputError
        target = Path(path)
        directory = target.parent if str(target.parent) else Path(".")
        self._created = _make_parents(directory, target)
        if not directory.is_dir():
            raise InputError(
                f"cannot write {target}: directory {directory} does not exist; create it first"
            )
        if target.is_dir():
            raise InputError(f"cannot write {target}: it is a directory; give a file name")
        try:
            fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=directory)
        except OSError as err:
            _remove_created(self._created)
            raise InputError(
                f"cannot write {target}: {err.strerror}; check the permissions"
            ) from None
        self.target = target
        self.tmp = Path(tmp_name)
        self._fd: int | None = fd
        self._fh: IO[Any] | None = None

    def open(self, *, binary: bool = True) -> IO[Any]:
        """The temporary file as a stream (binary, or UTF-8 text with ``\\n`` line ends)."""
        if self._fd is None:
            raise ValueError("AtomicFile.open: opened already, or committed or aborted")
        fd, self._fd = self._fd, None
        if binary:
            self._fh = os.fdopen(fd, "wb")
        else:
            self._fh = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        return self._fh

    def release(self) -> Path:
        """Close our descriptor so that another writer can write ``tmp`` by name."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        return self.tmp

    def commit(self) -> Path:
        """Flush, fsync, set the mode and rename the file over the target; returns the target.

        Raises
        ------
        OutputError
            Any of these steps failed (a full disk shows at the flush or the fsync).
        """
        try:
            return self._commit()
        except OSError as err:
            raise output_error(self.target, err) from None

    def _commit(self) -> Path:
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None
        else:  # written by name (or not at all): fsync it through a descriptor of our own
            self.release()
            fd = os.open(self.tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.chmod(self.tmp, file_mode())
        os.replace(self.tmp, self.target)
        return self.target

    def abort(self) -> None:
        """Close and remove the temporary file (the target is left as it was)."""
        try:
            if self._fh is not None:
                fh, self._fh = self._fh, None
                with contextlib.suppress(OSError):  # its flush fails again on a full disk
                    fh.close()
            self.release()
        finally:
            with contextlib.suppress(OSError):
                self.tmp.unlink()
            _remove_created(self._created)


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
    with _file_output(path, binary=binary) as fh:
        yield fh


@contextlib.contextmanager
def _file_output(path: str | os.PathLike[str], *, binary: bool) -> Iterator[IO[Any]]:
    out = AtomicFile(path)
    try:
        yield out.open(binary=binary)
        out.commit()
    except OSError as err:
        out.abort()
        if _is_write_failure(err, out.tmp):
            raise output_error(out.target, err) from None
        raise
    except BaseException:
        out.abort()
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary file name for writers that open files by name (OpenCV's ``VideoWriter``),
    renamed over ``path`` when the block ends without an exception.

    Parameters
    ----------
    path : str or PathLike
        Target file.
    suffix : str
        Suffix of the temporary name (the writer may pick its container from it: ``".mp4"``).

    Yields
    ------
    Path
        The temporary file (it exists, empty); write it and close it inside the block.
    """
    out = AtomicFile(path, suffix=suffix)
    try:
        yield out.release()
        out.commit()
    except OSError as err:
        out.abort()
        if _is_write_failure(err, out.tmp):
            raise output_error(out.target, err) from None
        raise
    except BaseException:
        out.abort()
        raise


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to the file ``path`` atomically (``-`` is a file name here)."""
    with _file_output(path, binary=True) as fh:
        fh.write(data)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to the file ``path`` atomically, UTF-8 with ``\\n`` line ends."""
    with _file_output(path, binary=False) as fh:
        fh.write(text)


def _fsync_tree(root: Path) -> None:
    for path in (*sorted(root.rglob("*")), root):
        flags = os.O_RDONLY | (os.O_DIRECTORY if path.is_dir() else 0)
        try:
            fd = os.open(path, flags)
        except OSError:
            continue
        try:
            os.fsync(fd)  # a full disk or an I/O error shows here: raised, not suppressed
        except OSError as err:
            if err.errno in _WRITE_ERRNOS:
                raise
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A staging directory renamed to ``path`` when the block ends without an exception.

    Parameters
    ----------
    path : str or PathLike
        The directory to create; it must not exist, its parent must.

    Yields
    ------
    Path
        The staging directory's path, with the target's name (writers such as rosbags name the
        files inside after it); it does not exist yet: the writer creates it.

    Raises
    ------
    InputError
        The target exists (before or after writing) or its parent does not.
    """
    target = Path(path)
    if target.exists():
        raise InputError(f"cannot write {target}: it exists; remove it or choose another name")
    created = _make_parents(target.parent, target)
    if not target.parent.is_dir():
        raise InputError(
            f"cannot write {target}: directory {target.parent} does not exist; create it first"
        )
    tmp_root = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    committed = False
    try:
        staged = tmp_root / target.name
        yield staged
        _fsync_tree(staged)
        if target.exists():
            raise InputError(f"cannot write {target}: it appeared while writing")
        os.rename(staged, target)
        committed = True
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
        if not committed:
            _remove_created(created)
