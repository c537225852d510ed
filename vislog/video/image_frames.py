"""Photos and image sequences as a :class:`~vislog.video.pipeline.FrameSource`.

:class:`ImageSequenceFrames` decodes the files of an
:class:`~vislog.io.recording.image_sequence.ImageSequence` (listed and timed by
:func:`~vislog.io.recording.image_sequence.list_image_sequence`) to 8-bit gray, in name order,
decoded on a pool of threads ahead of the tracker
(:func:`vislog.io.recording.frame_stream.decode_ahead`; a JPEG is decoded straight to its luma). ``frame`` is the 0-based index in name order, ``t_ns``
the sequence's time stamp.

A file that cannot be read or decoded is delivered as ``None``: the tracker keeps its frame with
the status ``image_decode_failed`` and :attr:`ImageSequenceFrames.warnings` names the first ones.
A sequence without any image delivers one such frame (frame 0 at ``t_ns = 0``), so that an empty
folder or glob gives its status row rather than an error.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vislog.io.recording.frame_stream import decode_ahead, frame_threads
from vislog.io.recording.image_sequence import ImageSequence
from vislog.io.recording.images import CompressedImageFields, ImageDecodeError

__all__ = ["ImageSequenceFrames", "codec_of"]

_NAMED_FAILURES = 3
_CODEC_BY_SUFFIX = {
    ".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".bmp": "bmp", ".tif": "tiff",
    ".tiff": "tiff", ".webp": "webp", ".pgm": "pnm", ".ppm": "pnm",
}  # fmt: skip


def codec_of(path: Path) -> str:
    """The codec an image file's suffix names (``"png"``, ``"jpeg"``, ...)."""
    return _CODEC_BY_SUFFIX.get(path.suffix.lower(), "png")


class ImageSequenceFrames:
    """8-bit gray frames of an image sequence (module docstring).

    Parameters
    ----------
    sequence : ImageSequence
    threads : int, optional
        Threads of the frame pipeline in all, the caller's included
        (:func:`~vislog.io.recording.frame_stream.frame_threads`; 1: serial; default
        ``$VISLOG_FRAME_THREADS``, else the cores, at most 8).
    ahead : int
        Images per decoded batch (one batch is decoded while the tracker works on the last).

    Attributes
    ----------
    name, width, height, fps, frame_count, truncated, warnings
        As :class:`~vislog.video.pipeline.FrameSource` (``width``/``height`` are 0: checked on
        the first decoded frame; ``fps`` from the time stamps, 0 when they are unknown).
    keeps_undecoded : bool
        True: a run in which no frame decodes still gives its rows (status
        ``image_decode_failed``) instead of an error.
    decode_failures : int
        Frames that could not be decoded (after iteration).
    """

    keeps_undecoded = True

    def __init__(
        self, sequence: ImageSequence, *, threads: int | None = None, ahead: int = 32
    ) -> None:
        self.sequence = sequence
        self.name = sequence.name
        self.width = 0
        self.height = 0
        self.fps = sequence.fps
        self.frame_count = max(len(sequence.paths), 1)
        self.warnings: list[str] = list(sequence.warnings)
        self.decode_failures = 0
        self.threads = frame_threads(threads)
        self._ahead = ahead

    @property
    def truncated(self) -> bool:
        """Always False: a sequence of files has no announced length to fall short of."""
        return False

    def _messages(self) -> Iterator[tuple[int, CompressedImageFields | str]]:
        for i, path in enumerate(self.sequence.paths):
            try:
                data = path.read_bytes()
            except OSError as err:
                yield i, f"cannot read it: {err.strerror}"
                continue
            yield i, CompressedImageFields(format=codec_of(path), data=data)

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8] | None]]:
        """``(frame, t_ns, gray or None)`` in name order."""
        seq = self.sequence
        if not seq.paths:
            self.decode_failures = 1
            yield 0, 0, None
            return
        reasons: list[str] = []
        unreadable = CompressedImageFields(format="png", data=b"")
        try:
            for (i, msg), img in decode_ahead(
                self._messages(),
                fields=lambda m: m[1] if isinstance(m[1], CompressedImageFields) else unreadable,
                threads=self.threads, ahead=self._ahead,
            ):  # fmt: skip
                if isinstance(img, ImageDecodeError):
                    self.decode_failures += 1
                    if len(reasons) < _NAMED_FAILURES:
                        why = msg if isinstance(msg, str) else img.reason
                        reasons.append(f"{seq.paths[i].name} ({why})")
                    yield i, int(seq.t_ns[i]), None
                else:
                    yield i, int(seq.t_ns[i]), img
        finally:
            if self.decode_failures:
                more = self.decode_failures - len(reasons)
                self.warnings.append(
                    f"{self.name}: {self.decode_failures} image(s) could not be decoded: "
                    + "; ".join(reasons)
                    + (f"; and {more} more" if more > 0 else "")
                    + "; their rows have the status image_decode_failed"
                )
