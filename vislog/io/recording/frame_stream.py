"""Decode a stream of image messages ahead of the tracker, on other threads, in order.

:func:`decode_ahead` is the frame pipeline of recordings and image folders: the caller's thread
reads the messages (MCAP chunks, CDR deserialization, file reads: Python, under the GIL) and
hands them in batches of ``ahead`` to a pool of decoding threads
(:func:`~vislog.io.recording.images.decode_many`; ``cv2.imdecode`` releases the GIL), one batch
ahead; it takes the decoded frames back in input order and tracks them. Decoding batch ``k + 1``
therefore overlaps tracking batch ``k``, and memory stays flat in the stream's length. Two other
designs measured slower on the loaded 2-core machine (``docs/performance.md`` section 6): a
reading thread that also decodes (its Python holds the GIL against the tracker's thread: whole
process 12-37 % slower than serial) and one pool task per frame (14-20 % slower than batches).

Thread count (:func:`frame_threads`): the threads of the frame pipeline **in all, the caller's
(tracking) thread included**:

- ``1``: serial, everything in the caller's thread (no thread is started);
- ``N > 1``: ``N - 1`` decoding threads beside the caller's (each batch split among them).

The default is the environment variable ``VISLOG_FRAME_THREADS`` when it is set, else the cores
this process may use (at most 8). Decoding is deterministic, so every thread count gives the
same frames, bit for bit.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar, cast

from vislog.errors import UsageError
from vislog.io.recording.images import (
    Decoded,
    ImageDecodeError,
    ImageFields,
    Mode,
    decode,
    decode_many,
)

__all__ = ["ENV_FRAME_THREADS", "decode_ahead", "frame_threads", "opencv_threads"]

#: Environment variable with the default thread count of the frame pipeline.
ENV_FRAME_THREADS = "VISLOG_FRAME_THREADS"
_MAX_DEFAULT = 8
T = TypeVar("T")


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def frame_threads(threads: int | None = None) -> int:
    """The frame pipeline's thread count, the caller's thread included (module docstring).

    Parameters
    ----------
    threads : int, optional
        Given: used as it is (at least 1). None: ``$VISLOG_FRAME_THREADS`` when set, else the
        cores this process may use, at most 8.

    Raises
    ------
    UsageError
        ``threads`` or the environment variable is not a whole number >= 1.
    """
    if threads is not None:
        if threads < 1:
            raise UsageError(f"the frame pipeline needs at least 1 thread, got {threads}")
        return int(threads)
    raw = os.environ.get(ENV_FRAME_THREADS, "").strip()
    if not raw:
        return min(_MAX_DEFAULT, _cores())
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise UsageError(
            f"environment variable {ENV_FRAME_THREADS}={raw!r} is not a whole number >= 1; "
            "set it to the threads of the frame pipeline (1: serial) or unset it"
        )
    return n


def decode_ahead(
    messages: Iterable[T],
    *,
    fields: Callable[[T], ImageFields] | None = None,
    threads: int | None = None,
    ahead: int = 32,
    mode: Mode = "gray",
    mono16_shift: int = 8,
) -> Iterator[tuple[T, Decoded]]:
    """Decode a stream of image messages ahead of the caller, in input order (module docstring).

    Parameters
    ----------
    messages : iterable of T
        The messages, or the reader's own records; iterated in the caller's thread only (so it
        need not be thread-safe), at most two batches before the frame being handed out.
    fields : callable, optional
        Maps an item to its :class:`~vislog.io.recording.images.CompressedImageFields` /
        :class:`~vislog.io.recording.images.RawImageFields`; default: the items are the fields.
    threads : int, optional
        Threads in all, the caller's included (:func:`frame_threads`; 1: serial).
    ahead : int
        Frames per decoded batch (> 0); at most two batches are decoded and not yet taken.
    mode, mono16_shift
        As :func:`~vislog.io.recording.images.decode_compressed`.

    Yields
    ------
    (item, image or ImageDecodeError)
        In input order; an undecodable message comes with its
        :class:`~vislog.io.recording.images.ImageDecodeError` (not raised). An exception of the
        iterator itself (a file the reader refuses) is raised in the caller's thread; with
        threads, the frames of the batch being read go with it (the recording readers end a
        truncated or damaged file without raising: every complete frame comes out).
    """
    if ahead <= 0:
        raise ValueError(f"ahead must be positive, got {ahead}")
    get = fields if fields is not None else cast(Callable[[T], ImageFields], lambda m: m)
    n = frame_threads(threads)
    if n == 1:
        for m in messages:
            try:
                img: Decoded = decode(get(m), mode=mode, mono16_shift=mono16_shift)
            except ImageDecodeError as err:
                img = err
            yield m, img
        return
    for batch in decode_many(
        messages, fields=get, batch_size=ahead, n_threads=n - 1, mode=mode,
        mono16_shift=mono16_shift,
    ):  # fmt: skip
        yield from batch


def opencv_threads(threads: int) -> int:
    """The cores left beside a frame pipeline of ``threads`` (the caller's included): the
    cores this process may use less the ``threads - 1`` decoding threads, at least 1. The pad
    tracker limits OpenCV's own pool to it while frames are decoded ahead
    (:meth:`vislog.video.pipeline.TrackingRun.batches`)."""
    return max(1, _cores() - (threads - 1))
