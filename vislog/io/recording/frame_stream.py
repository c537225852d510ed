"""Read and decode a stream of image messages ahead of the tracker, on other threads, in order.

:func:`decode_ahead` is the frame pipeline of recordings and image folders: a *reader thread*
pulls the messages from the caller's iterator (MCAP chunks, CDR deserialization, file reads) and
decodes them (``cv2.imdecode``, which releases the GIL), or hands them to a pool of decoding
threads, and puts each frame into a bounded queue; the caller's thread takes them out in input
order and tracks them. Reading and decoding therefore overlap tracking, frame by frame, and at
most ``ahead`` decoded frames wait in the queue (memory flat in the stream's length).

Thread count (:func:`frame_threads`): the threads of the frame pipeline **in all, the caller's
(tracking) thread included**:

- ``1``: serial, everything in the caller's thread (no thread is started);
- ``2``: one reader thread that also decodes, beside the caller's;
- ``N > 2``: the reader thread and ``N - 1`` decoding threads.

The default is the environment variable ``VISLOG_FRAME_THREADS`` when it is set, else the cores
this process may use (at most 8). Decoding is deterministic, so every thread count gives the
same frames, bit for bit.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, TypeVar, cast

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


class _Failure:
    """An exception raised by the reader thread, carried to the caller's thread."""

    def __init__(self, err: BaseException) -> None:
        self.err = err


_END = object()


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
        The messages, or the reader's own records. It is iterated by one thread only (the
        reader thread, or the caller's when ``threads`` is 1), so it need not be thread-safe;
        it must not be touched elsewhere until this generator is exhausted or closed.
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
        iterator itself (a damaged file the reader refuses) is raised in the caller's thread
        after the frames before it.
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
    """The reader thread (+ ``decoders`` pool threads when more than one) feeding a queue."""
    q: queue.Queue[Any] = queue.Queue(maxsize=ahead)
    stop = threading.Event()
    pool = (
        ThreadPoolExecutor(decoders, thread_name_prefix="vislog-decode") if decoders > 1 else None
    )

    def put(item: object) -> bool:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def read() -> None:
        try:
            for m in messages:
                if stop.is_set():
                    return
                f = get(m)
                out: Decoded | Future[Decoded] = (
                    _decode_one(f, mode, shift)
                    if pool is None
                    else pool.submit(_decode_one, f, mode, shift)
                )
                if not put((m, out)):
                    return
        except BaseException as err:  # carried to the caller's thread and raised there
            put(_Failure(err))
            return
        put(_END)

    reader = threading.Thread(target=read, name="vislog-frames", daemon=True)
    reader.start()
    try:
        while True:
            item = q.get()
            if item is _END:
                break
            if isinstance(item, _Failure):
                raise item.err
            m, out = item
            yield m, (out.result() if isinstance(out, Future) else out)
    finally:
        stop.set()
        while reader.is_alive():  # unblock a reader waiting on a full queue, then wait
            try:
                q.get_nowait()
            except queue.Empty:
                reader.join(timeout=0.05)
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
