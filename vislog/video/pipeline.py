"""Video -> track log: the reader, the front end and (optionally) the annotation writer.

:func:`track_video` decodes every frame once, tracks the reference features in it
(:class:`~vislog.video.frontend.PadTracker`) and returns a :class:`~vislog.data.TrackLog` with
one row per (frame, tracked feature) plus the frame's 0-based index and time stamp
(:mod:`vislog.video.reader`). A frame in which the pad was not found (out of view, or fewer
than ``min_features`` verified tracks) is one placeholder row with ``feature_id = -1``
(:data:`~vislog.video.frontend.NO_FEATURE_ID`) and NaN pixels: it keeps the frame in the log,
and the estimators give it a ``too_few_points`` status row.

Image velocities (px/s) are the time derivatives of the tracks, from the frame time stamps
(:func:`vislog.estimation.flow.velocities_from_tracks`: the second-order central difference,
one-sided at the ends of a track).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog
from vislog.errors import ConfigError, InputError
from vislog.geometry.camera import CameraModel
from vislog.video.frontend import (
    NO_FEATURE_ID,
    STATUS_DECODE_FAILED,
    STATUS_NAMES,
    STATUS_OK,
    FrontEndConfig,
    PadTracker,
    detect_reference_features,
)
from vislog.video.reader import VideoReader

if TYPE_CHECKING:
    from vislog.video.board_frontend import BoardTracker
    from vislog.video.charuco_frontend import CharucoTracker
    from vislog.video.chessboard_frontend import ChessboardTracker
    from vislog.video.circlegrid_frontend import CircleGridTracker

__all__ = [
    "FrameSource",
    "VideoTrackResult",
    "load_reference_image",
    "reference_features",
    "track_frames",
    "track_video",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoTrackResult:
    """Tracks of a video and what is known about each frame.

    Attributes
    ----------
    tracks : TrackLog
        Pixels and image velocities by reference id (placeholder rows for lost frames).
    reference : Reference
        The input reference with ``feature_ids``/``uv_px`` set to the tracked features.
    features_detected : bool
        True when the features were detected in the reference image (its YAML listed none).
    frame, t_ns : (F,) int64
        Every decoded frame's index and time stamp.
    status : (F,) str
        ``ok``, ``too_few_features`` or ``image_decode_failed``.
    n_tracks : (F,) int64
        Verified tracks per frame.
    detected : (F,) bool
        Frames in which descriptor (re-)detection ran.
    truncated : bool
        The video ended before the frames its container announced.
    warnings : list of str
    fps : float
        Nominal frame rate of the video.
    """

    tracks: TrackLog
    reference: Reference
    features_detected: bool
    frame: NDArray[np.int64]
    t_ns: NDArray[np.int64]
    status: NDArray[np.str_]
    n_tracks: NDArray[np.int64]
    detected: NDArray[np.bool_]
    truncated: bool
    warnings: list[str] = field(default_factory=list)
    fps: float = 0.0


def load_reference_image(reference: Reference, where: str) -> NDArray[np.uint8]:
    """The reference image of ``reference`` (``image:`` of its YAML) as 8-bit grayscale.

    Raises
    ------
    ConfigError
        No ``image:`` key, a missing file, or a file OpenCV cannot decode.
    """
    import cv2

    if reference.image_path is None:
        raise ConfigError(
            f"reference {where}: no image key; video input needs the reference image of the "
            "pad: add e.g. image: pad_reference.png (relative to the YAML)"
        )
    p = Path(reference.image_path)
    if not p.is_file():
        raise ConfigError(
            f"reference {where}: image {p} does not exist; check the image key "
            "(paths are relative to the YAML file)"
        )
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ConfigError(
            f"reference {where}: image {p} is not an image OpenCV can read (PNG, JPEG, ...)"
        )
    return np.asarray(img, dtype=np.uint8)


def reference_features(
    reference: Reference, image: NDArray[np.uint8], config: FrontEndConfig
) -> tuple[Reference, bool]:
    """The reference with the features to track, and whether they were detected.

    The YAML's ``features`` when it lists any (those inside the image), else corners detected
    in the reference image (:func:`~vislog.video.frontend.detect_reference_features`).
    """
    h, w = image.shape[:2]
    if reference.feature_ids.size:
        uv = reference.uv_px
        inside = (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        ids, uv = reference.feature_ids[inside], uv[inside]
        detected = False
    else:
        ids, uv = detect_reference_features(image, config)
        detected = True
    if ids.size < 4:
        raise ConfigError(
            f"the reference image has {ids.size} usable features (4 needed); use an image "
            "of the pad with texture or corners, or list the features in the YAML"
        )
    return dataclasses.replace(reference, feature_ids=ids, uv_px=uv), detected


class FrameSource(Protocol):
    """A sequence of camera frames: a video file (:class:`~vislog.video.reader.VideoReader`) or
    the image messages of a recording.

    Attributes
    ----------
    name : str
        The input's name in messages.
    width, height : int
        Frame size, px (0 when known only after the first frame).
    fps : float
        Nominal frame rate, frames/s (0 when unknown).
    frame_count : int
        Frames announced (0 when unknown).
    truncated : bool
        True after iteration when the input ended before its announced frames.
    warnings : list of str
        One line per problem met.
    """

    name: str
    width: int
    height: int
    fps: float
    frame_count: int
    warnings: list[str]

    @property
    def truncated(self) -> bool:
        """True after iteration when the input ended before its announced frames."""
        ...

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8] | None]]:
        """``(frame index, t_ns, gray)`` in time order; ``gray`` is None for an image that
        could not be decoded (the frame keeps its row with status ``image_decode_failed``)."""
        ...


def _check_size(source: FrameSource, width: int, height: int, camera: CameraModel) -> None:
    if camera.width and camera.height and (width, height) != (camera.width, camera.height):
        raise InputError(
            f"{source.name}: frames are {width}x{height} px but the calibration is for "
            f"{camera.width}x{camera.height}; give the calibration of this camera"
        )


class _FrameLog:
    """Per-frame results of a :class:`TrackingRun`: the per-frame arrays of the whole run, and
    the observations of the frames not yet handed out as a batch of tracks."""

    def __init__(self) -> None:
        self.frames: list[int] = []
        self.times: list[int] = []
        self.codes: list[int] = []
        self.dets: list[bool] = []
        self.counts: list[int] = []
        # Pending frames' (frame, t_ns, ids, uv); ``prev`` is the last frame handed out, kept as
        # the backward neighbour of the next batch's first frame.
        self.pending: list[tuple[int, int, NDArray[np.int64], NDArray[np.float64]]] = []
        self.prev: tuple[int, int, NDArray[np.int64], NDArray[np.float64]] | None = None
        # Each pending frame's pixel sigmas (None from a front end without them).
        self.sigmas: list[NDArray[np.float64] | None] = []

    def add(
        self,
        i: int,
        t_ns: int,
        code: int,
        detected: bool,
        ids: NDArray[np.int64] | None,
        uv: NDArray[np.float64] | None,
        sigma: NDArray[np.float64] | None = None,
    ) -> None:
        """One frame; a frame that is not ``ok`` keeps one placeholder observation. ``sigma``:
        the tracks' pixel sigmas, px (``FrameTracks.sigma_px``), if the front end gives them."""
        self.frames.append(i)
        self.times.append(t_ns)
        self.codes.append(code)
        self.dets.append(detected)
        if not (code == STATUS_OK and ids is not None and uv is not None):
            ids, uv = np.array([NO_FEATURE_ID], dtype=np.int64), np.full((1, 2), np.nan)
            sigma = None
        self.counts.append(int(ids.size))
        self.pending.append((i, t_ns, ids, uv))
        self.sigmas.append(None if sigma is None else np.asarray(sigma, dtype=np.float64))

    def take(self, final: bool) -> TrackLog:
        """The pending frames' tracks with image velocities; all of them when ``final``, else
        all but the last, which stays as the forward neighbour of the batch's last frame.

        Velocities use only a frame's two neighbours
        (:func:`~vislog.estimation.flow.velocities_from_tracks`), so batch by batch they equal
        those of the whole log, bit for bit.
        """
        from vislog.estimation.flow import velocities_from_tracks

        out = self.pending if final else self.pending[:-1]
        ctx = ([self.prev] if self.prev is not None else []) + self.pending
        counts = np.array([p[2].size for p in ctx], dtype=np.int64)
        obs_frame = np.repeat(np.array([p[0] for p in ctx], dtype=np.int64), counts)
        obs_t = np.repeat(np.array([p[1] for p in ctx], dtype=np.int64), counts)
        fid = np.concatenate([p[2] for p in ctx])
        uv = np.concatenate([p[3] for p in ctx])
        du, dv = velocities_from_tracks(obs_t, obs_frame, fid, uv[:, 0], uv[:, 1])
        lo = int(counts[0]) if self.prev is not None else 0
        hi = lo + int(sum(p[2].size for p in out))
        sel = slice(lo, hi)
        n_out = len(out)
        sig_out = self.sigmas[:n_out]
        sigma = None
        if any(s is not None for s in sig_out):
            sigma = np.concatenate(
                [s if s is not None else np.full(p[2].size, np.nan)
                 for p, s in zip(out, sig_out, strict=True)]
            )  # fmt: skip
        if out:
            self.prev = out[-1]
        self.pending = [] if final else self.pending[-1:]
        self.sigmas = [] if final else self.sigmas[-1:]
        return TrackLog(
            t_ns=obs_t[sel], frame=obs_frame[sel], feature_id=fid[sel], u_px=uv[sel, 0],
            v_px=uv[sel, 1], du_pxps=du[sel], dv_pxps=dv[sel], sigma_px=sigma,
        )  # fmt: skip

    def result(
        self, tracks: TrackLog, ref: Reference, detected_features: bool, source: FrameSource
    ) -> VideoTrackResult:
        """``tracks`` (all batches, joined) with the per-frame arrays."""
        status_code = np.asarray(self.codes, dtype=np.int64)
        counts = np.asarray(self.counts, dtype=np.int64)
        return VideoTrackResult(
            tracks=tracks,
            reference=ref,
            features_detected=detected_features,
            frame=np.asarray(self.frames, dtype=np.int64),
            t_ns=np.asarray(self.times, dtype=np.int64),
            status=np.asarray(STATUS_NAMES)[status_code],
            n_tracks=np.where(status_code == STATUS_OK, counts, 0),
            detected=np.asarray(self.dets, dtype=bool),
            truncated=source.truncated,
            warnings=list(source.warnings),
            fps=source.fps,
        )


def track_video(
    path: str | os.PathLike[str],
    camera: CameraModel,
    reference: Reference,
    *,
    reference_where: str = "<reference>",
    config: FrontEndConfig | None = None,
    annotate: str | os.PathLike[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> VideoTrackResult:
    """Track the reference features through a video file (:func:`track_frames`).

    Raises
    ------
    InputError
        Unreadable video, no decodable frame, frame size not the calibration's.
    ConfigError
        No usable reference image.
    """
    return track_frames(
        VideoReader(path), camera, reference, reference_where=reference_where, config=config,
        annotate=annotate, progress=progress,
    )  # fmt: skip


def track_frames(
    source: FrameSource,
    camera: CameraModel,
    reference: Reference,
    *,
    reference_where: str = "<reference>",
    config: FrontEndConfig | None = None,
    annotate: str | os.PathLike[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> VideoTrackResult:
    """Track the reference features through the frames of ``source`` (module docstring).

    Parameters
    ----------
    source : FrameSource
        A video (:class:`~vislog.video.reader.VideoReader`) or a recording's image stream.
    camera : CameraModel
        Calibration of the camera that took the frames and the reference image.
    reference : Reference
        With ``image_path`` set; its features are used when it lists any.
    reference_where : str
        Name of the reference file in error messages.
    config : FrontEndConfig, optional
    annotate : str or PathLike, optional
        Also write the annotated frames (:mod:`vislog.video.annotate`) here.
    progress : callable, optional
        ``progress(frames_done, frames_announced)`` after every 32 frames.

    Raises
    ------
    InputError
        No decodable frame, frame size not the calibration's.
    ConfigError
        No usable reference image.
    """
    run = TrackingRun(
        source, camera, reference, reference_where=reference_where, config=config,
        annotate=annotate, progress=progress,
    )  # fmt: skip
    from vislog.estimation.stacking import concat_tracks

    return run.result(concat_tracks(list(run.batches())))


class TrackingRun:
    """One pass of the front end over a :class:`FrameSource`, its tracks handed out in batches.

    The set-up (reference image or board, its features, the tracker, the annotation writer)
    happens here, so :attr:`reference` is known before the first frame; :meth:`batches` then
    tracks the frames and yields their tracks every ``batch_frames`` frames, holding no more
    than one batch of observations (memory flat in the input's length, apart from a few
    numbers per frame). After the batches, :meth:`result` gives the per-frame arrays.

    Parameters
    ----------
    source, camera, reference, reference_where, config, annotate, progress
        As :func:`track_frames`.

    Attributes
    ----------
    reference : Reference
        The input reference with ``feature_ids``/``uv_px`` set to the tracked features.
    features_detected : bool
        True when the features were detected in the reference image.
    """

    def __init__(
        self,
        source: FrameSource,
        camera: CameraModel,
        reference: Reference,
        *,
        reference_where: str = "<reference>",
        config: FrontEndConfig | None = None,
        annotate: str | os.PathLike[str] | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> None:
        cfg = config or FrontEndConfig()
        self.tracker: (
            PadTracker | BoardTracker | ChessboardTracker | CharucoTracker | CircleGridTracker
        )
        if reference.board is not None:  # a fiducial board: its markers, no reference image
            from vislog.video.board_frontend import BoardTracker, board_reference

            self.reference, self.features_detected = board_reference(reference, camera), False
            self.tracker = BoardTracker(self.reference, camera, cfg)
        elif reference.charuco is not None:  # its ChArUco corners, no reference image
            from vislog.video.charuco_frontend import CharucoTracker

            self.reference, self.features_detected = reference.with_pixels(camera), False
            self.tracker = CharucoTracker(self.reference, camera, cfg)
        elif reference.chessboard is not None:  # its inner corners, no reference image
            from vislog.video.chessboard_frontend import ChessboardTracker

            self.reference, self.features_detected = reference.with_pixels(camera), False
            self.tracker = ChessboardTracker(self.reference, camera, cfg)
        elif reference.circlegrid is not None:  # its circle centres, no reference image
            from vislog.video.circlegrid_frontend import CircleGridTracker

            self.reference, self.features_detected = reference.with_pixels(camera), False
            self.tracker = CircleGridTracker(self.reference, camera, cfg)
        else:
            image = load_reference_image(reference, reference_where)
            if camera.width and camera.height and image.shape != (camera.height, camera.width):
                raise ConfigError(
                    f"reference {reference_where}: image is {image.shape[1]}x{image.shape[0]} "
                    f"px but the calibration is for {camera.width}x{camera.height}; the "
                    "reference image must come from the calibrated camera"
                )
            self.reference, self.features_detected = reference_features(reference, image, cfg)
            self.tracker = PadTracker(
                image, self.reference.feature_ids, self.reference.uv_px, camera, cfg
            )
        if source.width and source.height:
            _check_size(source, source.width, source.height, camera)
        self.source = source
        self.camera = camera
        self.annotate = annotate
        self.progress = progress
        self.log = _FrameLog()

    def batches(self, batch_frames: int = 512) -> Iterator[TrackLog]:
        """The tracks of every ``batch_frames`` frames (the last batch may be shorter), with
        image velocities; whole frames in frame order.

        Raises
        ------
        InputError
            No frame could be decoded (unless the source's ``keeps_undecoded`` is True: photos
            keep their ``image_decode_failed`` rows), or the frames' size is not the
            calibration's.
        """
        source, log, writer = self.source, self.log, None
        if self.annotate is not None:
            from vislog.video.annotate import AnnotationWriter

            writer = AnnotationWriter(self.annotate)
        decoded = 0
        pool = self._opencv_pool()
        try:
            for n, (i, t_ns, gray) in enumerate(source.frames(), start=1):
                if gray is None:
                    log.add(i, t_ns, STATUS_DECODE_FAILED, False, None, None)
                else:
                    if decoded == 0 and not (source.width and source.height):
                        _check_size(source, gray.shape[1], gray.shape[0], self.camera)
                    decoded += 1
                    ft = self.tracker.track(gray)
                    log.add(i, t_ns, ft.status, ft.detected, ft.feature_id, ft.uv_px, ft.sigma_px)
                    if writer is not None:
                        writer.add(t_ns, gray, ft.feature_id, ft.uv_px, STATUS_NAMES[ft.status])
                if self.progress is not None and n % 32 == 0:
                    self.progress(n, source.frame_count)
                if len(log.pending) > batch_frames:
                    yield log.take(final=False)
            if not decoded and not getattr(source, "keeps_undecoded", False):
                raise InputError(
                    f"{source.name}: no frame could be decoded (empty, damaged or cut before its "
                    "first frame); check the file"
                )
        except BaseException:
            if writer is not None:
                writer.abort()
            raise
        finally:
            if pool is not None:
                import cv2

                cv2.setNumThreads(pool)
        if writer is not None:
            writer.close()
        if self.progress is not None:
            self.progress(len(log.frames), source.frame_count)
        if log.pending:
            yield log.take(final=True)

    def _opencv_pool(self) -> int | None:
        """Limit OpenCV's own thread pool to the cores the source's decoding threads leave
        (:func:`~vislog.io.recording.frame_stream.opencv_threads`: 1 on two cores) while the pad
        tracker runs beside them; returns the setting to restore, or None when nothing was
        changed (serial sources, videos, the board front ends). On two cores the pool's second
        worker and the decoding thread shared one core, and its waiting workers cost CPU time
        (``docs/performance.md`` section 6)."""
        threads = int(getattr(self.source, "threads", 1))
        if threads <= 1 or not isinstance(self.tracker, PadTracker):
            return None
        import cv2

        from vislog.io.recording.frame_stream import opencv_threads

        before = int(cv2.getNumThreads())
        cv2.setNumThreads(opencv_threads(threads))
        return before

    def frames_with_status(self, status: str) -> NDArray[np.int64]:
        """The frames tracked so far whose status is ``status`` (``"image_decode_failed"``...)."""
        codes = np.asarray(self.log.codes, dtype=np.int64)
        return np.asarray(self.log.frames, dtype=np.int64)[codes == STATUS_NAMES.index(status)]

    def result(self, tracks: TrackLog) -> VideoTrackResult:
        """The run's :class:`VideoTrackResult`, given its tracks (all batches, joined)."""
        return self.log.result(tracks, self.reference, self.features_detected, self.source)
