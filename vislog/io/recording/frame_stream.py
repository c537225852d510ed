"""Decode a stream of image messages ahead of the tracker, on other threads, in order.

:func:`decode_ahead` is the frame pipeline of recordings and image folders: the caller's thread
reads the messages (MCAP chunks, CDR deserialization, file reads: Python, under the GIL) and
hands each to a pool of decoding threads (``cv2.imdecode`` releases the GIL), keeping ``ahead``
frames in flight; it takes the decoded frames back in input order and tracks them. Decoding
frame ``k + 1 ... k + ahead`` therefore overlaps tracking frame ``k``, and memory stays flat in
the stream's length. Reading stays in the caller's thread on purpose: a reading thread holds the
GIL for its Python and, on a loaded 2-core machine, kept the tracker's thread waiting for it
(whole process 17-27 % slower than serial, ``docs/performance.md`` section 6).

Thread count (:func:`frame_threads`): the threads of the frame pipeline **in all, the caller's
(tracking) thread included**:

- ``1``: serial, everything in the caller's thread (no thread is started);
- ``N > 1``: ``N - 1`` decoding threads beside the caller's.

The default is the environment variable ``VISLOG_FRAME_THREADS`` when it is set, else the cores
this process may use (at most 8). Decoding is deterministic, so every thread count gives the
same frames, bit for bit.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar, cast

from vislog.errors import UsageError
from vislog.io.recording.images import (
    Decoded,
    ImageDecodeError,
    ImageFields,
    Mode,
    decode,
)

__all__ = ["ENV_FRAME_THREADS", "decode_ahead", "frame_threads"]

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


def _decode_one(msg: ImageFields, mode: Mode, shift: int) -> Decoded:
    try:
        return decode(msg, mode=mode, mono16_shift=shift)
    except ImageDecodeError as err:
        return err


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
        need not be thread-safe), at most ``ahead`` items before the frame being handed out.
    fields : callable, optional
        Maps an item to its :class:`~vislog.io.recording.images.CompressedImageFields` /
        :class:`~vislog.io.recording.images.RawImageFields`; default: the items are the fields.
    threads : int, optional
        Threads in all, the caller's included (:func:`frame_threads`; 1: serial).
    ahead : int
        Frames decoded (or being decoded) and not yet taken, at most (> 0).
    mode, mono16_shift
        As :func:`~vislog.io.recording.images.decode_compressed`.

    Yields
    ------
    (item, image or ImageDecodeError)
        In input order; an undecodable message comes with its
        :class:`~vislog.io.recording.images.ImageDecodeError` (not raised). An exception of the
        iterator itself (a damaged file the reader refuses) is raised after the frames read
        before it.
    """
    if ahead <= 0:
        raise ValueError(f"ahead must be positive, got {ahead}")
    get = fields if fields is not None else cast(Callable[[T], ImageFields], lambda m: m)
    n = frame_threads(threads)
    if n == 1:
        for m in messages:
            yield m, _decode_one(get(m), mode, mono16_shift)
        return
    yield from _threaded(messages, get, n - 1, ahead, mode, mono16_shift)


def _threaded(
    messages: Iterable[T],
    get: Callable[[T], ImageFields],
    decoders: int,
    ahead: int,
    mode: Mode,
    shift: int,
) -> Iterator[tuple[T, Decoded]]:
    """Read in the caller's thread, decode on ``decoders`` pool threads, ``ahead`` in flight."""
    it = iter(messages)
    window: deque[tuple[T, Future[Decoded]]] = deque()
    failure: BaseException | None = None
    with ThreadPoolExecutor(decoders, thread_name_prefix="vislog-decode") as pool:
        try:
            while True:
                while failure is None and len(window) < ahead:
                    try:
                        m = next(it)
                    except StopIteration:
                        break
                    except Exception as err:  # raised after the frames read before it
                        failure = err
                        break
                    window.append((m, pool.submit(_decode_one, get(m), mode, shift)))
                if not window:
                    break
                m, fut = window.popleft()
                yield m, fut.result()
            if failure is not None:
                raise failure
        finally:
            for _m, fut in window:
                fut.cancel()
