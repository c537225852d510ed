"""The image topic of a flight recording as a :class:`~vislog.video.pipeline.FrameSource`.

:class:`RecordingFrames` streams the chosen image topic of a :class:`~vislog.io.recording.Recording`
in ``header.stamp`` order (``frame`` = the message's 0-based index on its topic in stamp order,
``t_ns`` = its acquisition stamp; the recorder's receive time is never used) and decodes it on a
thread pool one batch ahead of the tracker (:func:`vislog.io.recording.images.decode_many`:
``cv2.imdecode`` releases the GIL, so decoding batch ``k + 1`` overlaps tracking batch ``k``).
Memory stays bounded by a few batches of images, whatever the recording's length.

An image that cannot be decoded is delivered as ``None``: the tracker keeps its frame with the
status ``image_decode_failed``, and :attr:`RecordingFrames.warnings` counts such frames and
gives the first reasons.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from vislog.io.recording import ImageMessage, Recording
from vislog.io.recording.images import (
    CompressedImageFields,
    ImageDecodeError,
    ImageFields,
    RawImageFields,
    decode_many,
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


def _default_threads() -> int:
    return max(1, min(8, (os.cpu_count() or 1) - 1))


class RecordingFrames:
    """8-bit gray frames of a recording's image topic (module docstring).

    Parameters
    ----------
    recording : Recording
        Opened with the image topic chosen (``recording.image_topic`` raises when it is
        ambiguous).
    n_threads : int, optional
        Decoding threads (default: one per core but the one the tracker's thread keeps busy, at
        least 1 and at most 8; 0: decode in the caller's thread). On two cores one decoding
        thread (about 0.8 ms a 640x480 JPEG) keeps ahead of the tracker (about 2.7 ms a frame) and competes
        less with OpenCV's own threads than two: 10 % faster end to end
        (``benchmarks/bench_recording.py``, ``docs/performance.md``).
    batch_size : int
        Messages per decoded batch.

    Attributes
    ----------
    name, width, height, fps, frame_count, truncated, warnings
        As :class:`~vislog.video.pipeline.FrameSource` (``width``/``height`` are 0: the size
        is checked against the calibration on the first decoded frame).
    decode_failures : int
        Frames whose image could not be decoded (after iteration).
    """

    def __init__(
        self, recording: Recording, *, n_threads: int | None = None, batch_size: int = 32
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
        self._n_threads = n_threads if n_threads is not None else _default_threads()
        self._batch_size = batch_size

    @property
    def truncated(self) -> bool:
        """Whether the recording ended early (damaged or cut file)."""
        return self.recording.truncated

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8] | None]]:
        """``(frame, t_ns, gray or None)`` in stamp order."""
        reasons: list[str] = []
        try:
            for batch in decode_many(
                self.recording.iter_images(), fields=image_fields, batch_size=self._batch_size,
                n_threads=self._n_threads,
            ):  # fmt: skip
                for msg, img in batch:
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
