"""Annotated video as MCAP for Foxglove: JPEG frames plus the tracks drawn on them.

Channels (JSON encoding, ``jsonschema`` schemas with the field names of foxglove-sdk
``schemas/jsonschema``, MIT License, Copyright Foxglove Technologies Inc., as in
:mod:`vislog.io.logs.mcap.schemas`):

- ``/camera/image/compressed`` -- ``foxglove.CompressedImage``: ``timestamp``, ``frame_id``
  (``camera``), ``data`` (the frame as grayscale JPEG, base64) and ``format`` (``jpeg``).
- ``/camera/annotations`` -- ``foxglove.ImageAnnotations`` with the same ``timestamp`` (so the
  Image panel's "sync annotations" matches them): ``points`` holds one ``POINTS`` annotation
  (type 1) with the tracked features (green) and one ``LINE_LIST`` annotation (type 4) with
  each feature's image velocity as a segment from its pixel to ``pixel + velocity *
  flow_scale_s`` (yellow; the velocity is the displacement from the previous frame over the
  time step); ``texts`` holds the frame's status and track count.

The file is written as a stream (frames are not kept in memory) to a temporary file that
replaces the target at :meth:`AnnotationWriter.close` (atomic output).
"""

from __future__ import annotations

import base64
import os
from typing import Any

import numpy as np
import orjson
from numpy.typing import NDArray

from vislog.errors import InputError
from vislog.io.atomic import AtomicFile

__all__ = [
    "COMPRESSED_IMAGE_SCHEMA",
    "IMAGE_ANNOTATIONS_SCHEMA",
    "TOPIC_ANNOTATIONS",
    "TOPIC_IMAGE",
    "AnnotationWriter",
]

TOPIC_IMAGE = "/camera/image/compressed"
TOPIC_ANNOTATIONS = "/camera/annotations"
FRAME_CAMERA = "camera"

#: PointsAnnotation types (foxglove.PointsAnnotationType).
POINTS = 1
LINE_LIST = 4

_TIME: dict[str, Any] = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
_POINT2: dict[str, Any] = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
}
_COLOR: dict[str, Any] = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("r", "g", "b", "a")},
}
_KV: dict[str, Any] = {
    "type": "object",
    "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
}

COMPRESSED_IMAGE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.CompressedImage",
    "description": "A compressed image",
    "$comment": "Field names from foxglove-sdk schemas/jsonschema (MIT, Foxglove Technologies)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string", "description": "Image format: jpeg, png, webp or avif"},
    },
}

IMAGE_ANNOTATIONS_SCHEMA: dict[str, Any] = {
    "title": "foxglove.ImageAnnotations",
    "description": "Array of annotations for a 2D image (pixels, origin at the top-left corner)",
    "$comment": "Field names from foxglove-sdk schemas/jsonschema (MIT, Foxglove Technologies)",
    "type": "object",
    "properties": {
        "circles": {"type": "array", "items": {"type": "object"}},
        "points": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "type": {
                        "type": "integer",
                        "description": "0 UNKNOWN, 1 POINTS, 2 LINE_LOOP, 3 LINE_STRIP, 4 LINE_LIST",
                    },
                    "points": {"type": "array", "items": _POINT2},
                    "outline_color": _COLOR,
                    "outline_colors": {"type": "array", "items": _COLOR},
                    "fill_color": _COLOR,
                    "thickness": {"type": "number"},
                },
            },
        },
        "texts": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "position": _POINT2,
                    "text": {"type": "string"},
                    "font_size": {"type": "number"},
                    "text_color": _COLOR,
                    "background_color": _COLOR,
                },
            },
        },
        "metadata": {"type": "array", "items": _KV},
    },
}

_GREEN = {"r": 0.1, "g": 1.0, "b": 0.2, "a": 1.0}
_YELLOW = {"r": 1.0, "g": 0.85, "b": 0.1, "a": 1.0}
_RED = {"r": 1.0, "g": 0.2, "b": 0.2, "a": 1.0}
_WHITE = {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}
_SHADE = {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.6}


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


class AnnotationWriter:
    """Streams frames and their tracks into an MCAP file (module docstring for the layout).

    Parameters
    ----------
    path : str or PathLike
        Output ``.mcap``; written to a temporary file in the same folder, renamed on
        :meth:`close` (removed by :meth:`abort`).
    jpeg_quality : int
        JPEG quality (0-100).
    flow_scale_s : float
        Length of the drawn velocity segments: ``velocity (px/s) * flow_scale_s`` px.
    """

    def __init__(
        self, path: str | os.PathLike[str], *, jpeg_quality: int = 80, flow_scale_s: float = 0.2
    ) -> None:
        from mcap.writer import CompressionType, Writer

        from vislog.io.logs.mcap import LIBRARY

        self._out = AtomicFile(path)
        self._fh = self._out.open()
        # Frames are JPEG already: chunk compression would only cost time.
        self._writer = Writer(self._fh, compression=CompressionType.NONE)
        self._writer.start(profile="", library=LIBRARY)
        sid_img = self._writer.register_schema(
            "foxglove.CompressedImage",
            "jsonschema",
            orjson.dumps(COMPRESSED_IMAGE_SCHEMA, option=orjson.OPT_SORT_KEYS),
        )
        sid_ann = self._writer.register_schema(
            "foxglove.ImageAnnotations",
            "jsonschema",
            orjson.dumps(IMAGE_ANNOTATIONS_SCHEMA, option=orjson.OPT_SORT_KEYS),
        )
        self._ch_img = self._writer.register_channel(TOPIC_IMAGE, "json", sid_img)
        self._ch_ann = self._writer.register_channel(TOPIC_ANNOTATIONS, "json", sid_ann)
        self._quality = int(jpeg_quality)
        self._flow_scale = float(flow_scale_s)
        self._prev: dict[int, tuple[float, float]] = {}
        self._prev_t: int | None = None
        self._seq = 0
        self.frames = 0

    def add(
        self,
        t_ns: int,
        gray: NDArray[np.uint8],
        feature_id: NDArray[np.int64],
        uv_px: NDArray[np.float64],
        status: str,
    ) -> None:
        """Append one frame: its image and the tracked features ``(n,)``, ``(n, 2)`` px."""
        import cv2

        ok, jpg = cv2.imencode(".jpg", gray, [cv2.IMWRITE_JPEG_QUALITY, self._quality])
        if not ok:
            raise InputError("OpenCV could not encode a frame as JPEG")
        stamp = _stamp(int(t_ns))
        img = {
            "timestamp": stamp,
            "frame_id": FRAME_CAMERA,
            "data": base64.b64encode(jpg.tobytes()).decode("ascii"),
            "format": "jpeg",
        }
        ids = [int(i) for i in feature_id]
        pts = [(float(u), float(v)) for u, v in np.asarray(uv_px, dtype=np.float64)]
        dt = None if self._prev_t is None else (int(t_ns) - self._prev_t) * 1e-9
        segs: list[dict[str, float]] = []
        if dt is not None and dt > 0:
            k = self._flow_scale / dt
            for fid, (u, v) in zip(ids, pts, strict=True):
                prev = self._prev.get(fid)
                if prev is None:
                    continue
                segs.append({"x": u, "y": v})
                segs.append({"x": u + (u - prev[0]) * k, "y": v + (v - prev[1]) * k})
        ann = {
            "circles": [],
            "points": [
                {
                    "timestamp": stamp,
                    "type": POINTS,
                    "points": [{"x": u, "y": v} for u, v in pts],
                    "outline_color": _GREEN,
                    "outline_colors": [],
                    "fill_color": _GREEN,
                    "thickness": 4.0,
                },
                {
                    "timestamp": stamp,
                    "type": LINE_LIST,
                    "points": segs,
                    "outline_color": _YELLOW,
                    "outline_colors": [],
                    "fill_color": _YELLOW,
                    "thickness": 1.5,
                },
            ],
            "texts": [
                {
                    "timestamp": stamp,
                    "position": {"x": 8.0, "y": 20.0},
                    "text": f"{status}: {len(ids)} tracks",
                    "font_size": 14.0,
                    "text_color": _WHITE if status == "ok" else _RED,
                    "background_color": _SHADE,
                }
            ],
            "metadata": [],
        }
        t = int(t_ns)
        try:
            self._writer.add_message(self._ch_img, t, orjson.dumps(img), t, self._seq)
            self._writer.add_message(self._ch_ann, t, orjson.dumps(ann), t, self._seq)
        except OSError as err:  # a full disk: the caller aborts
            from vislog.io.atomic import output_error

            raise output_error(self._out.target, err) from None
        self._seq += 1
        self.frames += 1
        self._prev = dict(zip(ids, pts, strict=True))
        self._prev_t = t

    def close(self) -> None:
        """Finish the file and move it into place (on an error: remove it, raise
        :class:`vislog.errors.OutputError` for a failed write)."""
        from vislog.io.atomic import output_error

        try:
            self._writer.finish()
            self._out.commit()
        except OSError as err:
            self.abort()
            raise output_error(self._out.target, err) from None
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Drop the partial file."""
        self._out.abort()
