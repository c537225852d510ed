"""The decoded frame stream of a recording holds a bounded number of frames, whatever its length.

(The reader alone is checked in ``test_recording.py``; here the images are real JPEGs, read and
decoded ahead of the caller by :class:`~vislog.video.recording_frames.RecordingFrames`'s reader
thread and decoding threads.)
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import cv2
import numpy as np
from _bag_fixtures import Msg, write_rosbag2

from vislog.io.recording import open_recording
from vislog.video.recording_frames import RecordingFrames

H, W = 120, 160
T0 = 1_700_000_000_000_000_000


def _bag(path: Path, n: int) -> Path:
    rng = np.random.default_rng(4)
    jpegs = []
    for _ in range(n):  # distinct noisy images: ~15 kB a JPEG, that zstd cannot shrink
        img = rng.integers(0, 256, (H, W), dtype=np.uint8)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        assert ok
        jpegs.append(buf.tobytes())
    stamps = [T0 + k * 33_333_333 for k in range(n)]
    fields = [
        {"stamp_ns": t, "frame_id": "cam", "format": "jpeg", "data": d}
        for t, d in zip(stamps, jpegs, strict=True)
    ]
    msgs = [
        Msg("/cam/image_raw/compressed", "compressed", t, f)
        for t, f in zip(stamps, fields, strict=True)
    ]
    return write_rosbag2(path, msgs)


def _peak(path: Path) -> tuple[int, int]:
    """Frames decoded and the tracemalloc peak (bytes) of streaming them."""
    tracemalloc.start()
    try:
        n = 0
        with open_recording(path) as rec:
            for _i, _t, gray in RecordingFrames(rec, ahead=8, threads=3).frames():
                assert gray is not None and gray.shape == (H, W)
                n += 1
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return n, peak


def test_decoded_stream_memory_is_flat_in_the_bag_length(tmp_path: Path) -> None:
    # rosbag2, MCAP storage with zstd chunks (1 MiB each) written by rosbags.
    short = _bag(tmp_path / "short", 100)
    long = _bag(tmp_path / "long", 1000)
    _peak(short)  # the readers' lazy imports and first allocations, not measured
    n_short, peak_short = _peak(short)
    n_long, peak_long = _peak(long)
    assert (n_short, n_long) == (100, 1000)
    # The 900 extra frames weigh 17 MB decoded and about as much encoded: holding even a
    # tenth of them would show.
    extra = 900 * H * W
    assert peak_long - peak_short < extra / 10
    # Absolute: well under the long stream's pixels (19 MB) or its messages (15 MB); what is
    # held is about one MCAP chunk (1 MiB, read, decompressed and split into messages) and
    # three batches of 8 images.
    assert peak_long < 1000 * H * W / 2
