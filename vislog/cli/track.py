"""``vislog track``: feature tracks from a camera video or a flight recording's images and the
reference image of the pad.

Also provides :func:`video_track_batches`, through which ``vislog estimate VIDEO`` (and ``vislog
estimate REC`` for a recording) tracks and estimates in one pass, batch by batch. Only typer is
imported at module level; OpenCV, numpy and the front end are imported inside the functions so
that ``vislog --help`` stays fast.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.cli._common import (
    CalibTopicOption,
    FpsOption,
    ImageTopicOption,
    ProgressOption,
    echo_err,
    error_gate,
    output_format,
    output_option,
    stderr_is_terminal,
    warn,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from vislog.data import Reference, TrackLog
    from vislog.geometry.camera import CameraModel
    from vislog.io.recording import Recording
    from vislog.video.pipeline import TrackingRun, VideoTrackResult

__all__ = [
    "check_topic_flags",
    "is_image_path",
    "is_recording_path",
    "open_tracking",
    "register",
    "run_track",
    "time_source",
    "track_result",
    "video_track_batches",
    "video_tracks",
]

HELP = """Track the pad's features through a camera video, a flight recording or photos.

Needs the camera calibration (--calib) and the reference YAML (--reference) with the reference
image of the pad (its image: key), distance_m and normal_c0. A flight recording (rosbag2
directory, .mcap, .db3 or ROS 1 .bag with camera images) brings its own calibration
(CameraInfo paired with the image topic; --calib overrides it); with several image topics,
--image-topic chooses one. Its frames are the image messages in header.stamp order (frame =
0-based index on the topic, t_s = the stamp); an image that cannot be decoded keeps its frame
with the status image_decode_failed. The features to track are the
YAML's features when it lists any, else up to --max-features corners detected in the
reference image. In every frame the pad is found by descriptor matching (ORB, with a robust
homography check) when it is not tracked yet, then the reference features are mapped into the
frame by the homography, refined by pyramidal KLT against the warped reference image
(forward-backward check) and verified against the homography to the reference (MAGSAC);
image velocities come from the tracks and the frame time stamps. Frames where the pad is out
of view or too little of it is visible are kept with the status too_few_features.

Photos: VIDEO may be one image, a folder of images (.png, .jpg, ...; EuRoC cam0/ reads its
data/), or a quoted glob; frames in name order (digit runs as numbers). Times from data.csv
beside a EuRoC data/ folder, else from names that are integer nanoseconds, else from a TUM
rgb.txt in the folder or its parent, else from --fps; with none of these t_s is the frame
number (the MCAP's metadata says time_source: unknown). A file that does not decode, or a
folder without images, keeps its row with the status image_decode_failed.

OUT ending in .mcap: a vislog log with the tracks, the calibration and the reference (with its
image), ready for `vislog estimate OUT`. OUT ending in .csv (or - for stdout): tracks CSV
(t_s,frame,feature_id,u_px,v_px,du_pxps,dv_pxps, and sigma_px, each corner's pixel standard
deviation, from the board, chessboard, ChArUco and AprilTag front ends; a frame without tracks
is one row with feature_id -1 and empty pixels) plus OUT_STEM_reference.yaml with the tracked
features' ids. `vislog estimate` weights each corner by 1/sigma_px^2.
--annotate also writes an MCAP with the frames (foxglove.CompressedImage) and the tracks
(foxglove.ImageAnnotations) for Foxglove's Image panel.

Exit codes: 0 ok, 1 bad input, 2 usage, 3 truncated or damaged video or recording (the frames
read so far are tracked and written).

Examples:

\b
  vislog track flight.mp4 --calib camera.yaml --reference reference.yaml -o tracks.mcap
  vislog track flight.mp4 --calib camera.yaml --reference reference.yaml -o tracks.csv \\
      --annotate flight_annotated.mcap --max-features 80
  vislog estimate flight.mp4 --calib camera.yaml --reference reference.yaml -o est.csv
  vislog track flight_bag/ --reference pad.yaml -o tracks.mcap
  vislog track flight.bag --reference pad.yaml --image-topic /cam/image_raw/compressed \\
      -o tracks.csv
  vislog track mav0/cam0 --calib camera.yaml --reference pad.yaml -o tracks.mcap
  vislog track 'photos/*.jpg' --fps 10 --calib camera.yaml --reference pad.yaml -o tracks.csv
"""


def _load_inputs(calib: str | None, reference: str | None) -> tuple[CameraModel, Reference]:
    from vislog.errors import UsageError
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference

    if calib is None:
        raise UsageError(
            "video input needs the camera calibration: pass --calib FILE (ROS camera_info "
            "YAML, OpenCV FileStorage YAML/XML, Kalibr camchain)"
        )
    if reference is None:
        raise UsageError(
            "video input needs the reference: pass --reference FILE (YAML with image, "
            "distance_m and normal_c0)"
        )
    return load_calibration(calib), load_reference(reference)


def track_result(
    video: str,
    *,
    calib: str | None,
    reference: str | None,
    max_features: int = 50,
    annotate: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    recording: bool | None = None,
    fps: float | None = None,
    info: dict[str, Any] | None = None,
) -> tuple[VideoTrackResult, CameraModel]:
    """Load the calibration and reference files and track ``video`` (see ``vislog track``).

    ``video`` is a video file or a flight recording (rosbag2 directory, ``.mcap``, ``.db3``,
    ROS 1 ``.bag``; ``recording=None`` tells them apart with
    :func:`vislog.io.recording.is_recording`). A recording's images come from its image topic
    (``image_topic`` chooses among several) through
    :class:`~vislog.video.recording_frames.RecordingFrames`; its calibration is ``calib`` when
    given, else the log's (``calib_topic`` names the topic). The recording's notes come first
    in the result's warnings. An image sequence is timed with ``fps`` where its times are not
    otherwise known (:func:`open_tracking`); ``info["time_source"]`` (:func:`time_source`)
    is set when ``info`` is given.

    Raises
    ------
    UsageError
        ``calib`` (video) or ``reference`` is None, ``max_features`` < 4, or a topic is named
        for a video.
    InputError, ConfigError
        Bad video, recording, calibration, reference or reference image.
    """
    from vislog.estimation.stacking import concat_tracks

    run, camera, rec = open_tracking(
        video, calib=calib, reference=reference, max_features=max_features, annotate=annotate,
        progress=progress, image_topic=image_topic, calib_topic=calib_topic, recording=recording,
        fps=fps,
    )  # fmt: skip
    if info is not None:
        info["time_source"] = time_source(run)
    try:
        result = run.result(concat_tracks(list(run.batches())))
    finally:
        if rec is not None:
            rec.close()
    return dataclasses.replace(result, warnings=_warnings(run, rec)), camera


def open_tracking(
    video: str,
    *,
    calib: str | None,
    reference: str | None,
    max_features: int = 50,
    annotate: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    recording: bool | None = None,
    fps: float | None = None,
) -> tuple[TrackingRun, CameraModel, Recording | None]:
    """Set up the tracking of a video or a recording (the arguments as :func:`track_result`):
    ``(run, camera, recording)``. Iterate ``run.batches()``, then close the recording (None
    for a video). A path that is neither a video nor a recording but an image, a folder of
    images or a glob pattern (:func:`is_image_path`) is an image sequence
    (:func:`vislog.io.recording.image_sequence.list_image_sequence`, with ``fps`` for images
    whose times are not otherwise known); ``fps`` is a usage error for the other inputs.

    Raises
    ------
    UsageError, InputError, ConfigError
        As :func:`track_result`.
    """
    from vislog.errors import UsageError
    from vislog.video.frontend import FrontEndConfig
    from vislog.video.pipeline import TrackingRun
    from vislog.video.reader import VideoReader

    if max_features < 4:
        raise UsageError(f"--max-features must be at least 4, got {max_features}")
    cfg = FrontEndConfig(max_features=int(max_features))
    if recording is None:
        recording = is_recording_path(video)
    if recording:
        return _open_recording(
            video, calib=calib, reference=reference, config=cfg, annotate=annotate,
            progress=progress, image_topic=image_topic, calib_topic=calib_topic,
        )  # fmt: skip
    check_topic_flags(video, image_topic, calib_topic)
    images = is_image_path(video)
    if fps is not None and not images:
        raise UsageError(
            f"--fps applies to images (a photo, a folder of images or a glob); {video} is not "
            "one (a video or recording has its own times)"
        )
    camera, ref = _load_inputs(calib, reference)
    assert reference is not None
    source: Any
    if images:
        from vislog.io.recording.image_sequence import list_image_sequence
        from vislog.video.image_frames import ImageSequenceFrames

        source = ImageSequenceFrames(list_image_sequence(video, fps=fps))
    else:
        source = VideoReader(video)
    run = TrackingRun(
        source, camera, ref, reference_where=reference, config=cfg, annotate=annotate,
        progress=progress,
    )  # fmt: skip
    return run, camera, None


def is_image_path(path: str) -> bool:
    """Whether ``path`` is an image input (an image file, a folder of images or a glob
    pattern: :func:`vislog.io.recording.image_sequence.is_image_input`) and not a video or
    a flight recording."""
    from vislog.io.inputs import VIDEO_SUFFIXES
    from vislog.io.recording.image_sequence import is_image_input

    if Path(path).suffix.lower() in VIDEO_SUFFIXES or is_recording_path(path):
        return False
    return is_image_input(path)


def time_source(run: TrackingRun) -> str:
    """Where the frame times of ``run`` come from: an image sequence's
    :attr:`~vislog.io.recording.image_sequence.ImageSequence.time_source`, else
    ``"stream"`` (a video's or recording's own time stamps)."""
    seq = getattr(run.source, "sequence", None)
    return str(seq.time_source) if seq is not None else "stream"


def _warnings(run: TrackingRun, rec: Recording | None) -> list[str]:
    """The recording's notes first, then the frame source's warnings (each once)."""
    notes = list(rec.notes) if rec is not None else []
    seen = set(notes)
    return notes + [w for w in run.source.warnings if w not in seen]


def is_recording_path(path: str) -> bool:
    """Whether ``path`` is a flight recording (:func:`vislog.io.recording.is_recording`);
    False for ``-`` and for what cannot be read (its reader reports that)."""
    from vislog.errors import InputError
    from vislog.io.recording import is_recording

    if path == "-":
        return False
    try:
        return is_recording(path)
    except (OSError, InputError):
        return False


def check_topic_flags(name: str, image_topic: str | None, calib_topic: str | None) -> None:
    """Raise the usage error for --image-topic/--calib-topic given with an input that is not
    a recording."""
    from vislog.errors import UsageError

    flags = [f for f, v in (("--image-topic", image_topic), ("--calib-topic", calib_topic)) if v]
    if flags:
        raise UsageError(
            f"{' and '.join(flags)} apply to recordings (rosbag2 directory, .mcap, .db3 or "
            f"ROS 1 .bag with camera images); {name} is not one"
        )


def _open_recording(
    path: str,
    *,
    calib: str | None,
    reference: str | None,
    config: Any,
    annotate: str | None,
    progress: Callable[[int, int], None] | None,
    image_topic: str | None,
    calib_topic: str | None,
) -> tuple[TrackingRun, CameraModel, Recording]:
    """Set up the tracking of a recording's image topic (:func:`open_tracking`)."""
    from vislog.errors import UsageError
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.recording import open_recording, require_camera
    from vislog.video.pipeline import TrackingRun
    from vislog.video.recording_frames import RecordingFrames

    if reference is None:
        raise UsageError(
            "recording input needs the reference: pass --reference FILE (YAML with image, "
            "distance_m and normal_c0)"
        )
    ref = load_reference(reference)
    rec = open_recording(path, image_topic=image_topic, calib_topic=calib_topic)
    try:
        camera = load_calibration(calib) if calib is not None else require_camera(rec)
        run = TrackingRun(
            RecordingFrames(rec), camera, ref, reference_where=reference, config=config,
            annotate=annotate, progress=progress,
        )  # fmt: skip
    except BaseException:
        rec.close()
        raise
    return run, camera, rec


def video_tracks(
    path: str,
    *,
    calib: str | None,
    reference: str | None,
    info: dict[str, Any] | None = None,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    recording: bool | None = None,
    fps: float | None = None,
) -> tuple[TrackLog, CameraModel, Reference]:
    """Tracks of a video or a recording, whole: ``(tracks, camera, reference)``; the arguments
    and ``info`` as :func:`video_track_batches` (warnings go to stderr without ``info``)."""
    from vislog.estimation.stacking import concat_tracks

    sink: dict[str, Any] = {} if info is None else info
    batches, camera, ref = video_track_batches(
        path, calib=calib, reference=reference, info=sink, image_topic=image_topic,
        calib_topic=calib_topic, recording=recording, fps=fps,
    )  # fmt: skip
    tracks = concat_tracks(list(batches))
    if info is None:
        for w in sink["warnings"]:
            warn(w)
    return tracks, camera, ref


def video_track_batches(
    path: str,
    *,
    calib: str | None,
    reference: str | None,
    info: dict[str, Any],
    image_topic: str | None = None,
    calib_topic: str | None = None,
    recording: bool | None = None,
    batch_frames: int = 512,
    fps: float | None = None,
) -> tuple[Iterator[TrackLog], CameraModel, Reference]:
    """Tracks of a video or a recording for ``vislog estimate``, batch by batch:
    ``(batches, camera, reference)``.

    The batches (``batch_frames`` whole frames each, with image velocities) are tracked as they
    are drawn, so the estimator works on one batch while the next is tracked, and memory stays
    flat in the input's length. The reference carries the tracked features (detected in the
    reference image when the YAML lists none). ``image_topic``, ``calib_topic`` and
    ``recording`` are as in :func:`track_result`. When the batches are exhausted,
    ``info["truncated"]`` (bool), ``info["warnings"]`` (list of str: the recording's notes,
    truncation, missing time stamps, undecodable images) and ``info["decode_failed"]``
    (``(K,) int64``, the frames whose image could not be decoded) are set for the caller;
    ``info["time_source"]`` (:func:`time_source`) is set at once.

    Raises
    ------
    UsageError
        ``--calib`` or ``--reference`` missing.
    InputError, ConfigError
        Bad video, recording or files (also while the batches are drawn).
    """
    run, camera, rec = open_tracking(
        path, calib=calib, reference=reference, image_topic=image_topic,
        calib_topic=calib_topic, recording=recording, fps=fps,
    )  # fmt: skip
    info["time_source"] = time_source(run)

    def batches() -> Iterator[TrackLog]:
        try:
            yield from run.batches(batch_frames)
            info["truncated"] = run.source.truncated
            info["warnings"] = _warnings(run, rec)
            info["decode_failed"] = run.frames_with_status("image_decode_failed")
        finally:
            if rec is not None:
                rec.close()

    return batches(), camera, run.reference


def _reference_png(reference: Reference) -> bytes | None:
    if reference.image_path is None:  # a board reference: no image, its pixels are computed
        return None
    p = Path(reference.image_path)
    data = p.read_bytes()
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return data
    import cv2

    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        return None
    ok, buf = cv2.imencode(".png", img)
    return bytes(buf.tobytes()) if ok else None


def run_track(
    video: str,
    *,
    calib: str | None,
    reference: str | None,
    out: str,
    annotate: str | None = None,
    max_features: int = 50,
    progress: bool | None = None,
    quiet: bool = False,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    fps: float | None = None,
) -> int:
    """Run ``vislog track``; returns the exit code (0, or 3 for a truncated video or
    recording). ``fps`` times an image sequence whose times are not otherwise known."""
    import numpy as np

    from vislog.errors import EXIT_OK, EXIT_TRUNCATED, UsageError

    if not out:
        raise UsageError("give the output with -o/--output, e.g. -o tracks.mcap")
    from vislog.io.atomic import check_output_file

    for option, path in (("-o/--output", out), ("--annotate", annotate)):
        if path is not None and not Path(path).is_dir():  # a directory: the usage error below
            check_output_file(path, option=option)  # a file in the path, read-only: exit 1
    if out != "-" and Path(out).is_dir():
        raise UsageError(f"-o/--output {out} is a directory; give a file name")
    output_format(out, None, {".mcap": "mcap", ".csv": "csv"})  # another extension: exit 2
    if annotate is not None and not annotate.lower().endswith(".mcap"):
        raise UsageError(f"--annotate must name an .mcap file, got {annotate}")
    t0 = time.perf_counter()
    recording = is_recording_path(video)
    topics: dict[str, Any] = {
        "image_topic": image_topic, "calib_topic": calib_topic, "recording": recording,
        "fps": fps,
    }  # fmt: skip
    info: dict[str, Any] = {}
    show = stderr_is_terminal() if progress is None else progress
    if show:
        from rich.console import Console
        from rich.progress import Progress

        with Progress(console=Console(stderr=True), transient=True) as bar:
            task = bar.add_task("tracking", total=None)

            def step(done: int, total: int) -> None:
                bar.update(task, completed=done, total=total or None)

            result, camera = track_result(
                video, calib=calib, reference=reference, max_features=max_features,
                annotate=annotate, progress=step, info=info, **topics,
            )  # fmt: skip
    else:
        result, camera = track_result(
            video, calib=calib, reference=reference, max_features=max_features,
            annotate=annotate, info=info, **topics,
        )  # fmt: skip
    t_track = time.perf_counter()
    wrote = [out]
    if out.lower().endswith(".mcap"):
        from vislog.io.logs.mcap import write_log

        write_log(
            out,
            tracks=result.tracks,
            camera=camera,
            reference=result.reference,
            reference_image_png=_reference_png(result.reference),
            metadata={"vislog": _source_metadata(video, recording, info["time_source"])},
        )
    else:
        from vislog.io.config.reference import write_reference_yaml
        from vislog.io.logs.tracks_csv import write_tracks_csv

        write_tracks_csv(out, result.tracks)
        if out != "-":
            ref_yaml = Path(out).with_name(Path(out).stem + "_reference.yaml")
            write_reference_yaml(ref_yaml, result.reference)
            wrote.append(str(ref_yaml))
    if annotate is not None:
        wrote.append(annotate)
    t_end = time.perf_counter()
    for w in result.warnings:
        warn(w)
    if not quiet:
        n = int(result.frame.size)
        ok = result.status == "ok"
        n_ok = int(ok.sum())
        mean_tracks = float(result.n_tracks[ok].mean()) if n_ok else 0.0
        feats = "detected in the reference image" if result.features_detected else "from the YAML"
        echo_err(
            f"vislog track: {n} frames, pad tracked in {n_ok}"
            + "".join(
                f", {name} in {k}"
                for name, k in zip(*np.unique(result.status[~ok], return_counts=True), strict=True)
            )
            + f"; {mean_tracks:.1f} tracks per tracked frame of {result.reference.feature_ids.size}"
            f" features ({feats}), {int(np.count_nonzero(result.detected))} detections; "
            f"{n / max(t_track - t0, 1e-9):,.0f} frames/s (write {t_end - t_track:.2f} s); "
            f"wrote {', '.join(wrote)}"
        )
    return EXIT_TRUNCATED if result.truncated else EXIT_OK


def _source_metadata(video: str, recording: bool, times: str) -> dict[str, str]:
    """The track log's ``vislog`` metadata: its source, and for images where their times come
    from (``time_source``: ``data_csv``, ``names``, ``rgb_txt``, ``fps`` or ``unknown``)."""
    if recording:
        return {"source_recording": str(video)}
    if times == "stream":
        return {"source_video": str(video)}
    return {"source_images": str(video), "time_source": times}


def register(app: typer.Typer) -> None:
    """Add ``vislog track`` to ``app``."""

    @app.command("track", help=HELP)
    def track_command(
        video: Annotated[
            str,
            typer.Argument(
                metavar="VIDEO",
                help="Camera video (.mp4, .avi, ...), flight recording (rosbag2 directory, "
                ".mcap, .db3, ROS 1 .bag), or photos: an image, a folder of images, a quoted "
                "glob ('frames/*.png'), EuRoC cam0/ or TUM rgb/.",
            ),
        ],
        *,
        calib: Annotated[
            str | None,
            typer.Option(
                "--calib",
                metavar="FILE",
                help="Camera calibration (ROS/OpenCV YAML or XML). Recordings: default from "
                "the log.",
            ),
        ] = None,
        image_topic: ImageTopicOption = None,
        calib_topic: CalibTopicOption = None,
        reference: Annotated[
            str | None,
            typer.Option(
                "--reference",
                metavar="FILE",
                help="Reference YAML with image, distance_m, normal_c0 (features optional).",
            ),
        ] = None,
        out: Annotated[
            str,
            output_option(
                "Tracks: .mcap log, or .csv (+ OUT_STEM_reference.yaml); another extension is a "
                "usage error."
            ),
        ],
        annotate: Annotated[
            str | None,
            typer.Option(
                "--annotate",
                metavar="FILE.mcap",
                help="Also write the frames with the tracks drawn (Foxglove).",
            ),
        ] = None,
        max_features: Annotated[
            int,
            typer.Option(
                "--max-features",
                metavar="N",
                help="Features detected in the reference image / tracked per frame.",
            ),
        ] = 50,
        progress: ProgressOption = None,
        fps: FpsOption = None,
    ) -> None:
        with error_gate():
            code = run_track(
                video, calib=calib, reference=reference, out=out, annotate=annotate,
                max_features=max_features, progress=progress, image_topic=image_topic,
                calib_topic=calib_topic, fps=fps,
            )  # fmt: skip
        if code:
            raise typer.Exit(code=code)
