"""``vislog estimate``: the paper's planar estimators frame by frame over a track log, a video
or a flight recording.

Only typer is imported at module level; numpy, the estimators and the readers are imported inside
the command so that ``vislog --help`` stays fast. The work itself lives in
:func:`run_estimate` (testable without the CLI).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.cli._common import (
    CalibTopicOption,
    FlowNoiseOption,
    FpsOption,
    ImageTopicOption,
    NoiseOption,
    ProgressOption,
    echo_err,
    error_gate,
    format_option,
    output_format,
    output_option,
    stderr_is_terminal,
    warn,
    workers_option,
)
from vislog.cli._smooth import (
    SmoothAccelOption,
    SmoothBridgeOption,
    SmoothGyroOption,
    SmoothOption,
    check_smooth_options,
    smooth_estimates,
    smooth_summary_line,
)

if TYPE_CHECKING:
    from vislog.data import Reference, TrackLog
    from vislog.estimation.pipeline import FrameEstimates
    from vislog.geometry.camera import CameraModel
    from vislog.io.inputs import OpenedInput
    from vislog.io.logs.mcap import LogData

FORMATS = ("csv", "parquet", "jsonl", "mcap")


@dataclass
class LoadedLog:
    """What the estimate command needs from an input log.

    An MCAP log's tracks arrive lazily in ``batches`` (decoded while earlier batches are being
    estimated); ``tracks`` holds them for CSV, video and the other inputs.
    """

    tracks: TrackLog | None
    camera: CameraModel | None
    reference: Reference | None
    truncated: bool
    warnings: list[str]
    mcap: LogData | None
    source: str
    batches: Iterator[TrackLog] | None = None
    decode_failed: Any = None  # (K,) int64 frames whose image could not be decoded
    times_unknown: bool = False  # photos without times: t_s is the frame number
    photos: bool = False  # an image, a folder of images or a glob


class _TrackStats:
    """What the checks need from the observations, gathered as batches pass by."""

    def __init__(self) -> None:
        self.n_observations = 0
        self.nonfinite = 0
        self.ids: list[Any] = []

    def add(self, tracks: TrackLog) -> None:
        import numpy as np

        self.n_observations += tracks.n_observations
        self.ids.append(np.unique(tracks.feature_id))
        # Rows with feature_id < 0 are "no pad in view" placeholders of the video tracker.
        real = tracks.feature_id >= 0
        finite = np.isfinite(tracks.u_px) & np.isfinite(tracks.v_px)
        self.nonfinite += int(np.count_nonzero(real & ~finite))

    def watch(self, batches: Iterator[TrackLog]) -> Iterator[TrackLog]:
        for batch in batches:
            self.add(batch)
            yield batch

    def check(self, ref: Reference, source: str, photos: bool = False) -> None:
        """Raise for a log without observations or without any of the reference's ids; for
        photos (``photos``), where a photo without the target is a row, only warn."""
        import numpy as np

        from vislog.errors import InputError

        if self.n_observations == 0:
            raise InputError(f"{source}: the log has no feature observations")
        ids = np.unique(np.concatenate(self.ids)) if self.ids else np.zeros(0, np.int64)
        if photos and not np.isin(ref.feature_ids, ids).any():
            warn(
                f"{source}: the target was found in none of the photos (their rows have the "
                "status too_few_points); check that --reference describes the target they show"
            )
        elif not np.isin(ref.feature_ids, ids).any():
            raise InputError(
                f"{source}: none of the reference's {ref.feature_ids.size} feature ids "
                f"({_ids_text(ref.feature_ids)}) appear in the log (it has ids {_ids_text(ids)}); "
                "check that --reference belongs to this log"
            )


def _open_log(
    log: str,
    calib: str | None,
    reference: str | None,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    fps: float | None = None,
) -> tuple[LoadedLog, bool]:
    """LOG through the one input boundary (:func:`vislog.io.inputs.open_input`): a video, a
    recording or photos (an image, a folder of images, a glob; timed with ``fps`` where their
    times are not otherwise known) are tracked (with ``calib`` and ``reference``; a
    recording's calibration defaults to its own, its image topic to ``image_topic``), an MCAP
    or CSV log read; True for a video, recording or photos."""
    from vislog.cli.track import (  # type: ignore[import-not-found,unused-ignore]
        check_topic_flags,
        video_track_batches,
    )
    from vislog.io.inputs import TRACK_LOG, InputKind, open_input

    opened = open_input(log, wording=TRACK_LOG)
    if fps is not None and opened.kind is not InputKind.IMAGES:
        from vislog.errors import UsageError

        raise UsageError(
            f"--fps applies to images (a photo, a folder of images or a glob); {opened.name} "
            "is not one (a log, video or recording has its own times)"
        )
    if opened.kind not in (InputKind.VIDEO, InputKind.RECORDING, InputKind.IMAGES):
        check_topic_flags(opened.name, image_topic, calib_topic)
        return _loaded(opened), False
    recording = opened.kind is InputKind.RECORDING
    if not recording:
        check_topic_flags(opened.name, image_topic, calib_topic)
    info: dict[str, Any] = {}
    batches, camera, ref = video_track_batches(
        log, calib=calib, reference=reference, info=info, image_topic=image_topic,
        calib_topic=calib_topic, recording=recording, fps=fps,
    )  # fmt: skip
    loaded = LoadedLog(
        tracks=None, camera=camera, reference=ref, truncated=False, warnings=[], mcap=None,
        source=log, times_unknown=info["time_source"] == "unknown",
        photos=opened.kind is InputKind.IMAGES,
    )  # fmt: skip

    def tracked() -> Iterator[TrackLog]:
        # Tracked batch by batch while the estimator works on the one before; what the run
        # found out (truncation, warnings, undecodable frames) is known once all are drawn.
        yield from batches
        loaded.truncated = bool(info["truncated"])
        loaded.warnings.extend(info["warnings"])
        loaded.decode_failed = info["decode_failed"]

    loaded.batches = tracked()
    return loaded, True


def _loaded(opened: OpenedInput) -> LoadedLog:
    """Read an opened MCAP or CSV input (:func:`vislog.io.logs.read.read_input`); an MCAP log's
    tracks stay undecoded, to arrive batch by batch."""
    from vislog.io.inputs import InputKind
    from vislog.io.logs.read import read_input

    ld = read_input(opened, stream_tracks=True)
    if opened.kind is InputKind.MCAP:
        return LoadedLog(
            tracks=None,
            camera=ld.camera,
            reference=ld.reference,
            truncated=ld.truncated,
            warnings=ld.warnings,  # decoding the batches may still add to it
            mcap=ld,
            source=opened.name,
            batches=ld.track_batches if ld.track_batches is not None else iter(()),
        )
    return LoadedLog(
        tracks=ld.tracks,
        camera=None,
        reference=None,
        truncated=False,
        warnings=[],
        mcap=None,
        source=opened.name,
    )


def _output_format(out: str | None, fmt: str | None, ros2: bool = False) -> str:
    from vislog.errors import UsageError
    from vislog.io.tables import TABLE_EXTENSIONS

    if ros2:
        if out is None or out == "-":
            raise UsageError(
                "--ros2 writes a rosbag2 directory: give its name with -o DIR, e.g. -o est_bag"
            )
        if fmt is not None:
            raise UsageError(f"--ros2 writes a rosbag2 directory; drop --format {fmt}")
        from vislog.io.outputs.ros2_bag import check_target

        check_target(out)  # before the work: an existing bag is never replaced
        return "ros2"
    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    return output_format(out, fmt, {**TABLE_EXTENSIONS, ".mcap": "mcap"})


def _check_estimator_options(
    velocity_method: str, noise_px: float | None, flow_noise_pxps: float | None
) -> None:
    """One usage error for a velocity method the estimators lack or a noise that is not > 0."""
    from vislog.errors import UsageError
    from vislog.estimation.pipeline import VELOCITY_METHODS

    if velocity_method not in VELOCITY_METHODS:
        raise UsageError(
            f"--velocity-method {velocity_method!r}: expected one of {', '.join(VELOCITY_METHODS)}"
        )
    for flag, value in (("--noise-px", noise_px), ("--flow-noise-pxps", flow_noise_pxps)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag} must be a positive number, got {value:g}")


def run_estimate(
    log: str,
    *,
    calib: str | None = None,
    reference: str | None = None,
    out: str | None = None,
    fmt: str | None = None,
    refine: bool = True,
    robust: bool = False,
    robust_threshold_px: float = 8.0,
    velocity_method: str = "pose-aided",
    seed: int = 0,
    workers: int | None = None,
    progress: bool | None = None,
    quiet: bool = False,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    ros2: bool = False,
    smooth: bool = False,
    smooth_accel_std: float | None = None,
    smooth_gyro_std: float | None = None,
    smooth_max_bridge_s: float = 0.5,
    fps: float | None = None,
    noise_px: float | None = None,
    flow_noise_pxps: float | None = None,
) -> int:
    """Run ``vislog estimate``; returns the exit code (0, or 3 for a truncated input).

    ``image_topic``/``calib_topic`` choose a recording's topics (a usage error for other
    inputs); ``ros2`` writes ``out`` as a rosbag2 directory
    (:func:`vislog.io.outputs.ros2_bag.write_ros2_estimates`). ``smooth`` smooths the estimates
    over the whole log (:mod:`vislog.cli._smooth`). ``fps`` times photos whose times are not
    otherwise known; without any times their velocities get the status ``time_unknown``.
    ``noise_px``/``flow_noise_pxps``: the known pixel and image-velocity noise of the
    covariances and of the single-square rule (:func:`~vislog.estimation.pipeline.estimate_tracks`);
    default: estimated per frame from the residuals."""
    from vislog.errors import EXIT_OK, EXIT_TRUNCATED, UsageError
    from vislog.estimation.pipeline import estimate_track_batches, estimate_tracks

    _check_estimator_options(velocity_method, noise_px, flow_noise_pxps)
    if out is not None and not ros2:
        from vislog.io.atomic import check_output_file

        check_output_file(out, option="-o")  # before the work: one line, nothing written
    out_fmt = _output_format(out, fmt, ros2)
    if smooth:
        check_smooth_options(smooth_accel_std, smooth_gyro_std, smooth_max_bridge_s)
    t_start = time.perf_counter()
    loaded, from_video = _open_log(log, calib, reference, image_topic, calib_topic, fps)
    if from_video:  # video_tracks loaded --calib/--reference; its reference has the features
        calib = reference = None
    t_read = time.perf_counter()
    if calib is not None:
        from vislog.io.config.calibration import load_calibration

        camera = load_calibration(calib)
    elif loaded.camera is not None:
        camera = loaded.camera
    else:
        raise UsageError(
            f"{loaded.source}: the log has no camera calibration; pass --calib FILE "
            "(ROS camera_info YAML, OpenCV FileStorage YAML/XML, or Kalibr camchain)"
        )
    if reference is not None:
        from vislog.io.config.reference import load_reference

        ref = load_reference(reference)
    elif loaded.reference is not None:
        ref = loaded.reference
    else:
        raise UsageError(
            f"{loaded.source}: the log has no reference; pass --reference FILE "
            "(YAML with distance_m, normal_c0 and the reference image's features)"
        )
    show = stderr_is_terminal() if progress is None else progress
    kw: dict[str, Any] = {
        "refine": refine,
        "robust": robust,
        "robust_threshold_px": robust_threshold_px,
        "velocity_method": velocity_method,
        "noise_px": noise_px,
        "flow_noise_pxps": flow_noise_pxps,
        "seed": seed,
        "workers": workers,
    }
    stats = _TrackStats()
    streamed = loaded.batches is not None
    if loaded.tracks is not None:
        stats.add(loaded.tracks)
        stats.check(ref, loaded.source)
        _warn_input(loaded, stats)
        est = _estimate_with_progress(estimate_tracks, loaded.tracks, camera, ref, show=show, **kw)
    else:
        assert loaded.batches is not None
        # The front end's batches are independent by construction: not kept for a fallback.
        batch_kw = {"independent_batches": True} if from_video else {}
        est = _estimate_with_progress(
            estimate_track_batches, stats.watch(loaded.batches), camera, ref, show=show, **kw,
            **batch_kw,
        )  # fmt: skip
        _check_camera_input(loaded, stats, ref)
    raw_est = est = _mark_camera_statuses(est, loaded)
    extra = smooth_info = None
    t_est = time.perf_counter()
    if smooth:
        est, extra, smooth_info = smooth_estimates(
            est, accel_std=smooth_accel_std, gyro_std=smooth_gyro_std,
            max_bridge_s=smooth_max_bridge_s, workers=kw.get("workers"),
        )  # fmt: skip
    t_smoothed = time.perf_counter()
    _write_output(out, out_fmt, est, loaded, extra)
    t_end = time.perf_counter()
    if not quiet:
        _echo_summary(raw_est, streamed, (t_start, t_read, t_est, t_end - (t_smoothed - t_est)))
        if smooth_info is not None:
            echo_err(smooth_summary_line(smooth_info))
    if loaded.truncated:
        warn(f"{loaded.source}: the input was truncated or damaged; estimated every complete frame")
        return EXIT_TRUNCATED
    return EXIT_OK


def _ids_text(ids: Any) -> str:
    ids = list(map(int, ids))
    if len(ids) <= 8:
        return ", ".join(map(str, ids))
    return f"{', '.join(map(str, ids[:5]))}, ... {ids[-1]}"


def _warn_input(loaded: LoadedLog, stats: _TrackStats) -> None:
    for w in loaded.warnings:
        warn(w)
    if stats.nonfinite:
        warn(
            f"{loaded.source}: {stats.nonfinite} observations have NaN/inf pixel coordinates; "
            "they are ignored (frames left with too few points get a status)"
        )


def _echo_summary(est: FrameEstimates, streamed: bool, times: tuple[float, ...]) -> None:
    """The one-line summary of ``vislog estimate`` on stderr."""
    import numpy as np

    from vislog.estimation.status import Status

    t_start, t_read, t_est, t_end = times
    n = len(est)
    pose_ok = int(est.pose_ok.sum())
    vel_ok = int(est.velocity_ok.sum())
    failed = est.pose_code[~est.pose_ok]
    reasons = ", ".join(
        f"{Status(c).name.lower()}: {k}"
        for c, k in zip(*np.unique(failed, return_counts=True), strict=True)
    )
    rate = n / max(t_end - t_start, 1e-9)
    echo_err(
        f"vislog estimate: {n} frames, pose ok {pose_ok}, velocity ok {vel_ok}"
        + (f", pose failed {n - pose_ok} ({reasons})" if n - pose_ok else "")
        + f"; {rate:,.0f} frames/s ("
        + (
            f"read and estimate, overlapped, {t_est - t_start:.2f} s"
            if streamed
            else f"read {t_read - t_start:.2f} s, estimate {t_est - t_read:.2f} s"
        )
        + f", write {t_end - t_est:.2f} s)"
    )


def _estimate_with_progress(
    estimate: Callable[..., FrameEstimates],
    source: TrackLog | Iterator[TrackLog],
    camera: CameraModel,
    ref: Reference,
    *,
    show: bool,
    **kwargs: Any,
) -> FrameEstimates:
    """Call ``estimate`` (``estimate_tracks`` or ``estimate_track_batches``) with a progress bar
    on stderr when ``show``; a total of 0 (batches: unknown in advance) shows an open bar."""
    if not show:
        return estimate(source, camera, ref, **kwargs)
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("estimating", total=None)

        def step(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total or None)

        return estimate(source, camera, ref, progress=step, **kwargs)


def _check_camera_input(loaded: LoadedLog, stats: _TrackStats, ref: Reference) -> None:
    """The input checks after a streamed log, but none where every frame of a camera input
    failed to decode (photos keep such rows: they are the output), then the warnings."""
    frames = loaded.decode_failed
    if not (frames is not None and len(frames) > 0 and len(frames) == stats.n_observations):
        stats.check(ref, loaded.source, photos=loaded.photos)
    _warn_input(loaded, stats)


def _mark_camera_statuses(est: FrameEstimates, loaded: LoadedLog) -> FrameEstimates:
    """``est`` with the statuses only the camera front end knows: ``time_unknown``
    (:func:`_mark_times_unknown`) and ``image_decode_failed`` (:func:`_mark_decode_failed`)."""
    est = _mark_times_unknown(est) if loaded.times_unknown else est
    return _mark_decode_failed(est, loaded.decode_failed)


def _mark_times_unknown(est: FrameEstimates) -> FrameEstimates:
    """``est`` with the velocity status ``time_unknown`` and NaN velocities in every frame
    (photos whose frame times are unknown: their t_s is the frame number)."""
    import dataclasses

    import numpy as np

    from vislog.estimation.status import Status

    vel = np.full_like(est.velocity_code, Status.TIME_UNKNOWN)
    nan = np.full_like(est.v_b, np.nan)
    cov = None if est.velocity_cov is None else np.full_like(est.velocity_cov, np.nan)
    return dataclasses.replace(
        est, velocity_code=vel, v_b=nan, omega_b=nan.copy(), velocity_cov=cov
    )


def _mark_decode_failed(est: FrameEstimates, frames: Any) -> FrameEstimates:
    """``est`` with pose and velocity status ``image_decode_failed`` in ``frames`` (the frames
    whose camera image could not be decoded; their numbers are NaN already)."""
    import dataclasses

    import numpy as np

    from vislog.estimation.status import Status

    if frames is None or not len(frames):
        return est
    bad = np.isin(est.frame, frames)
    pose = est.pose_code.copy()
    vel = est.velocity_code.copy()
    pose[bad] = vel[bad] = Status.IMAGE_DECODE_FAILED
    return dataclasses.replace(est, pose_code=pose, velocity_code=vel)


def _write_output(
    out: str | None, fmt: str, est: FrameEstimates, loaded: LoadedLog, extra: Any = None
) -> None:
    target = "-" if out is None else out
    if fmt == "ros2":
        from vislog.io.outputs.ros2_bag import write_ros2_estimates

        write_ros2_estimates(target, est.columns())
        return
    if fmt == "mcap":
        from vislog.data import Trajectory
        from vislog.io.logs.mcap import write_log

        traj = Trajectory(
            t_ns=est.t_ns, p_w_b=est.p_w_b, q_w_b=est.q_w_b, v_b=est.v_b, omega_b=est.omega_b
        )
        status = (est.frame, est.pose_status, est.velocity_status)
        ref = loaded.reference
        tf: dict[str, Any] = {"estimate_tf": True}  # foxglove.FrameTransforms, docs/log-format.md
        tf["camera_mount"] = None if ref is None else (ref.R_b_c, ref.p_b_c)
        if loaded.mcap is not None:
            write_log(
                target, tracks=None, estimates=traj, estimate_status=status,
                passthrough=loaded.mcap, **tf,
            )  # fmt: skip
        else:
            write_log(
                target, tracks=loaded.tracks, camera=None, reference=None,
                estimates=traj, estimate_status=status, **tf,
            )  # fmt: skip
        return
    from vislog.io.tables import write_table

    cols = est.columns()
    if extra:  # --smooth: raw_* and smooth_status after the standard columns
        cols.update(extra)
    write_table(target, cols, fmt)


HELP = """Estimate pose and velocity frame by frame from a track log.

Runs the paper's discrete planar estimator (homography to the stored reference image;
pose, refined on the reprojection error unless --no-refine) and a differential one
(image velocities; linear and angular velocity: by default pose-aided, eq. 6 solved
at the frame's pose; --velocity-method planar is the paper's own) on every frame, and
writes one row per frame: the body's pose in the pad frame (NED), velocities in the
body frame (FRD), distance and normal of the pad in the camera frame, statuses,
diagnostics and 1-sigma uncertainties (columns in docs/cli.md). A log that carries its calibration and reference needs no
flags. A flight recording (rosbag2 directory, .mcap, .db3 or ROS 1 .bag with camera
images) is tracked first, like a video: it needs --reference (with the pad's image)
and brings its own calibration (--calib overrides it); t_s is the image's header.stamp
and frame its 0-based index on the image topic in stamp order. A frame whose image
cannot be decoded is a row with the status image_decode_failed. Photos (an image, a
folder of images, a quoted glob, EuRoC cam0/) are tracked the same way, in name order,
timed by data.csv, nanosecond names, a TUM rgb.txt or --fps (see vislog track --help);
without times t_s is the frame number and velocities have the status time_unknown.
--ros2 writes -o DIR as
a rosbag2 directory (MCAP storage) with /vislog/estimate/pose (PoseStamped, frame
pad_enu) and /vislog/estimate/twist (TwistStamped, FLU body). Exit codes: 0 ok, 1 bad
input, 2 usage, 3 truncated input (every complete frame is still estimated).

Examples:

\b
  vislog estimate sample_data/landing.mcap
  vislog estimate tracks.csv --calib camera.yaml --reference reference.yaml -o est.parquet
  cat run.mcap | vislog estimate - --format jsonl | head
  vislog estimate run.mcap --robust -o run_est.mcap
  vislog estimate run.mcap --velocity-method planar -o est_paper.csv
  vislog estimate flight_bag/ --reference pad.yaml -o est.csv
  vislog estimate flight.bag --reference pad.yaml --image-topic /cam/image_raw/compressed
  vislog estimate flight_bag/ --reference pad.yaml --ros2 -o est_bag
  vislog estimate sample_data/landing.mcap --smooth -o est_smooth.csv
  vislog estimate mav0/cam0 --calib camera.yaml --reference pad.yaml -o est.csv
  vislog estimate 'photos/*.jpg' --fps 10 --calib camera.yaml --reference pad.yaml
  vislog estimate sample_data/landing.mcap --noise-px 2 -o est.csv
"""


def register(app: typer.Typer) -> None:
    """Add ``vislog estimate`` to ``app``."""

    @app.command("estimate", help=HELP)
    def estimate_command(
        log: Annotated[
            str,
            typer.Argument(
                metavar="LOG",
                help="Track log: MCAP or CSV (told apart by content), a video, a flight "
                "recording (rosbag2 directory, .mcap, .db3, ROS 1 .bag with camera images), "
                "photos (an image, a folder of images, a quoted glob 'frames/*.png', EuRoC "
                "cam0/), or - for stdin.",
            ),
        ],
        calib: Annotated[
            str | None,
            typer.Option(
                "--calib",
                metavar="FILE",
                help="Camera calibration (ROS/OpenCV YAML or XML, Kalibr). Default: from the log "
                "(a recording's CameraInfo).",
            ),
        ] = None,
        image_topic: ImageTopicOption = None,
        calib_topic: CalibTopicOption = None,
        reference: Annotated[
            str | None,
            typer.Option(
                "--reference",
                metavar="FILE",
                help="Reference YAML (distance_m, normal_c0, features). Default: from the log.",
            ),
        ] = None,
        out: Annotated[
            str | None,
            output_option(
                "Output file (.csv, .parquet/.pq, .jsonl/.ndjson, .mcap; another extension is "
                "a usage error); default stdout. With --ros2: the rosbag2 directory to create.",
            ),
        ] = None,
        ros2: Annotated[
            bool,
            typer.Option(
                "--ros2",
                help="Write -o DIR as a rosbag2 (MCAP storage): geometry_msgs PoseStamped and "
                "TwistStamped in ENU/FLU (REP-103), for ros2 bag play and Foxglove.",
            ),
        ] = False,
        fmt: Annotated[
            str | None,
            format_option(
                FORMATS,
                "Output format (default: from OUT's extension, else csv); it must agree with "
                "OUT's extension.",
            ),
        ] = None,
        no_refine: Annotated[
            bool,
            typer.Option(
                "--no-refine",
                help="The paper's linear algorithm only (no Gauss-Newton refinement).",
            ),
        ] = False,
        robust: Annotated[
            bool,
            typer.Option("--robust", help="Reject outlier tracks by RANSAC on the homography."),
        ] = False,
        robust_threshold_px: Annotated[
            float,
            typer.Option(
                "--robust-threshold-px",
                metavar="PX",
                help="RANSAC inlier threshold on the transfer error in the current image, px "
                "(at least 3*sqrt(2) times the image noise; it adapts upward to the measured noise).",
            ),
        ] = 8.0,
        velocity_method: Annotated[
            str,
            typer.Option(
                "--velocity-method",
                metavar="pose-aided|planar|eight-point",
                help="Differential estimator for v and omega: pose-aided (default; eq. 6 solved "
                "for v and omega at the frame's pose), planar (the paper's B route) or "
                "eight-point.",
            ),
        ] = "pose-aided",
        noise_px: NoiseOption = None,
        flow_noise_pxps: FlowNoiseOption = None,
        seed: Annotated[
            int, typer.Option("--seed", metavar="N", help="Seed of the RANSAC sampler (--robust).")
        ] = 0,
        workers: Annotated[
            int | None,
            workers_option(
                "Threads estimating chunks of frames (default: all cores; results are identical)."
            ),
        ] = None,
        progress: ProgressOption = None,
        smooth: SmoothOption = False,
        smooth_accel_std: SmoothAccelOption = None,
        smooth_gyro_std: SmoothGyroOption = None,
        smooth_max_bridge_s: SmoothBridgeOption = 0.5,
        fps: FpsOption = None,
    ) -> None:
        with error_gate():
            code = run_estimate(
                log, calib=calib, reference=reference, out=out, fmt=fmt, refine=not no_refine,
                robust=robust, robust_threshold_px=robust_threshold_px,
                velocity_method=velocity_method, seed=seed, workers=workers, progress=progress,
                image_topic=image_topic, calib_topic=calib_topic, ros2=ros2, smooth=smooth,
                smooth_accel_std=smooth_accel_std, smooth_gyro_std=smooth_gyro_std,
                smooth_max_bridge_s=smooth_max_bridge_s, fps=fps, noise_px=noise_px,
                flow_noise_pxps=flow_noise_pxps,
            )  # fmt: skip
        if code:
            raise typer.Exit(code=code)
