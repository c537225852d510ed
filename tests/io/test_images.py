"""Image message decoding (vislog.io.recording.images) against independent references.

References: images encoded and decoded by Pillow (an independent codec library), pixel layouts
built with numpy slicing from a known image, and Bayer mosaics built from the ROS definition of
the pattern names (first row's first two pixels).
"""

from __future__ import annotations

import base64
import io
import threading
import weakref
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest
from PIL import Image

from vislog.io.recording.images import (
    CompressedImageFields,
    ImageDecodeError,
    RawImageFields,
    decode,
    decode_compressed,
    decode_many,
    decode_raw,
    parse_compressed_format,
)

H, W = 48, 64


@pytest.fixture(scope="module")
def bgr() -> np.ndarray:
    """A smooth random BGR image (JPEG-friendly, all values used)."""
    rng = np.random.default_rng(11)
    img = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    return np.asarray(cv2.GaussianBlur(img, (0, 0), 1.5))


def _pil_bytes(arr: np.ndarray, fmt: str, **kw: object) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format=fmt, **kw)
    return buf.getvalue()


def _gray_ref(bgr: np.ndarray) -> np.ndarray:
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))


# --------------------------------------------------------------------------- compressed


@pytest.mark.parametrize(
    "fmt", ["jpeg", "JPEG", "jpg", "", "bgr8; jpeg compressed bgr8", "rgb8; jpeg compressed bgr8"]
)
def test_jpeg_matches_pillow(bgr: np.ndarray, fmt: str) -> None:
    data = _pil_bytes(bgr[:, :, ::-1], "JPEG", quality=90)  # Pillow takes RGB
    ref_rgb = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
    pil = Image.open(io.BytesIO(data))
    pil.draft("L", pil.size)  # libjpeg's own luma output
    ref_gray = np.asarray(pil.convert("L"))
    out = decode_compressed(fmt, data, mode="bgr")
    assert out.dtype == np.uint8
    assert out.shape == (H, W, 3)
    np.testing.assert_array_equal(out, ref_rgb[:, :, ::-1])
    np.testing.assert_array_equal(decode_compressed(fmt, data), ref_gray)


def test_gray_jpeg(bgr: np.ndarray) -> None:
    gray = _gray_ref(bgr)
    data = _pil_bytes(gray, "JPEG", quality=95)
    ref = np.asarray(Image.open(io.BytesIO(data)))
    np.testing.assert_array_equal(decode_compressed("mono8; jpeg compressed mono8", data), ref)
    out = decode_compressed("", data, mode="bgr")
    np.testing.assert_array_equal(out, np.repeat(ref[:, :, None], 3, axis=2))


@pytest.mark.parametrize("fmt", ["png", "bgr8; png compressed bgr8", "rgb8; png compressed bgr8"])
def test_colour_png_is_lossless(bgr: np.ndarray, fmt: str) -> None:
    data = _pil_bytes(bgr[:, :, ::-1], "PNG")
    np.testing.assert_array_equal(decode_compressed(fmt, data, mode="bgr"), bgr)
    np.testing.assert_array_equal(decode_compressed(fmt, data), _gray_ref(bgr))


def test_png_compressed_rgb8_swaps_channels(bgr: np.ndarray) -> None:
    # image_transport handed RGB bytes to an encoder that takes them for BGR: the file holds R
    # where B belongs; "compressed rgb8" says so, and decoding must give the true colours.
    ok, enc = cv2.imencode(".png", np.ascontiguousarray(bgr[:, :, ::-1]))
    assert ok
    out = decode_compressed("rgb8; png compressed rgb8", enc.tobytes(), mode="bgr")
    np.testing.assert_array_equal(out, bgr)
    np.testing.assert_array_equal(
        decode_compressed("rgb8; png compressed rgb8", enc), _gray_ref(bgr)
    )


def test_mono_png_and_alpha_and_16bit(bgr: np.ndarray) -> None:
    gray = _gray_ref(bgr)
    np.testing.assert_array_equal(
        decode_compressed("mono8; png compressed mono8", _pil_bytes(gray, "PNG")), gray
    )
    rgba = np.dstack([bgr[:, :, ::-1], np.arange(H * W, dtype=np.uint8).reshape(H, W)])
    data = _pil_bytes(rgba, "PNG")
    np.testing.assert_array_equal(decode_compressed("png", data, mode="bgr"), bgr)
    rng = np.random.default_rng(3)
    v16 = rng.integers(0, 65536, (H, W)).astype(np.uint16)
    ok, enc = cv2.imencode(".png", v16)
    assert ok
    np.testing.assert_array_equal(
        decode_compressed("mono16; png compressed mono16", enc), (v16 // 256).astype(np.uint8)
    )
    v12 = rng.integers(0, 4096, (H, W)).astype(np.uint16)
    ok, enc = cv2.imencode(".png", v12)
    out = decode_compressed("png", enc, mono16_shift=4)
    np.testing.assert_array_equal(out, (v12 // 16).astype(np.uint8))


def test_webp_lossless(bgr: np.ndarray) -> None:
    data = _pil_bytes(bgr[:, :, ::-1], "WEBP", lossless=True)
    np.testing.assert_array_equal(decode_compressed("webp", data, mode="bgr"), bgr)


def test_foxglove_base64_and_numpy_data(bgr: np.ndarray) -> None:
    data = _pil_bytes(bgr[:, :, ::-1], "PNG")
    as_text = base64.b64encode(data).decode("ascii")
    np.testing.assert_array_equal(decode_compressed("png", as_text, mode="bgr"), bgr)
    arr = np.frombuffer(data, np.uint8)
    np.testing.assert_array_equal(decode_compressed("png", arr, mode="bgr"), bgr)


def test_parse_format() -> None:
    f = parse_compressed_format("rgb8; jpeg compressed bgr8")
    assert (f.original, f.codec, f.pixfmt) == ("rgb8", "jpeg", "bgr8")
    assert parse_compressed_format("").codec == "jpeg"
    assert parse_compressed_format("png").pixfmt == ""


@pytest.mark.parametrize(
    ("fmt", "data", "match"),
    [
        ("jpeg", b"", "empty"),
        ("jpeg", b"\xff\xd8\xff\xe0" + bytes(200) + b"\xff\xd9", "corrupt jpeg"),
        ("png", b"\x89PNG\r\n\x1a\n" + bytes(100), "corrupt png"),
        ("jpeg", bytes(range(256)) * 4, "no jpeg signature"),
        ("", b"GIF89a" + bytes(64), "no jpeg signature"),
        ("jpeg", b"\xff\xd8\xff\xe0" + bytes(200), "no end-of-image"),
        ("16UC1; compressedDepth png", b"\x00" * 12 + b"\x89PNG", "depth"),
        ("h264", b"\x00\x00\x01", "unknown image codec"),
        ("png", "not base64!", "base64"),
    ],
)
def test_corrupt_compressed(fmt: str, data: bytes | str, match: str) -> None:
    with pytest.raises(ImageDecodeError, match=match) as info:
        decode_compressed(fmt, data)
    assert match in info.value.reason or match in str(info.value)


def test_truncated_jpeg_is_an_error(bgr: np.ndarray) -> None:
    data = _pil_bytes(bgr[:, :, ::-1], "JPEG", quality=90)
    with pytest.raises(ImageDecodeError, match="truncated"):
        decode_compressed("jpeg", data[: len(data) // 2])
    padded = data + bytes(7)  # zero padding after the end-of-image marker is accepted
    assert decode_compressed("jpeg", padded).shape == (H, W)


# --------------------------------------------------------------------------- raw


def _padded(rows: np.ndarray, pad: int) -> tuple[bytes, int]:
    """Row bytes ``(h, n)`` with ``pad`` junk bytes after each row -> (data, step)."""
    h, n = rows.shape
    out = np.full((h, n + pad), 0xAB, np.uint8)
    out[:, :n] = rows
    return out.tobytes(), n + pad


@pytest.mark.parametrize("pad", [0, 5])
@pytest.mark.parametrize(
    ("encoding", "layout"),
    [
        ("bgr8", "bgr"),
        ("8UC3", "bgr"),
        ("rgb8", "rgb"),
        ("bgra8", "bgra"),
        ("rgba8", "rgba"),
        ("mono8", "gray"),
        ("8UC1", "gray"),
    ],
)
def test_raw_8bit(bgr: np.ndarray, encoding: str, layout: str, pad: int) -> None:
    alpha = np.full((H, W, 1), 77, np.uint8)
    src = {
        "bgr": bgr,
        "rgb": bgr[:, :, ::-1],
        "bgra": np.concatenate([bgr, alpha], axis=2),
        "rgba": np.concatenate([bgr[:, :, ::-1], alpha], axis=2),
        "gray": _gray_ref(bgr),
    }[layout]
    data, step = _padded(np.ascontiguousarray(src).reshape(H, -1), pad)
    want_bgr = bgr if layout != "gray" else np.repeat(_gray_ref(bgr)[:, :, None], 3, axis=2)
    out = decode_raw(encoding, W, H, step, False, data, mode="bgr")
    np.testing.assert_array_equal(out, want_bgr)
    np.testing.assert_array_equal(decode_raw(encoding, W, H, step, False, data), _gray_ref(bgr))


@pytest.mark.parametrize("big", [False, True])
@pytest.mark.parametrize("encoding", ["mono16", "16UC1"])
def test_raw_mono16_endianness_and_padding(encoding: str, big: bool) -> None:
    rng = np.random.default_rng(5)
    v = rng.integers(0, 65536, (H, W)).astype(np.uint16)
    rows = v.astype(">u2" if big else "<u2").view(np.uint8).reshape(H, 2 * W)
    data, step = _padded(rows, 6)
    np.testing.assert_array_equal(
        decode_raw(encoding, W, H, step, big, data), (v >> 8).astype(np.uint8)
    )
    v12 = v >> 4  # 12-bit data in the low bits
    rows = v12.astype(">u2" if big else "<u2").view(np.uint8).reshape(H, 2 * W)
    data, step = _padded(rows, 6)
    out = decode_raw(encoding, W, H, step, big, data, mono16_shift=4)
    np.testing.assert_array_equal(out, (v12 >> 4).astype(np.uint8))
    out = decode_raw(encoding, W, H, step, big, data, mono16_shift=2)
    np.testing.assert_array_equal(out, np.minimum(v12 >> 2, 255).astype(np.uint8))


# ROS definition: the pattern name lists the first row's first two pixels, then the second row's.
ROS_BAYER = {
    "bayer_rggb8": ("RG", "GB"),
    "bayer_bggr8": ("BG", "GR"),
    "bayer_gbrg8": ("GB", "RG"),
    "bayer_grbg8": ("GR", "BG"),
}
CHANNEL = {"B": 0, "G": 1, "R": 2}


def _mosaic(bgr: np.ndarray, pattern: tuple[str, str]) -> np.ndarray:
    out = np.zeros(bgr.shape[:2], np.uint8)
    for dy in (0, 1):
        for dx in (0, 1):
            c = CHANNEL[pattern[dy][dx]]
            out[dy::2, dx::2] = bgr[dy::2, dx::2, c]
    return out


def _patches() -> tuple[np.ndarray, list[tuple[slice, slice, np.ndarray]]]:
    """A 64x96 BGR image of six flat, clearly different colours; the patches' interiors."""
    colours = [
        (30, 90, 220),
        (200, 40, 60),
        (50, 210, 90),
        (240, 240, 20),
        (10, 120, 10),
        (90, 20, 180),
    ]
    img = np.zeros((64, 96, 3), np.uint8)
    interiors = []
    for i, c in enumerate(colours):
        y, x = 32 * (i // 3), 32 * (i % 3)
        img[y : y + 32, x : x + 32] = c
        interiors.append((slice(y + 4, y + 28), slice(x + 4, x + 28), np.array(c, np.uint8)))
    return img, interiors


@pytest.mark.parametrize("encoding", sorted(ROS_BAYER))
@pytest.mark.parametrize("pad", [0, 3])
def test_bayer_ros_naming(encoding: str, pad: int) -> None:
    img, interiors = _patches()
    mosaic = _mosaic(img, ROS_BAYER[encoding])
    data, step = _padded(mosaic, pad)
    out = decode_raw(encoding, 96, 64, step, False, data, mode="bgr")
    gray = decode_raw(encoding, 96, 64, step, False, data)
    for ys, xs, colour in interiors:
        # Demosaicing a flat patch gives its colour exactly; the gray is its BT.601 luma.
        assert np.all(out[ys, xs] == colour), (encoding, colour, out[ys, xs][0, 0])
        b, g, r = (float(v) for v in colour)
        luma = 0.299 * r + 0.587 * g + 0.114 * b
        assert np.all(np.abs(gray[ys, xs].astype(float) - luma) <= 1.0)
    # OpenCV >= 4.x/5 also names the patterns from the first row (COLOR_BayerRGGB2BGR etc.):
    # where it has those names, they must give the same image.
    first_row_name = encoding[len("bayer_") : -1].upper()
    code = getattr(cv2, f"COLOR_Bayer{first_row_name}2BGR", None)
    if code is not None:
        np.testing.assert_array_equal(out, cv2.cvtColor(mosaic, code))


def _yuv422(bgr_colour: tuple[int, int, int], layout: str) -> tuple[bytes, int]:
    """A flat H x W image of one colour in packed 4:2:2, BT.601 video range (Y 16..235, as
    cameras deliver it; ITU-R BT.601 section 2.5.3)."""
    b, g, r = bgr_colour
    y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255
    u = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255
    v = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255
    Y, U, V = (round(t) for t in (y, u, v))
    quad = [U, Y, V, Y] if layout == "uyvy" else [Y, U, Y, V]
    return bytes(quad * (W // 2) * H), int(Y)


@pytest.mark.parametrize("encoding", ["uyvy", "yuv422", "yuyv", "yuv422_yuy2"])
def test_yuv422(encoding: str) -> None:
    layout = "uyvy" if encoding in ("uyvy", "yuv422") else "yuyv"
    colour = (60, 150, 200)
    data, luma = _yuv422(colour, layout)
    gray = decode_raw(encoding, W, H, 0, False, data)
    assert np.all(gray == luma)
    out = decode_raw(encoding, W, H, 2 * W, False, data, mode="bgr")
    # 8-bit Y/U/V quantisation and OpenCV's fixed-point coefficients: a few levels.
    assert np.all(np.abs(out.astype(int) - np.array(colour)) <= 3)


def test_raw_errors() -> None:
    with pytest.raises(ImageDecodeError, match="unknown image encoding"):
        decode_raw("yuv420", W, H, W, False, bytes(W * H))
    with pytest.raises(ImageDecodeError, match="expected step"):
        decode_raw("mono8", W, H, W, False, bytes(W * H - 1))
    with pytest.raises(ImageDecodeError, match="expected step"):
        decode_raw("mono8", W, H, W, False, bytes(W * H + 1))
    with pytest.raises(ImageDecodeError, match="step"):
        decode_raw("rgb8", W, H, W, False, bytes(3 * W * H))
    with pytest.raises(ImageDecodeError, match="not positive"):
        decode_raw("mono8", 0, H, W, False, b"")
    assert isinstance(ImageDecodeError("x"), ValueError)


def test_missing_last_row_padding_is_accepted(bgr: np.ndarray) -> None:
    gray = _gray_ref(bgr)
    data, step = _padded(gray, 4)
    out = decode_raw("mono8", W, H, step, False, data[:-4])
    np.testing.assert_array_equal(out, gray)


def test_outputs_own_their_memory(bgr: np.ndarray) -> None:
    gray = _gray_ref(bgr)
    buf = np.ascontiguousarray(gray).reshape(-1)
    out = decode_raw("mono8", W, H, W, False, buf)
    assert out.flags.writeable
    assert out.flags.c_contiguous
    assert not np.shares_memory(out, buf)


# --------------------------------------------------------------------------- batches


def _messages(bgr: np.ndarray, n: int) -> list[CompressedImageFields | RawImageFields]:
    rng = np.random.default_rng(8)
    msgs: list[CompressedImageFields | RawImageFields] = []
    for i in range(n):
        img = np.roll(bgr, i, axis=1) ^ rng.integers(0, 8, bgr.shape, dtype=np.uint8)
        if i % 4 == 3:
            msgs.append(RawImageFields("bgr8", W, H, 3 * W, img.tobytes()))
        elif i % 7 == 5:
            msgs.append(CompressedImageFields("jpeg", b"\xff\xd8\xff garbage"))
        else:
            _, enc = cv2.imencode(".jpg", img)
            msgs.append(CompressedImageFields("jpeg", enc.tobytes()))
    return msgs


@pytest.mark.parametrize(("n_threads", "batch_size"), [(0, 4), (1, 1), (2, 3), (2, 7), (3, 64)])
@pytest.mark.parametrize("mode", ["gray", "bgr"])
def test_decode_many_equals_sequential(
    bgr: np.ndarray, n_threads: int, batch_size: int, mode: str
) -> None:
    msgs = _messages(bgr, 23)
    got = [
        pair
        for batch in decode_many(msgs, batch_size=batch_size, n_threads=n_threads, mode=mode)  # type: ignore[arg-type]
        for pair in batch
    ]
    assert [m for m, _ in got] == msgs
    for msg, result in got:
        if isinstance(result, ImageDecodeError):
            with pytest.raises(ImageDecodeError) as info:
                decode(msg, mode=mode)  # type: ignore[arg-type]
            assert result.reason == info.value.reason
        else:
            np.testing.assert_array_equal(result, decode(msg, mode=mode))  # type: ignore[arg-type]
    assert sum(isinstance(r, ImageDecodeError) for _, r in got) == 2


def test_decode_many_with_executor_and_getter(bgr: np.ndarray) -> None:
    msgs = _messages(bgr, 9)
    items = [(1000 + i, m) for i, m in enumerate(msgs)]
    with ThreadPoolExecutor(2) as pool:
        got = [p for b in decode_many(items, fields=lambda it: it[1], executor=pool) for p in b]
        assert pool.submit(int, "5").result() == 5  # the caller's pool is left running
    assert [it for it, _ in got] == items


def test_decode_many_reads_at_most_two_batches_ahead(bgr: np.ndarray) -> None:
    msgs = _messages(bgr, 30)
    consumed = 0

    def stream():  # type: ignore[no-untyped-def]
        nonlocal consumed
        for m in msgs:
            consumed += 1
            yield m

    bs = 4
    main = threading.get_ident()
    seen: list[int] = []
    for k, batch in enumerate(decode_many(stream(), batch_size=bs, n_threads=2), start=1):
        assert threading.get_ident() == main
        # batch k is handed out; batch k + 1 is decoding: nothing beyond it has been read.
        assert consumed <= (k + 1) * bs
        seen.append(len(batch))
    assert sum(seen) == 30
    assert seen[:-1] == [bs] * (len(seen) - 1)


def test_decode_many_keeps_no_old_batch(bgr: np.ndarray) -> None:
    # Once batch k + 1 is handed out, nothing in decode_many refers to batch k's images any more.
    msgs = [m for m in _messages(bgr, 40) if isinstance(m, RawImageFields) or len(m.data) > 100]
    gen = decode_many(msgs, batch_size=5, n_threads=2)
    current = next(gen)
    for _ in range(3):
        refs = [weakref.ref(img) for _, img in current]
        current = next(gen)
        assert len(current) == 5
        assert all(r() is None for r in refs)
    gen.close()


def test_decode_many_empty_and_bad_batch_size() -> None:
    assert list(decode_many([], n_threads=2)) == []
    with pytest.raises(ValueError, match="batch_size"):
        list(decode_many([], batch_size=0))
