"""The one atomic writer (``vislog.io.atomic``): its crash, fsync and permission policy."""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import vislog
from vislog.errors import InputError
from vislog.io import atomic
from vislog.io.atomic import (
    AtomicFile,
    atomic_output,
    atomic_path,
    write_bytes_atomic,
    write_text_atomic,
)


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and umask")
def test_a_killed_writer_leaves_the_old_file(tmp_path: Path) -> None:
    """SIGKILL in the middle of a write: the target is the old file, whole."""
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    code = (
        "import sys, time\n"
        "from vislog.io.atomic import atomic_output\n"
        f"with atomic_output({str(target)!r}) as fh:\n"
        "    fh.write(b'x' * 1_000_000); fh.flush()\n"
        "    print('writing', flush=True)\n"
        "    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == b"writing"
    partial = [p for p in tmp_path.iterdir() if p.name.startswith(".out.bin.")]
    assert len(partial) == 1 and partial[0].stat().st_size == 1_000_000  # it was mid-write
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stdout.close()
    assert target.read_bytes() == b"old"


class _Crash(Exception):
    pass


def _crash_in_output(target: Path) -> None:
    with atomic_output(target) as fh:
        fh.write(b"half")
        raise _Crash


def _crash_in_path(target: Path) -> None:
    with atomic_path(target, suffix=".mp4") as tmp:
        assert tmp.suffix == ".mp4" and tmp.parent == target.parent
        tmp.write_bytes(b"half")
        raise _Crash


def _crash_in_write(target: Path) -> None:
    write_bytes_atomic(target, object())  # type: ignore[arg-type]  # created, then write fails


@pytest.mark.parametrize("crash", [_crash_in_output, _crash_in_path, _crash_in_write])
def test_an_exception_mid_write_leaves_nothing(tmp_path: Path, crash: object) -> None:
    with pytest.raises((_Crash, TypeError)):
        crash(tmp_path / "new.bin")  # type: ignore[operator]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX permissions")
@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_mode_is_what_open_gives(tmp_path: Path, umask: int) -> None:
    old = os.umask(umask)
    try:
        with open(tmp_path / "by_open", "wb"):
            pass
        expected = _mode(tmp_path / "by_open")
        assert expected == 0o666 & ~umask
        prior = tmp_path / "prior.txt"
        prior.write_text("old")
        os.chmod(prior, 0o600)  # an old target's mode is not kept
        write_text_atomic(prior, "new")
        with atomic_path(tmp_path / "video.mp4", suffix=".mp4") as tmp:
            tmp.write_bytes(b"v")
        af = AtomicFile(tmp_path / "stream.bin")
        af.open().write(b"s")
        af.commit()
    finally:
        os.umask(old)
    for name in ("prior.txt", "video.mp4", "stream.bin"):
        assert _mode(tmp_path / name) == expected, name
    assert (tmp_path / "prior.txt").read_text() == "new"


def test_fsync_comes_before_the_rename(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        calls.append("fsync")
        real_fsync(fd)

    def replace(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> None:
        calls.append("replace")
        real_replace(a, b)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    write_bytes_atomic(tmp_path / "a", b"a")
    with atomic_path(tmp_path / "b") as tmp:
        tmp.write_bytes(b"b")
    assert calls == ["fsync", "replace", "fsync", "replace"]


def test_errors_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist; create it first"):
        AtomicFile(tmp_path / "no" / "x")
    with pytest.raises(InputError, match="it is a directory"):
        write_text_atomic(tmp_path, "x")


def test_no_other_module_writes_files_its_own_way() -> None:
    """Temporary files, renames and fsync live in vislog.io.atomic only."""
    package = Path(vislog.__file__).resolve().parent
    own = re.compile(r"\bos\.replace\(|\btempfile\b|\bfsync\(|\.write_bytes\(|\.write_text\(")
    hits = sorted(
        str(p.relative_to(package))
        for p in package.rglob("*.py")
        if own.search(p.read_text(encoding="utf-8"))
    )
    assert hits == ["io/atomic.py"], hits


def test_stdout_is_counted(capfdbinary: pytest.CaptureFixture[bytes]) -> None:
    with atomic_output("-") as fh:
        fh.write(b"abc")
        assert fh.tell() == 3
    assert capfdbinary.readouterr().out == b"abc"
