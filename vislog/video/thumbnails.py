"""Small JPEG thumbnails of chosen camera frames, with what was detected drawn over them.

The report page (``vislog report --source``) shows the frames with the largest error and the
failed ones. :func:`read_frames` takes those frames out of any
:class:`~vislog.video.pipeline.FrameSource` (a video, an image sequence, a recording's image
topic) by their ``frame`` index, in one pass that stops after the last one wanted.
:func:`thumbnail_jpeg` scales a frame down to at most ``max_width`` px and draws the detected
features on it: a circle at each pixel and the feature's id (the reference feature's id, or the
ChArUco corner's id of a board reference) beside it. The pixels are full-frame (distorted, as
measured); they are scaled with the image.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["DEFAULT_QUALITY", "DEFAULT_WIDTH_PX", "Thumbnail", "read_frames", "thumbnail_jpeg"]

#: Largest thumbnail width, px (a 640x480 frame becomes 320x240).
DEFAULT_WIDTH_PX = 320
#: JPEG quality of the thumbnails (OpenCV's scale, 0..100).
DEFAULT_QUALITY = 75

#: Drawing colours, BGR: features green, ids yellow.
_FEATURE = (0, 220, 0)
_ID = (0, 230, 255)


@dataclass(frozen=True, slots=True)
class Thumbnail:
    """One frame's thumbnail: ``jpeg`` (bytes of a JPEG file), its size (px), the scale from
    frame pixels to thumbnail pixels and how many features were drawn."""

    frame: int
    jpeg: bytes
    width: int
    height: int
    scale: float
    n_drawn: int


def read_frames(source: Any, wanted: Iterable[int]) -> dict[int, NDArray[np.uint8] | None]:
    """The frames of ``source`` whose index is in ``wanted``: ``{frame: gray (H, W) uint8}``.

    ``source`` is a :class:`~vislog.video.pipeline.FrameSource`; a frame whose image could not
    be decoded maps to None, a frame the source does not have is absent. Iteration stops after
    the largest wanted index.
    """
    want = {int(f) for f in wanted}
    out: dict[int, NDArray[np.uint8] | None] = {}
    if not want:
        return out
    last = max(want)
    frames = source.frames()
    try:
        for frame, _t_ns, gray in frames:
            if frame in want:
                out[int(frame)] = None if gray is None else np.array(gray, dtype=np.uint8)
            if frame >= last or len(out) == len(want):
                break
    finally:  # a video's capture, a recording's decoding threads: released now
        close = getattr(frames, "close", None)
        if close is not None:
            close()
    return out


def thumbnail_jpeg(
    gray: NDArray[np.uint8],
    uv_px: NDArray[np.float64] | None = None,
    ids: NDArray[np.int64] | None = None,
    *,
    frame: int = -1,
    max_width: int = DEFAULT_WIDTH_PX,
    quality: int = DEFAULT_QUALITY,
) -> Thumbnail:
    """A JPEG thumbnail of ``gray`` with the features ``uv_px`` drawn and numbered by ``ids``.

    Parameters
    ----------
    gray : (H, W) uint8
        The frame (8-bit gray, as the trackers read it).
    uv_px : (N, 2) float, optional
        Detected pixels (column, row) in the full frame; non-finite rows are skipped.
    ids : (N,) int, optional
        Their feature ids, written beside each circle.
    max_width : int
        Largest width of the thumbnail, px (smaller frames keep their size).
    quality : int
        JPEG quality, 0..100.
    """
    import cv2

    h, w = gray.shape[:2]
    scale = min(1.0, max_width / float(w)) if w else 1.0
    tw, th = max(1, round(w * scale)), max(1, round(h * scale))
    small = cv2.resize(gray, (tw, th), interpolation=cv2.INTER_AREA) if scale < 1.0 else gray
    img = cv2.cvtColor(np.ascontiguousarray(small, dtype=np.uint8), cv2.COLOR_GRAY2BGR)
    n_drawn = 0
    if uv_px is not None and len(uv_px):
        uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2) * scale
        fid = None if ids is None else np.asarray(ids, dtype=np.int64).ravel()
        for k, (u, v) in enumerate(uv):
            if not (np.isfinite(u) and np.isfinite(v)) or not (0 <= u < tw and 0 <= v < th):
                continue
            c = (round(u), round(v))
            cv2.circle(img, c, 4, _FEATURE, 2, lineType=cv2.LINE_AA)
            if fid is not None:
                cv2.putText(img, str(int(fid[k])), (c[0] + 5, c[1] - 4),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.3, _ID, 1, cv2.LINE_AA)  # fmt: skip
            n_drawn += 1
    ok, buf = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)])
    if not ok:  # pragma: no cover - OpenCV encodes any 8-bit BGR image
        raise ValueError("JPEG encoding failed")
    return Thumbnail(frame=int(frame), jpeg=buf.tobytes(), width=tw, height=th, scale=scale,
                     n_drawn=n_drawn)  # fmt: skip
