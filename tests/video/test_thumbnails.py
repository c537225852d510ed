"""Thumbnails of camera frames (:mod:`vislog.video.thumbnails`): scaled, features drawn at the
scaled pixel, frames taken out of a source by index."""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np

from vislog.video.thumbnails import read_frames, thumbnail_jpeg


def test_a_wide_frame_is_halved_and_its_features_drawn_where_they_are() -> None:
    gray = np.full((480, 640), 90, dtype=np.uint8)
    uv = np.array([[400.0, 300.0], [np.nan, 5.0], [700.0, 10.0], [100.0, 60.0]])
    th = thumbnail_jpeg(gray, uv, np.array([3, 4, 5, 6]), max_width=320)
    assert (th.width, th.height, th.scale) == (320, 240, 0.5)
    assert th.n_drawn == 2  # NaN and out-of-frame pixels are skipped
    img = cv2.imdecode(np.frombuffer(th.jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (240, 320, 3)
    green = img[..., 1].astype(int) - img[..., [0, 2]].max(axis=2).astype(int)
    for u, v in ((200, 150), (50, 30)):  # the full-frame pixels, halved
        assert green[v - 6 : v + 7, u - 6 : u + 7].max() > 60
    assert green[140:160, 90:110].max() < 20  # nothing where no feature is


def test_a_small_frame_keeps_its_size() -> None:
    th = thumbnail_jpeg(np.zeros((60, 80), dtype=np.uint8), None, None)
    assert (th.width, th.height, th.scale, th.n_drawn) == (80, 60, 1.0, 0)


class _Source:
    """Frames 0..9, frame k uniformly 20 k; frame 4 undecodable; records how far it was read."""

    def __init__(self) -> None:
        self.read = -1

    def frames(self) -> Iterator[tuple[int, int, np.ndarray | None]]:
        buf = np.zeros((4, 4), dtype=np.uint8)
        for k in range(10):
            self.read = k
            buf[:] = 20 * k  # one buffer reused, as a video reader does
            yield k, k * 1000, None if k == 4 else buf


def test_read_frames_takes_the_wanted_frames_and_stops_after_the_last() -> None:
    src = _Source()
    got = read_frames(src, [2, 4, 6, 42])
    assert src.read == 9  # 42 is past the end: read to the end
    assert set(got) == {2, 4, 6} and got[4] is None
    assert int(got[2][0, 0]) == 40 and int(got[6][0, 0]) == 120  # copies, not the buffer
    src = _Source()
    read_frames(src, [1, 3])
    assert src.read == 3
