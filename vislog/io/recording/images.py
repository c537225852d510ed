"""Decode camera image messages (ROS ``sensor_msgs`` and Foxglove schemas) to numpy arrays.

The functions take plain fields, not ``rosbags`` or protobuf objects, so that every reader (ROS 1,
ROS 2, MCAP with JSON or protobuf Foxglove schemas) can share them:

- :func:`decode_compressed` for ``sensor_msgs/msg/CompressedImage`` and ``foxglove.CompressedImage``
  (``format`` and ``data``);
- :func:`decode_raw` for ``sensor_msgs/msg/Image`` and ``foxglove.RawImage`` (``encoding``,
  ``width``, ``height``, ``step``, ``is_bigendian``, ``data``);
- :func:`decode_many` decodes a stream of messages in a thread pool, one batch ahead of the caller
  (``cv2.imdecode`` and ``cv2.cvtColor`` release the GIL), in order and with bounded memory.

Output modes (``mode``):

- ``"gray"`` (default, what the tracker takes): ``(H, W)`` uint8. Colour is converted with
  OpenCV's BT.601 weights (``0.299 R + 0.587 G + 0.114 B``); a JPEG is decoded straight to its
  luma channel (libjpeg's own grayscale output, which skips the chroma: the fastest path);
  a Bayer mosaic is demosaiced straight to gray (``cv2.COLOR_Bayer*2GRAY``).
- ``"bgr"``: ``(H, W, 3)`` uint8 in OpenCV's BGR order, for display and video; mono images are
  replicated into the three channels and alpha is dropped.

16-bit images (``mono16``, ``16UC1``, 16-bit PNG) become 8 bit by a fixed shift, ``v8 = min(v16
>> mono16_shift, 255)``; the default shift of 8 keeps the high byte, i.e. maps the full 16-bit
range linearly onto 0..255 (truncating). The mapping is the same for every frame (no per-frame
contrast stretch), so the brightness constancy the KLT tracker relies on holds; a camera that
delivers 10- or 12-bit data in the low bits wants ``mono16_shift=2`` or ``4``.

Bayer naming: ROS names the pattern from the first row's first two pixels (``bayer_rggb8``: row 0
``R G``, row 1 ``G B``); OpenCV names it from the second row's second and third pixels, so ROS
``rggb8`` is OpenCV's ``COLOR_BayerBG2BGR``, ``bggr8`` is ``BayerRG``, ``gbrg8`` is ``BayerGR`` and
``grbg8`` is ``BayerGB`` (``tests/io/test_images.py`` checks this against mosaics built from the
ROS definition).

Every failure (corrupt or truncated data, an unknown encoding or codec, a size that does not fit
the data) raises :class:`ImageDecodeError`, which readers turn into a row with status
``image_decode_failed``.
"""

from __future__ import annotations

import base64
import os
import re
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Literal, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CompressedImageFields",
    "ImageDecodeError",
    "RawImageFields",
    "decode",
    "decode_compressed",
    "decode_many",
    "decode_raw",
    "parse_compressed_format",
]

Mode = Literal["gray", "bgr"]
Image = NDArray[np.uint8]
BytesLike = bytes | bytearray | memoryview | NDArray[np.uint8] | str
T = TypeVar("T")


class ImageDecodeError(ValueError):
    """An image message that cannot be decoded; ``reason`` says why (one line, for the user).

    Parameters
    ----------
    reason : str
        What is wrong, e.g. ``"unknown encoding 'yuv420'"`` or ``"corrupt jpeg data"``.
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class CompressedImageFields:
    """The fields of ``sensor_msgs/msg/CompressedImage`` / ``foxglove.CompressedImage`` we need."""

    format: str
    data: BytesLike


@dataclass(frozen=True, slots=True)
class RawImageFields:
    """The fields of ``sensor_msgs/msg/Image`` / ``foxglove.RawImage`` we need.

    ``step`` is the row length in bytes (``>= width * bytes per pixel``; 0 means unpadded);
    ``is_bigendian`` matters only for 16-bit encodings.
    """

    encoding: str
    width: int
    height: int
    step: int
    data: BytesLike
    is_bigendian: bool = False


ImageFields = CompressedImageFields | RawImageFields


# --------------------------------------------------------------------------- helpers


def _buffer(data: BytesLike) -> NDArray[np.uint8]:
    """``data`` as a flat uint8 array without a copy (a ``str`` is base64, as in Foxglove JSON)."""
    if isinstance(data, str):
        try:
            data = base64.b64decode(data, validate=True)
        except ValueError:
            raise ImageDecodeError("data is a string but not valid base64") from None
    if isinstance(data, np.ndarray):
        if data.dtype != np.uint8:
            data = np.ascontiguousarray(data).view(np.uint8)
        return data.reshape(-1)
    return np.frombuffer(data, dtype=np.uint8)


def _cv2() -> Any:
    import cv2

    return cv2


def _to_8bit(img: NDArray[Any], shift: int) -> Image:
    """uint16 -> uint8 by ``min(v >> shift, 255)`` (see the module docstring); uint8 unchanged."""
    if img.dtype == np.uint8:
        return img
    if img.dtype != np.uint16:
        raise ImageDecodeError(f"unsupported pixel type {img.dtype}")
    if not 0 <= shift <= 8:
        raise ValueError(f"mono16_shift must be in 0..8, got {shift}")
    out = img >> np.uint16(shift)
    if shift < 8:
        np.minimum(out, 255, out=out)
    return out.astype(np.uint8)


def _owned(img: NDArray[np.uint8]) -> Image:
    """``img`` itself when it is a contiguous, writable array owning its memory, else a copy
    (never a view into a message's buffer)."""
    f = img.flags
    if f.owndata and f.writeable and f.c_contiguous:
        return img
    return np.array(img, dtype=np.uint8, order="C")


def _finish(img: NDArray[np.uint8], channels: str, mode: Mode) -> Image:
    """Convert a decoded ``(H, W[, C])`` uint8 image whose channels are ``channels`` (``"gray"``,
    ``"bgr"``, ``"rgb"``, ``"bgra"``, ``"rgba"``) to ``mode``; the result owns its memory."""
    cv2 = _cv2()
    if channels == "gray":
        if mode == "gray":
            return _owned(img)
        return np.asarray(cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_GRAY2BGR))
    code = {
        ("bgr", "gray"): cv2.COLOR_BGR2GRAY,
        ("rgb", "gray"): cv2.COLOR_RGB2GRAY,
        ("bgra", "gray"): cv2.COLOR_BGRA2GRAY,
        ("rgba", "gray"): cv2.COLOR_RGBA2GRAY,
        ("rgb", "bgr"): cv2.COLOR_RGB2BGR,
        ("bgra", "bgr"): cv2.COLOR_BGRA2BGR,
        ("rgba", "bgr"): cv2.COLOR_RGBA2BGR,
    }.get((channels, mode))
    if code is None:  # bgr -> bgr
        return _owned(img)
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(img), code))


# --------------------------------------------------------------------------- compressed

_CODECS = ("jpeg", "jpg", "png", "webp", "tiff", "bmp", "avif", "pnm")


@dataclass(frozen=True, slots=True)
class CompressedFormat:
    """A parsed ``CompressedImage.format``.

    ``codec`` is ``"jpeg"``, ``"png"``, ...; ``pixfmt`` the pixel format handed to the encoder
    (the ``compressed PIXFMT`` part, ``""`` when not given); ``original`` the pixel format before
    compression (the part before ``;``).
    """

    codec: str
    pixfmt: str
    original: str


_FORMAT_RE = re.compile(r"^\s*(?:(?P<orig>[\w]+)\s*;)?\s*(?P<rest>.*?)\s*$")


def parse_compressed_format(fmt: str) -> CompressedFormat:
    """Parse a ``CompressedImage.format`` string.

    Accepts the plain codec (``"jpeg"``, ``"png"``, ``"webp"``; Foxglove), ``""`` (bgr8 or mono8
    JPEG, the ROS default) and image_transport's ``"ORIG; CODEC compressed PIXFMT"``
    (``"bgr8; jpeg compressed bgr8"``, ``"rgb8; jpeg compressed bgr8"``,
    ``"mono8; png compressed mono8"``).

    Raises
    ------
    ImageDecodeError
        For depth images (``compressedDepth``) and unknown codecs.
    """
    m = _FORMAT_RE.match(fmt.lower())
    assert m is not None  # the pattern matches any string
    original = m.group("orig") or ""
    words = m.group("rest").split()
    if not words:
        return CompressedFormat("jpeg", "", original)
    if "compresseddepth" in words:
        raise ImageDecodeError(f"format {fmt!r} is a compressed depth image, not a camera image")
    codec = words[0]
    if codec not in _CODECS:
        raise ImageDecodeError(f"unknown image codec in format {fmt!r}")
    pixfmt = ""
    if len(words) >= 3 and words[1] == "compressed":
        pixfmt = words[2]
    elif len(words) != 1:
        raise ImageDecodeError(f"cannot parse image format {fmt!r}")
    return CompressedFormat("jpeg" if codec == "jpg" else codec, pixfmt, original)


def _sniff(buf: NDArray[np.uint8]) -> str:
    head = buf[:12].tobytes()
    if head.startswith(b"\xff\xd8\xff"):
        return "jpeg"
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "png"
    if head.startswith(b"RIFF") and head[8:12] == b"WEBP":
        return "webp"
    return ""


def decode_compressed(
    format: str, data: BytesLike, *, mode: Mode = "gray", mono16_shift: int = 8
) -> Image:
    """Decode a compressed image message.

    Parameters
    ----------
    format : str
        ``CompressedImage.format`` (see :func:`parse_compressed_format`).
    data : bytes-like, uint8 array, or str
        The encoded image (a ``str`` is base64, as in Foxglove's JSON encoding).
    mode : {"gray", "bgr"}
        Output: ``(H, W)`` gray or ``(H, W, 3)`` BGR, uint8.
    mono16_shift : int
        Right shift that takes a 16-bit PNG to 8 bit (module docstring).

    Returns
    -------
    (H, W) or (H, W, 3) uint8 ndarray

    Raises
    ------
    ImageDecodeError
        Empty, corrupt or truncated data (a JPEG without its end-of-image marker), depth images,
        unknown codecs.

    Notes
    -----
    The codec is taken from the data's signature (a mislabelled PNG still decodes); the pixel
    format matters only for ``compressed rgb8`` (the encoder was given RGB as if it were BGR, so
    the channels are swapped back). A JPEG damaged in the middle that libjpeg can resynchronise
    still decodes (with garbled blocks, and libjpeg's "Corrupt JPEG data" warning on stderr):
    OpenCV does not report such warnings, so only missing signatures, missing end markers and
    unreadable headers are detected.
    """
    cv2 = _cv2()
    try:
        return _decode_compressed(cv2, format, data, mode, mono16_shift)
    except cv2.error as err:
        raise ImageDecodeError(f"OpenCV cannot decode the image: {_cv2_reason(err)}") from None


def _cv2_reason(err: Exception) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[-1] if lines else type(err).__name__


def _decode_compressed(cv2: Any, format: str, data: BytesLike, mode: Mode, shift: int) -> Image:
    fmt = parse_compressed_format(format)
    buf = _buffer(data)
    if buf.size == 0:
        raise ImageDecodeError("empty image data")
    codec = _sniff(buf)
    if not codec:
        if fmt.codec in ("jpeg", "png", "webp"):
            raise ImageDecodeError(f"corrupt {fmt.codec} data (no {fmt.codec} signature)")
        codec = fmt.codec  # others: let OpenCV try
    if codec == "jpeg":
        # A truncated JPEG still decodes (the rest grey, a warning on stderr): insist on the
        # end-of-image marker, allowing the zero padding some drivers append.
        tail = buf[-64:].tobytes().rstrip(b"\x00")
        if not tail.endswith(b"\xff\xd9"):
            raise ImageDecodeError("truncated jpeg data (no end-of-image marker)")
    swap = fmt.pixfmt.startswith("rgb")
    if codec == "jpeg" and mode == "gray" and not swap:
        # Pixels as sent: EXIF orientation is ignored, as IMREAD_UNCHANGED below does.
        img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
        if img is None:
            raise ImageDecodeError("corrupt jpeg data")
        return np.asarray(img)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageDecodeError(f"corrupt {codec} data")
    img = _to_8bit(np.asarray(img), shift)
    if img.ndim == 2:
        return _finish(img, "gray", mode)
    n = img.shape[2]
    if n == 1:
        return _finish(img[:, :, 0], "gray", mode)
    if n not in (3, 4):
        raise ImageDecodeError(f"{codec} image with {n} channels")
    channels = ("rgb" if swap else "bgr") + ("a" if n == 4 else "")
    return _finish(img, channels, mode)


# --------------------------------------------------------------------------- raw

#: encoding -> (channels, bytes per channel, channel layout or Bayer/YUV code name)
_RAW: dict[str, tuple[int, int, str]] = {
    "mono8": (1, 1, "gray"),
    "8uc1": (1, 1, "gray"),
    "mono16": (1, 2, "gray"),
    "16uc1": (1, 2, "gray"),
    "bgr8": (3, 1, "bgr"),
    "8uc3": (3, 1, "bgr"),
    "rgb8": (3, 1, "rgb"),
    "bgra8": (4, 1, "bgra"),
    "8uc4": (4, 1, "bgra"),
    "rgba8": (4, 1, "rgba"),
    # ROS pattern name -> OpenCV's (see the module docstring).
    "bayer_rggb8": (1, 1, "BayerBG"),
    "bayer_bggr8": (1, 1, "BayerRG"),
    "bayer_gbrg8": (1, 1, "BayerGR"),
    "bayer_grbg8": (1, 1, "BayerGB"),
    # 4:2:2 packed YUV: ROS "yuv422" is UYVY, "yuv422_yuy2" is YUYV (Foxglove: uyvy, yuyv).
    # BT.601 video range (Y 16..235) as OpenCV converts it; "gray" is the Y bytes as they are.
    "uyvy": (2, 1, "UYVY"),
    "yuv422": (2, 1, "UYVY"),
    "yuyv": (2, 1, "YUY2"),
    "yuv422_yuy2": (2, 1, "YUY2"),
}


def _rows(buf: NDArray[np.uint8], height: int, row_bytes: int, step: int) -> NDArray[np.uint8]:
    """The ``(height, row_bytes)`` pixel bytes of a padded buffer (a strided view, no copy)."""
    need = step * (height - 1) + row_bytes
    if buf.size < need or buf.size > step * height:
        raise ImageDecodeError(
            f"data has {buf.size} bytes, expected step * height = {step} * {height} = "
            f"{step * height}"
        )
    return np.lib.stride_tricks.as_strided(
        buf, shape=(height, row_bytes), strides=(step, 1), writeable=False
    )


def decode_raw(
    encoding: str,
    width: int,
    height: int,
    step: int,
    is_bigendian: bool | int,
    data: BytesLike,
    *,
    mode: Mode = "gray",
    mono16_shift: int = 8,
) -> Image:
    """Decode an uncompressed image message.

    Parameters
    ----------
    encoding : str
        ``mono8``, ``mono16``, ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``bayer_rggb8``,
        ``bayer_bggr8``, ``bayer_gbrg8``, ``bayer_grbg8``, ``8UC1``, ``8UC3`` (taken as BGR, as
        OpenCV and cv_bridge do), ``8UC4`` (BGRA), ``16UC1`` (as mono16), ``uyvy``/``yuv422``,
        ``yuyv``/``yuv422_yuy2``; case-insensitive.
    width, height : int
        Image size, px.
    step : int
        Bytes per row, ``>= width * bytes per pixel`` (row padding is skipped); 0 means unpadded.
    is_bigendian : bool
        Byte order of 16-bit pixels.
    data : bytes-like, uint8 array, or str
        ``step * height`` bytes (the last row's padding may be missing); a ``str`` is base64.
    mode : {"gray", "bgr"}
        Output: ``(H, W)`` gray or ``(H, W, 3)`` BGR, uint8.
    mono16_shift : int
        16-bit to 8-bit shift (module docstring).

    Returns
    -------
    (H, W) or (H, W, 3) uint8 ndarray, owning its memory.

    Raises
    ------
    ImageDecodeError
        Unknown encoding, non-positive size, ``step`` too small, data size not matching.
    """
    key = encoding.strip().lower()
    spec = _RAW.get(key)
    if spec is None:
        raise ImageDecodeError(f"unknown image encoding {encoding!r}")
    channels, depth, _ = spec
    width, height, step = int(width), int(height), int(step)
    if width <= 0 or height <= 0:
        raise ImageDecodeError(f"image size {width}x{height} is not positive")
    row_bytes = width * channels * depth
    if step == 0:
        step = row_bytes
    if step < row_bytes:
        raise ImageDecodeError(
            f"step {step} is less than width * bytes per pixel = {width} * {channels * depth}"
        )
    rows = _rows(_buffer(data), height, row_bytes, step)
    cv2 = _cv2()
    try:
        return _convert_raw(cv2, rows, spec, bool(is_bigendian), mode, mono16_shift)
    except cv2.error as err:
        raise ImageDecodeError(
            f"OpenCV cannot convert the {key} image: {_cv2_reason(err)}"
        ) from None


def _convert_raw(
    cv2: Any,
    rows: NDArray[np.uint8],
    spec: tuple[int, int, str],
    is_bigendian: bool,
    mode: Mode,
    mono16_shift: int,
) -> Image:
    """Pixel bytes ``(height, row_bytes)`` of one of :data:`_RAW`'s layouts -> ``mode``."""
    channels, depth, layout = spec
    height = rows.shape[0]
    width = rows.shape[1] // (channels * depth)
    if depth == 2:
        if mono16_shift == 8:  # the high byte, straight from the buffer
            return _finish(rows[:, 0::2] if is_bigendian else rows[:, 1::2], "gray", mode)
        px = np.ascontiguousarray(rows).view(">u2" if is_bigendian else "<u2")
        return _finish(_to_8bit(px.astype(np.uint16), mono16_shift), "gray", mode)
    if layout.startswith("Bayer"):
        src = np.ascontiguousarray(rows)
        code = getattr(cv2, f"COLOR_{layout}2{'GRAY' if mode == 'gray' else 'BGR'}")
        return np.asarray(cv2.cvtColor(src, code))
    if layout in ("UYVY", "YUY2"):
        if mode == "gray":  # the luma bytes
            return _finish(rows[:, 1::2] if layout == "UYVY" else rows[:, 0::2], "gray", mode)
        src = np.ascontiguousarray(rows).reshape(height, width, 2)
        return np.asarray(cv2.cvtColor(src, getattr(cv2, f"COLOR_YUV2BGR_{layout}")))
    img = rows if channels == 1 else rows.reshape(height, width, channels)
    return _finish(img, layout, mode)


# --------------------------------------------------------------------------- dispatch, batches


def decode(msg: ImageFields, *, mode: Mode = "gray", mono16_shift: int = 8) -> Image:
    """Decode either kind of image message (:class:`CompressedImageFields` or
    :class:`RawImageFields`); see :func:`decode_compressed` and :func:`decode_raw`."""
    if isinstance(msg, CompressedImageFields):
        return decode_compressed(msg.format, msg.data, mode=mode, mono16_shift=mono16_shift)
    return decode_raw(
        msg.encoding, msg.width, msg.height, msg.step, msg.is_bigendian, msg.data,
        mode=mode, mono16_shift=mono16_shift,
    )  # fmt: skip


Decoded = Image | ImageDecodeError


def _decode_chunk(chunk: list[ImageFields], mode: Mode, shift: int) -> list[Decoded]:
    out: list[Decoded] = []
    for msg in chunk:
        try:
            out.append(decode(msg, mode=mode, mono16_shift=shift))
        except ImageDecodeError as err:
            out.append(err)
    return out


def _identity(item: Any) -> Any:
    return item


def _take(it: Iterator[T], n: int) -> list[T]:
    out = []
    for item in it:
        out.append(item)
        if len(out) == n:
            break
    return out


def decode_many(
    messages: Iterable[T],
    *,
    fields: Callable[[T], ImageFields] | None = None,
    batch_size: int = 32,
    n_threads: int | None = None,
    executor: Executor | None = None,
    mode: Mode = "gray",
    mono16_shift: int = 8,
) -> Iterator[list[tuple[T, Decoded]]]:
    """Decode a stream of image messages in batches, one batch ahead of the caller.

    While the caller works on batch ``k`` (tracking), batch ``k + 1`` is being decoded on the
    pool's threads (``cv2.imdecode``/``cvtColor`` release the GIL) and the messages of batch
    ``k + 2`` are read from ``messages`` (in the caller's thread, so a reader that is not
    thread-safe is fine). At most two batches are submitted and not yet yielded, so memory is
    bounded by about three batches of decoded images whatever the stream's length.

    Parameters
    ----------
    messages : iterable of T
        The messages, e.g. :class:`CompressedImageFields`, or the reader's own records.
    fields : callable, optional
        Maps an item to its :class:`CompressedImageFields` / :class:`RawImageFields`; default:
        the items are the fields.
    batch_size : int
        Messages per batch (> 0); each batch is split among the threads.
    n_threads : int, optional
        Decoding threads when no ``executor`` is given (default: ``os.cpu_count()``, at most 8);
        0 decodes in the caller's thread without a pool (no overlap).
    executor : concurrent.futures.Executor, optional
        A pool to use (not shut down here); overrides ``n_threads``.
    mode, mono16_shift
        As in :func:`decode_compressed`.

    Yields
    ------
    list of (item, image or ImageDecodeError)
        One batch, in input order; an undecodable message comes with its
        :class:`ImageDecodeError` instead of an array (it is not raised).
    """
    if batch_size <= 0:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    get = fields if fields is not None else cast(Callable[[T], ImageFields], _identity)
    it = iter(messages)
    if executor is None and n_threads == 0:
        while batch := _take(it, batch_size):
            decoded = _decode_chunk([get(m) for m in batch], mode, mono16_shift)
            yield list(zip(batch, decoded, strict=True))
        return
    threads = n_threads if n_threads is not None else min(8, os.cpu_count() or 1)
    own = None
    if executor is None:
        own = executor = ThreadPoolExecutor(max(1, threads), thread_name_prefix="vislog-decode")
    n_parts = max(1, threads)

    def submit(batch: list[T]) -> list[Future[list[Decoded]]]:
        msgs = [get(m) for m in batch]
        size = -(-len(msgs) // n_parts)
        return [
            executor.submit(_decode_chunk, msgs[i : i + size], mode, mono16_shift)
            for i in range(0, len(msgs), size)
        ]

    try:
        batch = _take(it, batch_size)
        pending = (batch, submit(batch)) if batch else None
        del batch
        while pending is not None:
            nxt = _take(it, batch_size)
            following = (nxt, submit(nxt)) if nxt else None
            del nxt
            items, futures = pending
            out = list(zip(items, [d for f in futures for d in f.result()], strict=True))
            del items, futures
            pending = None
            yield out
            # Drop batch k before reading batch k + 2: only k + 1 and k + 2 are then held here.
            del out
            pending = following
    finally:
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
