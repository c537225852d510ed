"""The one input boundary: what kind an input is, and opening it.

Every command that takes an input file opens it here (``vislog estimate``, ``export``,
``info``, ``report --truth``), and so do :func:`vislog.io.logs.mcap.read_log` and
:func:`~vislog.io.logs.mcap.log_info` when given a path:

- :func:`sniff_input` tells the kind of an input (:class:`InputKind`) from its first bytes and
  its suffix: MCAP by its magic, video by suffix, Parquet by its magic, empty, binary, TUM, or
  else a CSV table. Where the command takes one, a path that is a flight recording (a rosbag2
  directory, a ROS 1 ``.bag``, a sqlite3 ``.db3``, or an MCAP of camera images without feature
  tracks: :func:`vislog.io.recording.is_recording`) is :attr:`InputKind.RECORDING`, opened by
  :func:`vislog.io.recording.open_recording`; where it takes images, an image file, any other
  folder, or a glob pattern is :attr:`InputKind.IMAGES`, listed by
  :func:`vislog.io.recording.image_sequence.list_image_sequence`.
- :func:`open_input` opens a path, ``-`` (standard input, read once), a pipe such as
  ``<(cat LOG)`` (readable once only, so it is read whole), a binary stream or bytes. A regular
  file is only sniffed (its first 4 KiB): its reader opens it itself (the tracks CSV reader maps
  it into memory), and a video is not opened at all.

Reading what was opened is the readers' job: :func:`vislog.io.logs.read.read_input` reads feature
tracks from an MCAP log or a tracks CSV, :mod:`vislog.io.recording` a flight recording.

The commands word their errors differently (``vislog estimate`` says "no such file", ``vislog
export`` "does not exist"); each wording is an :class:`InputWording`, so the messages stay as
documented while the checks exist once.
"""

from __future__ import annotations

import enum
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from vislog.errors import InputError
from vislog.io.logs.mcap.records import is_mcap

__all__ = [
    "HEAD_BYTES",
    "INPUT",
    "LOG",
    "TRACK_LOG",
    "VIDEO_SUFFIXES",
    "InputKind",
    "InputWording",
    "OpenedInput",
    "open_input",
    "sniff_input",
]

#: File name suffixes read as a video (by the video front end), whatever the content.
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".mjpg", ".mjpeg", ".webm")
#: Bytes sniffed at the start of an input.
HEAD_BYTES = 4096

Source = str | os.PathLike[str] | IO[bytes] | bytes | bytearray | memoryview


class InputKind(enum.Enum):
    """What an input is, as far as its first bytes (and its suffix) tell."""

    MCAP = "mcap"  # the MCAP magic
    RECORDING = "recording"  # a flight recording: rosbag2 directory, ROS 1 bag, sqlite3, or an
    # MCAP of camera images (vislog.io.recording.is_recording); only for wordings that take one
    VIDEO = "video"  # by suffix (VIDEO_SUFFIXES)
    IMAGES = "images"  # an image file, a folder of images or a glob pattern
    # (vislog.io.recording.image_sequence); only for wordings that take them
    PARQUET = "parquet"  # the Parquet magic PAR1
    EMPTY = "empty"  # nothing but white space
    JSONL = "jsonl"  # starts with a JSON object
    BINARY = "binary"  # a NUL byte without a known magic
    TUM = "tum"  # first data line: 8 numbers separated by white space
    CSV = "csv"  # any other text


def sniff_input(head: bytes, *, suffix: str = "") -> InputKind:
    """The kind of an input from its first bytes (up to :data:`HEAD_BYTES`) and its suffix.

    Parameters
    ----------
    head : bytes
        The input's first bytes.
    suffix : str
        The file name's suffix (``".mp4"``), or ``""`` for stdin, streams and bytes.

    Returns
    -------
    InputKind
        Checked in this order: video suffix, MCAP magic, Parquet magic, empty, JSON object,
        NUL byte, TUM line, CSV.
    """
    if suffix.lower() in VIDEO_SUFFIXES:
        return InputKind.VIDEO
    if is_mcap(head):
        return InputKind.MCAP
    if head.startswith(b"PAR1"):
        return InputKind.PARQUET
    if not head.strip():
        return InputKind.EMPTY
    if head.lstrip().startswith(b"{"):
        return InputKind.JSONL
    if b"\x00" in head:
        return InputKind.BINARY
    for raw in head.decode("utf-8", errors="replace").splitlines():
        text = raw.split("#", 1)[0].strip()
        if text:
            parts = text.split()
            return (
                InputKind.TUM if len(parts) == 8 and all(map(_is_number, parts)) else InputKind.CSV
            )
    return InputKind.CSV


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass(frozen=True, slots=True)
class InputWording:
    """How one command words the errors of opening its input (``{src}``: the argument as
    given, ``{name}``: the input's name in messages).

    ``blank_is_empty``: white space only counts as empty (else only zero bytes do, and the
    reader reports the rest); ``binary``: the message for binary data without a magic (None:
    the reader reports it).
    """

    stdin_name: str
    missing: str
    directory: str
    unreadable: str
    empty: str
    blank_is_empty: bool = False
    binary: str | None = None
    raw_names: bool = False  # name a path as given ("./x.csv"), not as a Path prints it
    videos: bool = False  # a path with a video suffix is a video (not opened here)
    recordings: bool = False  # a path that is a flight recording is one (not opened here)
    images: bool = False  # an image, a folder of images or a glob is an image input (not opened)


#: ``vislog estimate``: a track log (MCAP or CSV) or a video.
TRACK_LOG = InputWording(
    stdin_name="<stdin>",
    missing="{src}: no such file; give a track log (MCAP or CSV), or - for stdin",
    directory="{src}: is a directory; give a track log file (MCAP or CSV)",
    unreadable="cannot read {src}: {err}; check the permissions",
    empty="{name}: empty input; expected an MCAP or CSV track log",
    blank_is_empty=True,
    binary=(
        "{name}: neither MCAP nor CSV (binary data without the MCAP magic); "
        "give an MCAP log or a CSV with columns t_s,frame,feature_id,u_px,v_px"
    ),
    raw_names=True,
    videos=True,
    recordings=True,
    images=True,
)
#: ``vislog export`` and :func:`read_input`: an MCAP log or a tracks CSV.
INPUT = InputWording(
    stdin_name="stdin",
    missing="input {src} does not exist or is not a file; check the path",
    directory="input {src} does not exist or is not a file; check the path",
    unreadable="cannot read input {src}: {err}; check the permissions",
    empty="input {name} is empty; give an MCAP log or a tracks CSV",
    recordings=True,
)
#: :func:`vislog.io.logs.mcap.read_log` and ``vislog info``: an MCAP log.
LOG = InputWording(
    stdin_name="stdin",
    missing="log {src} does not exist; check the path",
    directory="log {src} is a directory; give an MCAP file",
    unreadable="cannot read log {src}: {err}",
    empty="log {name} is empty; expected an MCAP file",
)


@dataclass(frozen=True, slots=True)
class OpenedInput:
    """An input, opened and sniffed.

    Attributes
    ----------
    kind : InputKind
    name : str
        How messages name it: the path as given, the wording's stdin name, ``<bytes>``, or the
        stream's name.
    path : Path or None
        A regular file (or a video) that its reader opens itself; ``data`` is then None.
    data : bytes or None
        The whole content, where it could be read once only (stdin, a pipe, a stream) or was
        given as bytes.
    """

    kind: InputKind
    name: str
    path: Path | None = None
    data: bytes | None = None

    def content(self) -> bytes:
        """The whole content (a regular file is read now)."""
        if self.data is not None:
            return self.data
        assert self.path is not None
        return self.path.read_bytes()

    def source(self) -> Path | bytes:
        """What to hand a reader: the path of a regular file, else the bytes."""
        return self.path if self.data is None and self.path is not None else self.content()


def open_input(
    source: Source, *, wording: InputWording = INPUT, name: str | None = None
) -> OpenedInput:
    """Open and sniff an input (see the module docstring for what ``source`` may be).

    Parameters
    ----------
    source : str, PathLike, binary stream or bytes
        A path, ``"-"`` for standard input, a readable binary stream or the content.
    wording : InputWording
        The messages of the command: :data:`TRACK_LOG`, :data:`INPUT` or :data:`LOG`.
    name : str, optional
        How messages name the input (default: see :class:`OpenedInput`).

    Returns
    -------
    OpenedInput

    Raises
    ------
    InputError
        Missing, a directory, unreadable, empty, or binary data where the wording rejects it.
    """
    path: Path | None = None
    data: bytes | None = None
    if isinstance(source, bytes | bytearray | memoryview):
        data, label = bytes(source), "<bytes>"
    elif isinstance(source, str | os.PathLike):
        if isinstance(source, str) and source == "-":
            data, label = sys.stdin.buffer.read(), wording.stdin_name
        else:
            path = Path(source)
            label = str(source) if wording.raw_names else str(path)
            if wording.videos and sniff_input(b"", suffix=path.suffix) is InputKind.VIDEO:
                # The video reader opens (and checks) it.
                return OpenedInput(InputKind.VIDEO, name or label, path=path)
            if wording.recordings and _is_recording(path):
                # The recording reader opens (and checks) it.
                return OpenedInput(InputKind.RECORDING, name or label, path=path)
            if wording.images and _is_image_input(source):
                # The image sequence's lister opens (and checks) it.
                return OpenedInput(InputKind.IMAGES, name or label, path=path)
            data = _open_path(path, label, wording)
    else:
        data, label = source.read(), str(getattr(source, "name", "<stream>"))
    name = name or label
    if data is None:  # a regular file: sniff its head only
        assert path is not None
        try:
            with path.open("rb") as fh:
                head = fh.read(HEAD_BYTES)
        except OSError as err:
            raise InputError(wording.unreadable.format(src=label, err=err.strerror)) from None
        if not head:
            raise InputError(wording.empty.format(name=name))
    else:
        head = data[:HEAD_BYTES]
        if not data:
            raise InputError(wording.empty.format(name=name))
    kind = sniff_input(head)
    if kind is InputKind.EMPTY and wording.blank_is_empty:
        # Only the head was read: a CSV of blank lines longer than the head is still empty.
        content = data if data is not None else path.read_bytes()  # type: ignore[union-attr]
        if not content.strip():
            raise InputError(wording.empty.format(name=name))
    if kind in (InputKind.BINARY, InputKind.PARQUET) and wording.binary is not None:
        raise InputError(wording.binary.format(name=name))
    return OpenedInput(kind, name, path=path if data is None else None, data=data)


def _is_recording(path: Path) -> bool:
    """A flight recording (:func:`vislog.io.recording.is_recording`), and not unreadable."""
    from vislog.io.recording import is_recording

    try:
        return is_recording(path)
    except (OSError, InputError):
        return False  # the track-log path reports it


def _is_image_input(source: str | os.PathLike[str]) -> bool:
    """An image file, a folder (not a recording) or a glob pattern
    (:func:`vislog.io.recording.image_sequence.is_image_input`)."""
    from vislog.io.recording.image_sequence import is_image_input

    return is_image_input(os.fspath(source))


def _open_path(path: Path, src: str, wording: InputWording) -> bytes | None:
    """None for a regular file (sniffed later); the content of a pipe or other special file."""
    if not path.exists():
        raise InputError(wording.missing.format(src=src))
    if path.is_dir():
        raise InputError(wording.directory.format(src=src))
    if path.is_file():
        return None
    try:  # a pipe (`<(...)`) can be read once only
        return path.read_bytes()
    except OSError as err:
        raise InputError(wording.unreadable.format(src=src, err=err.strerror)) from None
