"""Video reader: frame order and time stamps, buffer reuse, truncation, bad files."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from vislog.errors import InputError
from vislog.video.reader import VideoReader


def _coded_video(path: Path, n: int, fps: float, fourcc: str) -> None:
    """Frame ``i`` is a flat grey of ``40 + 4 i`` with a white square (codec-friendly)."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), fps, (160, 120), False)
    assert w.isOpened()
    for i in range(n):
        img = np.full((120, 160), 40 + 4 * i, np.uint8)
        img[40:80, 60:100] = 250
        w.write(img)
    w.release()


@pytest.mark.parametrize(("suffix", "fourcc", "fps"), [(".avi", "MJPG", 25.0), (".mp4", "mp4v", 30.0),
                                                       (".mkv", "mp4v", 20.0)])  # fmt: skip
def test_frames_in_order_with_container_times(
    tmp_path: Path, suffix: str, fourcc: str, fps: float
) -> None:
    path = tmp_path / f"v{suffix}"
    _coded_video(path, 30, fps, fourcc)
    rd = VideoReader(path)
    assert (rd.width, rd.height) == (160, 120)
    assert rd.fps == pytest.approx(fps)
    seen = []
    buffers = set()
    for i, t_ns, gray in rd.frames():
        assert gray.shape == (120, 160) and gray.dtype == np.uint8
        level = float(np.median(gray[:30]))
        seen.append((i, t_ns, level))
        buffers.add(id(gray))
    assert [s[0] for s in seen] == list(range(30))
    # Container times: i / fps (Matroska stores milliseconds).
    np.testing.assert_allclose([s[1] for s in seen], np.arange(30) / fps * 1e9, atol=1.01e6)
    np.testing.assert_allclose([s[2] for s in seen], 40 + 4 * np.arange(30), atol=3)
    assert len(buffers) == 1  # the gray buffer is reused
    assert not rd.truncated and rd.warnings == []
    assert rd.frames_read == 30


def test_truncated_video_gives_the_frames_read_so_far(tmp_path: Path) -> None:
    path = tmp_path / "v.avi"
    _coded_video(path, 40, 25.0, "MJPG")
    data = path.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    rd = VideoReader(cut)
    levels = [float(np.median(g[:30])) for _, _, g in rd.frames()]
    assert 10 <= len(levels) < 40
    # The frames that were read are the first ones, in order (the last one may be only
    # partly decoded: its data was cut).
    np.testing.assert_allclose(levels[:-1], 40 + 4 * np.arange(len(levels) - 1), atol=3)
    assert rd.truncated
    assert len(rd.warnings) == 1 and "truncated" in rd.warnings[0] and "of the 40" in rd.warnings[0]


def test_mp4_cut_before_its_index_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    _coded_video(path, 20, 30.0, "mp4v")
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(path.read_bytes()[:-2000])
    with pytest.raises(InputError, match="cannot open it as a video"):
        VideoReader(cut)


def test_bad_paths(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such video file"):
        VideoReader(tmp_path / "missing.mp4")
    with pytest.raises(InputError, match="is a directory"):
        VideoReader(tmp_path)
    text = tmp_path / "notes.mp4"
    text.write_text("not a video\n" * 100)
    with pytest.raises(InputError, match="cannot open it as a video"):
        VideoReader(text)
