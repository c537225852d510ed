"""Quiet, clean stderr: what C libraries print never reaches the terminal as raw lines.

OpenCV's own log is off (``OPENCV_LOG_LEVEL``, set in :mod:`vislog.cli.main`), and so is its
FFmpeg backend's (``OPENCV_FFMPEG_LOGLEVEL``). libjpeg, inside ``cv2.imdecode``, still writes
``Corrupt JPEG data: ...`` to file descriptor 2 for every damaged frame it decodes. While a
command runs, :func:`native_stderr` points descriptor 2 (where C code writes) at a temporary
file and Python's ``sys.stderr`` (where vislog's messages, progress bars and tracebacks go) at a
duplicate of the real stderr. At the end the file is read: libjpeg's warnings become one vislog
warning with their count, OpenCV/FFmpeg log lines are dropped, and anything else C code printed
is passed on unchanged (after vislog's own lines, never in the middle of one).
"""

from __future__ import annotations

import io
import os
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager, suppress

from vislog.io.atomic import scratch_file

#: libjpeg's warnings on damaged data (jerror.h's JWRN_* texts), counted, not printed.
_LIBJPEG = re.compile(
    r"^(Corrupt JPEG data|Premature end of JPEG file|Invalid SOS parameters|"
    r"Warning: unknown JFIF revision|Inconsistent progression sequence|"
    r"Corrupt JPEG data: bad Huffman code|Huffman table 0x|JPEG datastream contains no image)"
)
#: OpenCV (``[ WARN:0@1.2] ...``) and FFmpeg (``[h264 @ 0x55...] ...``) log lines, dropped.
_LIBRARY_LOG = re.compile(r"^\[\s*(WARN|ERROR|INFO|DEBUG)|^\[[\w.,-]+ @ 0x[0-9a-f]+\]")


def _summary(captured: bytes) -> tuple[int, list[str]]:
    """The number of libjpeg warnings in ``captured`` and the lines to pass on."""
    n_jpeg = 0
    other: list[str] = []
    for line in captured.decode("utf-8", "replace").splitlines():
        if _LIBJPEG.match(line):
            n_jpeg += 1
        elif line.strip() and not _LIBRARY_LOG.match(line):
            other.append(line)
    return n_jpeg, other


@contextmanager
def native_stderr() -> Iterator[None]:
    """Capture what C libraries write to descriptor 2 while the block runs (module docstring).

    Does nothing when ``sys.stderr`` is not descriptor 2 (a test runner's capture, an embedding
    application's stream).
    """
    try:
        active = sys.stderr.fileno() == 2
    except (AttributeError, ValueError, OSError, io.UnsupportedOperation):
        active = False
    if not active:
        yield
        return
    sys.stderr.flush()
    python_stderr = sys.stderr
    try:  # no room for the capture file (a full /tmp): run uncaptured rather than fail
        capture = scratch_file()  # closed in finally
    except OSError:
        yield
        return
    real = os.dup(2)
    own = open(  # noqa: SIM115 - closed in finally
        os.dup(real), "w", encoding=python_stderr.encoding, errors="backslashreplace", buffering=1
    )
    os.dup2(capture.fileno(), 2)
    sys.stderr = own
    try:
        yield
    finally:
        with suppress(OSError, ValueError):
            own.flush()
        sys.stderr = python_stderr
        os.dup2(real, 2)
        os.close(real)
        with suppress(OSError, ValueError):
            own.close()
        capture.seek(0)
        n_jpeg, other = _summary(capture.read())
        capture.close()
        with suppress(OSError, ValueError):  # stderr itself gone: nothing left to tell
            if n_jpeg:
                python_stderr.write(
                    f"vislog: warning: libjpeg found corrupt data {n_jpeg} time(s) while "
                    "decoding camera frames (decoded with damage where possible; undecodable "
                    "frames have status image_decode_failed)\n"
                )
            for line in other:
                python_stderr.write(line + "\n")
            python_stderr.flush()
