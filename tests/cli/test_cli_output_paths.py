"""Every output option of every command, given a path it cannot write.

Three ways an output fails: a path under a regular file (``FILE/sub``), a read-only directory,
a full disk. Each must give exit code 1, exactly one ``vislog: error:`` line naming the path
(no ``Traceback``), and no file written: not the target, no temporary file, no other output of
the run. The path-under-a-file case runs through the real ``python -m vislog``. A read-only
directory runs for real only for a non-root user (root ignores permissions); for root it is
injected in-process (``EACCES`` from the permission check and from every create). A full disk
is a real, filled tiny tmpfs where one can be mounted (root on Linux, through the real
process), else an ``ENOSPC`` injected in-process at ``os.fsync`` (where every atomic output's
data reaches the disk). An output directory a run created may stay behind, empty.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from _cli import CliRunner

from vislog.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
LOG = ROOT / "sample_data" / "landing.mcap"

#: (id, argv with ``{OUT}`` for the unusable path): every output option of every command.
#: Other outputs a case needs go to stdout (``-o -``) so that the bad one is the only file.
CASES: list[tuple[str, list[str]]] = [
    ("estimate-o", ["estimate", str(LOG), "-o", "{OUT}.csv"]),
    ("estimate-o-mcap", ["estimate", str(LOG), "-o", "{OUT}.mcap"]),
    ("estimate-ros2", ["estimate", str(LOG), "--ros2", "-o", "{OUT}"]),
    (
        "track-o",
        ["track", "{VIDEO}", "--calib", "{CAM}", "--reference", "{REF}", "-o", "{OUT}.csv"],
    ),
    (
        "track-annotate",
        [
            *("track", "{VIDEO}", "--calib", "{CAM}", "--reference", "{REF}", "-o", "-"),
            *("--annotate", "{OUT}.mcap"),
        ],
    ),
    ("report-out", ["report", str(LOG), "-t", str(LOG), "--no-plots", "--out", "{OUT}"]),
    ("report-tum", ["report", str(LOG), "-t", str(LOG), "--tum", "{OUT}"]),
    ("report-html", ["report", str(LOG), "-t", str(LOG), "--html-only", "--out", "{OUT}"]),
    ("simulate-o", ["simulate", "-o", "{OUT}.mcap", "--duration", "0.3"]),
    ("simulate-csv-dir", ["simulate", "-o", "-", "--csv-dir", "{OUT}", "--duration", "0.3"]),
    ("simulate-video", ["simulate", "-o", "-", "--video", "{OUT}.mp4", "--duration", "0.3"]),
    ("evaluate-o", ["evaluate", "noise", "-o", "{OUT}", "--trials", "2"]),
    ("pad", ["pad", "{OUT}.pdf", "--dictionary", "4x4_50", "--size-m", "0.5", "--quiet"]),
    ("export-dir", ["export", str(LOG), "-o", "{OUT}"]),
    (
        "export-mcap",
        ["export", "{TRACKS}", "--calib", "{CAM}", "--reference", "{REF}", "-o", "{OUT}.mcap"],
    ),
]
IDS = [c[0] for c in CASES]


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """A short simulated flight: its video, camera, reference and tracks (independent inputs
    for track and export)."""
    d = tmp_path_factory.mktemp("flight")
    res = subprocess.run(
        [
            *(sys.executable, "-m", "vislog", "simulate", "-o", str(d / "sim.mcap")),
            *("--csv-dir", str(d / "csv"), "--video", str(d / "v.mp4"), "--duration", "0.3"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    return {
        "VIDEO": str(d / "v.mp4"),
        "CAM": str(d / "csv" / "camera.yaml"),
        "REF": str(d / "csv" / "reference.yaml"),
        "TRACKS": str(d / "csv" / "tracks.csv"),
    }


def _argv(template: list[str], out: Path, flight: dict[str, str]) -> list[str]:
    return [a.format(OUT=out, **flight) for a in template]


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if not p.is_dir()}


def _check(code: int, stderr: str, *needles: str) -> None:
    assert "Traceback" not in stderr, stderr
    lines = stderr.strip().splitlines()
    errors = [ln for ln in lines if ln.startswith("vislog: error: ")]
    assert len(errors) == 1, stderr
    assert code == 1, stderr
    for needle in needles:  # "a|b": either
        assert any(n.lower() in errors[0].lower() for n in needle.split("|")), stderr


def _subprocess(argv: list[str], cwd: Path) -> tuple[int, str]:
    """Exit code and stderr (stdout may be an MCAP log: ``-o -``)."""
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *argv],
        cwd=cwd,
        capture_output=True,
        timeout=300,
        check=False,
    )
    return res.returncode, res.stderr.decode("utf-8", errors="replace")


@pytest.mark.parametrize(("name", "template"), CASES, ids=IDS)
def test_path_under_a_regular_file(
    tmp_path: Path, flight: dict[str, str], name: str, template: list[str]
) -> None:
    (tmp_path / "afile").write_text("x\n")
    code, err = _subprocess(_argv(template, Path("afile") / "sub", flight), tmp_path)
    _check(code, err, "afile", "not a directory")
    assert _files(tmp_path) == {"afile"} and (tmp_path / "afile").read_text() == "x\n"


@contextlib.contextmanager
def _denied(monkeypatch: pytest.MonkeyPatch, ro: Path) -> Iterator[None]:
    """``ro`` behaves as a read-only directory would for a normal user, even for root."""
    real_access, real_mkstemp, real_mkdtemp, real_mkdir = (
        os.access,
        tempfile.mkstemp,
        tempfile.mkdtemp,
        os.mkdir,
    )

    def under(path: object) -> bool:
        return path is not None and Path(os.fspath(path)).resolve().is_relative_to(ro.resolve())  # type: ignore[arg-type]

    def denied(path: object) -> PermissionError:
        return PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    def access(path: object, mode: int, *a: object, **k: object) -> bool:
        return False if under(path) and mode & os.W_OK else real_access(path, mode, *a, **k)  # type: ignore[arg-type]

    def mkstemp(*a: object, dir: object = None, **k: object) -> tuple[int, str]:
        if under(dir):
            raise denied(dir)
        return real_mkstemp(*a, dir=dir, **k)  # type: ignore[arg-type, call-overload, no-any-return]

    def mkdtemp(*a: object, dir: object = None, **k: object) -> str:
        if under(dir):
            raise denied(dir)
        return real_mkdtemp(*a, dir=dir, **k)  # type: ignore[arg-type, call-overload, no-any-return]

    def mkdir(path: object, *a: object, **k: object) -> None:
        if under(Path(os.fspath(path)).parent):  # type: ignore[arg-type]
            raise denied(path)
        real_mkdir(path, *a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", access)
    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    monkeypatch.setattr(os, "mkdir", mkdir)
    yield


ROOT_USER = os.name == "posix" and os.geteuid() == 0


@pytest.mark.parametrize(("name", "template"), CASES, ids=IDS)
def test_read_only_directory(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    flight: dict[str, str],
    name: str,
    template: list[str],
) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    argv = _argv(template, Path("ro") / "out", flight)
    if ROOT_USER:  # root ignores permissions: make the OS say what it says to a user
        monkeypatch.chdir(tmp_path)
        with _denied(monkeypatch, ro):
            res = CliRunner().invoke(app, argv)
        code, err = res.exit_code, res.stderr
    else:
        ro.chmod(0o555)
        try:
            code, err = _subprocess(argv, tmp_path)
        finally:
            ro.chmod(0o755)
    _check(code, err, "ro/out", "writable|permission")
    assert _files(tmp_path) == set()


def _mount_full_tmpfs(mount: Path) -> bool:
    """Mount a 256 KiB tmpfs on ``mount`` and fill it to the last byte; False where one
    cannot be mounted (not root, not Linux, a container without the capability)."""
    if sys.platform != "linux" or not ROOT_USER or shutil.which("mount") is None:
        return False
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)],
        capture_output=True,
        check=False,
    )
    if res.returncode != 0:
        return False
    fd = os.open(mount / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        with contextlib.suppress(OSError):
            while os.write(fd, b"\0" * 4096) > 0:
                pass
    finally:
        os.close(fd)
    return True


@pytest.fixture(scope="module")
def full_disk(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path | None]:
    """A full tmpfs (unmounted afterwards), or ``None`` where none can be mounted."""
    mount = tmp_path_factory.mktemp("full")
    if not _mount_full_tmpfs(mount):
        yield None
        return
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=False)


@pytest.mark.parametrize(("name", "template"), CASES, ids=IDS)
def test_full_disk(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    full_disk: Path | None,
    flight: dict[str, str],
    name: str,
    template: list[str],
) -> None:
    if full_disk is None:  # no tmpfs here: the disk fills where the data reaches it
        monkeypatch.chdir(tmp_path)

        def fsync(fd: int) -> None:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        monkeypatch.setattr(os, "fsync", fsync)
        res = CliRunner().invoke(app, _argv(template, Path("out"), flight))
        _check(res.exit_code, res.stderr, "out", "No space left on device")
        assert _files(tmp_path) == set()
        return
    for p in full_disk.iterdir():
        if p.name != "filler":
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    code, err = _subprocess(_argv(template, full_disk / "out", flight), tmp_path)
    _check(code, err, str(full_disk / "out"), "space")
    assert _files(full_disk) == {"filler"} and _files(tmp_path) == set()


@pytest.mark.parametrize(
    ("err", "needles"),
    [
        (OSError(errno.EIO, os.strerror(errno.EIO), "disk.bin"), ("disk.bin", "check the path")),
        (OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), ("No space left", "free some space")),
        (PermissionError(errno.EACCES, os.strerror(errno.EACCES), "x"), ("x:", "permissions")),
    ],
)
def test_error_gate_turns_any_oserror_into_one_line(
    capsys: pytest.CaptureFixture[str], err: OSError, needles: tuple[str, ...]
) -> None:
    """The last net: an ``OSError`` no reader or writer converted is one line, exit 1."""
    import typer

    from vislog.cli._common import error_gate

    with pytest.raises(typer.Exit) as exit_info, error_gate():
        raise err
    assert exit_info.value.exit_code == 1
    _check(1, capsys.readouterr().err, *needles)
