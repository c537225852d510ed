"""The image topic of a flight recording as a :class:`~vislog.video.pipeline.FrameSource`.

:class:`RecordingFrames` streams the chosen image topic of a :class:`~vislog.io.recording.Recording`
in ``header.stamp`` order (``frame`` = the message's 0-based index on its topic in stamp order,
``t_ns`` = its acquisition stamp; the recorder's receive time is never used), decoded on a pool
of threads ahead of the tracker (:func:`vislog.io.recording.frame_stream.decode_ahead`:
``cv2.imdecode`` releases the GIL, so decoding the next frames overlaps tracking frame ``k``),
in order. Memory stays bounded by a few batches of ``ahead`` decoded frames, whatever the
recording's length.

An image that cannot be decoded is delivered as ``None``: the tracker keeps its frame with the
status ``image_decode_failed``, and :attr:`RecordingFrames.warnings` counts such frames and
gives the first reasons.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from vislog.io.recording import ImageMessage, Recording
from vislog.io.recording.frame_stream import decode_ahead, frame_threads
from vislog.io.recording.images import (
    CompressedImageFields,
    ImageDecodeError,
    ImageFields,
    RawImageFields,
)

__all__ = ["RecordingFrames", "image_fields"]

#: Decode failures named one by one in the warnings; the rest are counted.
_NAMED_FAILURES = 3


def image_fields(msg: ImageMessage) -> ImageFields:
    """The decoder's view of an image message (compressed or raw)."""
    if msg.kind == "compressed":
        return CompressedImageFields(format=msg.format, data=msg.data)
    return RawImageFields(
        encoding=msg.encoding, width=msg.width, height=msg.height, step=msg.step,
        data=msg.data, is_bigendian=msg.is_bigendian,
    )  # fmt: skip


class RecordingFrames:
    """8-bit gray frames of a recording's image topic (module docstring).

    Parameters
    ----------
    recording : Recording
        Opened with the image topic chosen (``recording.image_topic`` raises when it is
        ambiguous).
    threads : int, optional
        Threads of the frame pipeline in all, the tracker's (caller's) included
        (:func:`~vislog.io.recording.frame_stream.frame_threads`): 1 reads, decodes and tracks
        in the caller's thread; ``N > 1`` decodes on ``N - 1`` threads (one, the default on two
        cores). Default: ``$VISLOG_FRAME_THREADS``, else the
        cores (at most 8). Every count gives the same frames.
    ahead : int
        Frames per decoded batch (one batch is decoded while the tracker works on the last).

    Attributes
    ----------
    name, width, height, fps, frame_count, truncated, warnings
        As :class:`~vislog.video.pipeline.FrameSource` (``width``/``height`` are 0: the size
        is checked against the calibration on the first decoded frame).
    threads : int
        The frame pipeline's thread count in use.
    decode_failures : int
        Frames whose image could not be decoded (after iteration).
    """

    def __init__(
        self, recording: Recording, *, threads: int | None = None, ahead: int = 32
    ) -> None:
        self.recording = recording
        self.topic = recording.image_topic
        self.name = f"{recording.path} ({self.topic})"
        self.width = 0
        self.height = 0
        self.fps = float(recording.rate_hz(self.topic) or 0.0)
        self.frame_count = int(recording.count_images())
        self.warnings: list[str] = []
        self.decode_failures = 0
        self.threads = frame_threads(threads)
        self._ahead = ahead

    @property
    def truncated(self) -> bool:
        """Whether the recording ended early (damaged or cut file)."""
        return self.recording.truncated

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8] | None]]:
        """``(frame, t_ns, gray or None)`` in stamp order."""
        reasons: list[str] = []
        try:
            for msg, img in decode_ahead(
                self.recording.iter_images(), fields=image_fields, threads=self.threads,
                ahead=self._ahead,
            ):  # fmt: skip
                if isinstance(img, ImageDecodeError):
                    self.decode_failures += 1
                    if len(reasons) < _NAMED_FAILURES:
                        reasons.append(f"frame {msg.frame} ({img.reason})")
                    yield msg.frame, msg.t_ns, None
                else:
                    yield msg.frame, msg.t_ns, img
        finally:
            if self.decode_failures:
                more = self.decode_failures - len(reasons)
                self.warnings.append(
                    f"{self.name}: {self.decode_failures} image(s) could not be decoded: "
                    + "; ".join(reasons)
                    + (f"; and {more} more" if more > 0 else "")
                    + "; their rows have the status image_decode_failed"
                )
