"""Frames and time stamps of a video file through OpenCV's FFmpeg backend.

Time stamps: the container's presentation time of each frame (``CAP_PROP_POS_MSEC`` after the
frame is read), as ``t_ns = round(ms * 1e6)``. When the container gives none (a frame whose
time is not after the previous frame's, e.g. all zeros), that frame and every later one use
``frame_index / fps`` instead (kept increasing), and :attr:`VideoReader.warnings` says so.

Truncation: the reader stops at the first frame that cannot be decoded. Fewer frames than the
container announced (``CAP_PROP_FRAME_COUNT``) marks the video as truncated
(:attr:`VideoReader.truncated`); the frames read so far are all delivered (the last of them may be only partly decoded when the
cut falls inside it: the front end's checks treat it like any other frame). A file cut before its
index (an MP4 whose ``moov`` atom is at the end) cannot be opened at all: that is an
:class:`~vislog.errors.InputError`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.errors import InputError

__all__ = ["VideoReader"]

#: Frame rate assumed when the container states none (only for time stamps), frames/s.
FALLBACK_FPS = 30.0


class VideoReader:
    """Sequential reader of a video's frames as 8-bit grayscale images.

    Parameters
    ----------
    path : str or PathLike
        Any container/codec OpenCV's FFmpeg backend decodes (mp4v, MJPG, H.264, ...).

    Attributes
    ----------
    name : str
        The path as given, for messages.
    width, height : int
        Frame size, px.
    fps : float
        Nominal frame rate (``FALLBACK_FPS`` when the container states none), frames/s.
    frame_count : int
        Frames the container announces (0 when unknown).
    frames_read : int
        Frames delivered so far.
    truncated : bool
        True after iteration when fewer frames than announced could be decoded.
    warnings : list of str
        One line per problem met (truncation, missing time stamps).

    Raises
    ------
    InputError
        Missing file, a directory, or a file OpenCV cannot open as a video.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        import cv2

        p = Path(path)
        self.path = p
        self.name = os.fspath(path)
        if not p.exists():
            raise InputError(f"{p}: no such video file; check the path")
        if p.is_dir():
            raise InputError(f"{p}: is a directory; give a video file (.mp4, .avi, .mkv, ...)")
        if not os.access(p, os.R_OK):
            raise InputError(f"{p}: cannot read the video file; check its permissions")
        cap = cv2.VideoCapture(str(p), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            raise InputError(
                f"{p}: OpenCV's FFmpeg backend cannot open it as a video (not a video, an "
                "unsupported codec, or a file cut before its index); check the file or "
                "re-encode it, e.g. ffmpeg -i IN -c:v mjpeg OUT.avi"
            )
        self._cap: Any = cap
        self.width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        self.fps_known = math.isfinite(fps) and fps > 0
        self.fps = fps if self.fps_known else FALLBACK_FPS
        count = float(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.frame_count = int(count) if math.isfinite(count) and count > 0 else 0
        self.frames_read = 0
        self.truncated = False
        self.warnings: list[str] = []

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8]]]:
        """Yield ``(frame_index, t_ns, gray)`` for every decodable frame, in order.

        ``gray`` is ``(height, width)`` uint8 and is **reused**: it is overwritten by the next
        frame, so copy it to keep it. Decoding reuses one BGR buffer as well.
        """
        import cv2

        cap = self._cap
        bgr: Any = None
        gray: Any = None
        prev_t = -1
        from_index = False
        period_ns = 1e9 / self.fps
        i = 0
        try:
            while True:
                ok, bgr = cap.read(bgr)
                if not ok or bgr is None:
                    break
                gray = bgr if bgr.ndim == 2 else cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY, dst=gray)
                t_ns = -1
                if not from_index:
                    ms = float(cap.get(cv2.CAP_PROP_POS_MSEC))
                    if math.isfinite(ms) and ms >= 0:
                        t_ns = round(ms * 1e6)
                    if t_ns <= prev_t:
                        from_index = True
                        self.warnings.append(
                            f"{self.path}: the container has no usable time stamps from frame "
                            f"{i} on; using frame index / {self.fps:g} fps"
                            + ("" if self.fps_known else " (no frame rate stated either)")
                        )
                if from_index:
                    t_ns = max(round(i * period_ns), prev_t + 1)
                prev_t = t_ns
                self.frames_read = i + 1
                yield i, t_ns, gray
                i += 1
        finally:
            cap.release()
        if self.frame_count and self.frames_read < self.frame_count:
            self.truncated = True
            self.warnings.append(
                f"{self.path}: truncated or damaged: decoded {self.frames_read} of the "
                f"{self.frame_count} frames the container announces; kept the frames read so far"
            )
