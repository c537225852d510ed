"""``vislog export``: MCAP log -> CSV/YAML/TUM files, or CSV tracks (+ calibration, reference) -> MCAP."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from vislog.cli._common import (
    CalibTopicOption,
    ImageTopicOption,
    TruthFrameOption,
    TruthTopicOption,
    echo_err,
    error_gate,
    output_format,
    output_option,
    warn,
)

if TYPE_CHECKING:
    import numpy as np

    from vislog.data import Trajectory

#: Columns of truth.csv / estimates.csv (pad frame w NED, body FRD, SI units).
TRAJECTORY_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "qw",
    "qx",
    "qy",
    "qz",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "wx_radps",
    "wy_radps",
    "wz_radps",
)


def trajectory_columns(traj: Trajectory) -> dict[str, np.ndarray]:
    """The truth.csv columns of a trajectory (NaN velocities when it has none)."""
    import numpy as np

    n = len(traj)
    v = traj.v_b if traj.v_b is not None else np.full((n, 3), np.nan)
    w = traj.omega_b if traj.omega_b is not None else np.full((n, 3), np.nan)
    data = np.column_stack([traj.p_w_b, traj.q_w_b, v, w])
    cols: dict[str, np.ndarray] = {"t_s": traj.t_ns / 1e9}
    for j, name in enumerate(TRAJECTORY_COLUMNS[1:]):
        cols[name] = np.ascontiguousarray(data[:, j])
    return cols


def _export_mcap(data: bytes, name: str, out_dir: Path) -> tuple[list[str], bool]:
    import numpy as np

    from vislog.errors import InputError
    from vislog.io.atomic import ensure_directory
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.config.reference import write_reference_yaml
    from vislog.io.logs.mcap import read_log
    from vislog.io.logs.tracks_csv import write_tracks_csv
    from vislog.io.poses.files import write_tum
    from vislog.io.tables import write_table

    log = read_log(data, require_tracks=False, name=name)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"output {out_dir} exists and is not a directory; give a directory")
    ensure_directory(out_dir, option="-o")
    written: list[str] = []
    if log.tracks is not None:
        write_tracks_csv(out_dir / "tracks.csv", log.tracks)
        written.append("tracks.csv")
    if log.camera is not None:
        write_camera_yaml(out_dir / "camera.yaml", log.camera)
        written.append("camera.yaml")
    if log.reference is not None:
        image = None
        if log.reference_image_png is not None:
            image = next(
                (a.name for a in log.attachments if a.data is log.reference_image_png),
                "pad_reference.png",
            )
            image = Path(image).name or "pad_reference.png"
            from vislog.io.atomic import atomic_output

            with atomic_output(out_dir / image) as fh:
                fh.write(log.reference_image_png)
            written.append(image)
        write_reference_yaml(out_dir / "reference.yaml", log.reference, image=image)
        written.append("reference.yaml")
    for traj, csv_name, tum_name in (
        (log.truth, "truth.csv", "truth.tum"),
        (log.estimates, "estimates.csv", "estimate.tum"),
    ):
        if traj is None:
            continue
        cols = trajectory_columns(traj)
        if csv_name == "estimates.csv" and log.estimate_status is not None:
            frames, pose_status, vel_status = log.estimate_status
            if frames.shape[0] == len(traj):
                cols = {"t_s": cols.pop("t_s"), "frame": frames, **cols}
                cols["pose_status"] = np.asarray(pose_status, dtype=object)
                cols["velocity_status"] = np.asarray(vel_status, dtype=object)
        write_table(out_dir / csv_name, cols, "csv")
        write_tum(out_dir / tum_name, traj.t_ns / 1e9, traj.p_w_b, traj.q_w_b)
        written += [csv_name, tum_name]
    if log.controls is not None:
        ctl = dict(log.controls)
        t_ns = ctl.pop("t_ns")
        write_table(out_dir / "controls.csv", {"t_s": t_ns / 1e9, **ctl}, "csv")
        written.append("controls.csv")
    for w in log.warnings:
        warn(w)
    return written, log.truncated


def _export_recording(
    path: Path, out_dir: Path, topics: dict[str, str | None]
) -> tuple[list[str], bool]:
    """camera.yaml, truth.csv and truth.tum of a flight recording (what it gives untracked).

    ``topics``: ``image_topic``, ``calib_topic``, ``truth_topic``, ``truth_frame`` as
    :func:`vislog.io.recording.open_recording` takes them. The files are those of an MCAP
    log's export: the calibration as ROS camera_info YAML, the truth in the pad frame (NED/FRD,
    converted from ENU/FLU) at its ``header.stamp``. Returns the names written and whether the
    recording was truncated; the recording's notes go to stderr.
    """
    from vislog.errors import InputError
    from vislog.io.atomic import ensure_directory
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.poses.files import write_tum
    from vislog.io.recording import open_recording
    from vislog.io.tables import write_table

    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"output {out_dir} exists and is not a directory; give a directory")
    written: list[str] = []
    with open_recording(path, **topics) as rec:
        try:
            camera = rec.camera() if rec.calib_topic is not None else None
            truth = rec.truth()
            ensure_directory(out_dir, option="-o")
            if camera is not None:
                write_camera_yaml(out_dir / "camera.yaml", camera)
                written.append("camera.yaml")
            if truth is not None:
                write_table(out_dir / "truth.csv", trajectory_columns(truth), "csv")
                write_tum(out_dir / "truth.tum", truth.t_ns / 1e9, truth.p_w_b, truth.q_w_b)
                written += ["truth.csv", "truth.tum"]
        finally:
            for n in rec.notes:
                warn(n)
        if camera is None:
            why = rec.choices()["calibration"]["reason"]
            warn(f"{path}: no camera.yaml: {why}")
        if truth is None:
            why = str(rec.choices()["truth"]["reason"]).removeprefix("none")
            warn(f"{path}: no truth.csv: no truth topic (PoseStamped, Odometry, PoseInFrame){why}")
        return written, rec.truncated


def _truth_trajectory(path: str) -> Trajectory:
    import numpy as np

    from vislog.data import Trajectory
    from vislog.io.poses.files import read_truth

    series = read_truth(path)
    t_ns = np.rint(np.asarray(series.t_s) * 1e9).astype(np.int64)
    return Trajectory(
        t_ns=t_ns, p_w_b=series.p_w_b, q_w_b=series.q_w_b, v_b=series.v_b, omega_b=series.omega_b
    )


def _tracks_to_mcap(
    data: bytes | Path,
    name: str,
    calib: str | None,
    reference: str | None,
    truth: str | None,
    out: str,
) -> None:
    from vislog import __version__
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.logs.mcap import write_log
    from vislog.io.logs.tracks_csv import count_nonfinite, read_tracks_csv

    tracks = read_tracks_csv(data, name=name)
    bad = count_nonfinite(tracks)
    if bad:
        warn(f"{name}: {bad} observations have NaN/inf coordinates (kept as NaN)")
    camera = load_calibration(calib) if calib else None
    ref = load_reference(reference) if reference else None
    if ref is not None and camera is not None:  # a pad-geometry reference gets its pixels
        ref = ref.with_pixels(camera)
    png = None
    if ref is not None and ref.image_path is not None:
        img = Path(ref.image_path)
        if img.suffix.lower() == ".png" and img.is_file():
            png = img.read_bytes()
        else:
            warn(f"reference image {img} is not a readable .png file; not attached")
    traj = _truth_trajectory(truth) if truth else None
    write_log(
        out,
        tracks=tracks,
        camera=camera,
        reference=ref,
        truth=traj,
        reference_image_png=png,
        metadata={"vislog": {"version": __version__, "command": "export", "source": name}},
    )


def _run_recording_export(path: Path, name: str, output: str, topics: dict[str, str | None]) -> int:
    """``vislog export REC -o DIR``: the files, the note on tracks, exit 3 when truncated."""
    from vislog.errors import EXIT_OK, EXIT_TRUNCATED

    written, truncated = _export_recording(path, Path(output), topics)
    typer.echo(f"wrote {', '.join(written) or 'nothing'} to {output}", err=True)
    echo_err(
        f"vislog: {name} holds camera images, not feature tracks: track them with "
        f"`vislog track {name} --reference REF.yaml` (or estimate directly with "
        "`vislog estimate ... --reference REF.yaml`)"
    )
    if truncated:
        warn(f"{name} is truncated or damaged; exported every complete message")
        return EXIT_TRUNCATED
    return EXIT_OK


def _check_recording_options(
    name: str, output: str, calib: str | None, reference: str | None, truth: str | None
) -> None:
    from vislog.errors import UsageError

    given = [
        o for o, v in (("--calib", calib), ("--reference", reference), ("--truth", truth)) if v
    ]
    if given:
        raise UsageError(f"{', '.join(given)} apply to tracks CSV input; {name} is a recording")
    if output == "-":
        raise UsageError("a recording exports to a directory; give -o DIR")


def run_export(
    source: str,
    *,
    output: str,
    calib: str | None = None,
    reference: str | None = None,
    truth: str | None = None,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    truth_topic: str | None = None,
    truth_frame: str | None = None,
) -> int:
    """Run ``vislog export`` (the arguments are its options); returns the exit code (0, or 3 for
    a truncated or damaged input, of which every complete message was exported).

    Raises
    ------
    UsageError
        Options that do not apply to the input's kind, or an output of the wrong kind.
    InputError, ConfigError
        Bad input, calibration, reference or truth files.
    """
    from vislog.errors import EXIT_OK, EXIT_TRUNCATED, UsageError
    from vislog.io.inputs import INPUT, InputKind, open_input

    opened = open_input(source, wording=INPUT)
    name = opened.name
    topics = {
        "image_topic": image_topic,
        "calib_topic": calib_topic,
        "truth_topic": truth_topic,
        "truth_frame": truth_frame,
    }
    given_topics = ["--" + k.replace("_", "-") for k, v in topics.items() if v is not None]
    if given_topics and opened.kind is not InputKind.RECORDING:
        raise UsageError(f"{', '.join(given_topics)} apply to a recording (bag); {name} is not one")
    if opened.kind is InputKind.RECORDING:
        _check_recording_options(name, output, calib, reference, truth)
        assert opened.path is not None
        return _run_recording_export(opened.path, name, output, topics)
    if opened.kind is InputKind.MCAP:
        given = [
            o for o, v in (("--calib", calib), ("--reference", reference), ("--truth", truth)) if v
        ]
        if given:
            raise UsageError(f"{', '.join(given)} apply to tracks CSV input; {name} is an MCAP log")
        if output == "-":
            raise UsageError("MCAP input exports to a directory; give -o DIR")
        written, truncated = _export_mcap(opened.content(), name, Path(output))
        typer.echo(f"wrote {', '.join(written) or 'nothing'} to {output}", err=True)
        if truncated:
            warn(f"{name} is truncated or damaged; exported every complete message")
            return EXIT_TRUNCATED
        return EXIT_OK
    if Path(output).is_dir():
        raise UsageError(f"tracks CSV input exports to an MCAP file; {output} is a directory")
    output_format(output, None, {".mcap": "mcap"}, default="mcap")  # another extension: exit 2
    _tracks_to_mcap(opened.source(), name, calib, reference, truth, output)
    parts = ["tracks", *(n for n, v in (("camera", calib), ("reference", reference),
                                        ("truth", truth)) if v)]  # fmt: skip
    where = "stdout" if output == "-" else output
    echo_err(f"vislog export: wrote {where} (MCAP log: {', '.join(parts)})")
    return EXIT_OK


def register(app: typer.Typer) -> None:
    """Add ``vislog export`` to ``app``."""

    @app.command("export")
    def export_command(
        source: Annotated[
            str,
            typer.Argument(metavar="INPUT", help="An MCAP log, or a tracks CSV (- reads stdin)."),
        ],
        output: Annotated[
            str,
            output_option(
                "MCAP input: the output directory (created). CSV input: the .mcap file "
                "(- for stdout).",
            ),
        ],
        calib: Annotated[
            str | None,
            typer.Option(
                "--calib",
                metavar="FILE",
                help="Camera calibration for CSV input (ROS/OpenCV/Kalibr/Foxglove).",
            ),
        ] = None,
        reference: Annotated[
            str | None,
            typer.Option(
                "--reference",
                metavar="FILE",
                help="reference.yaml for CSV input (its PNG image is attached).",
            ),
        ] = None,
        truth: Annotated[
            str | None,
            typer.Option(
                "--truth",
                metavar="FILE",
                help="Ground truth for CSV input: truth.csv (or TUM) columns.",
            ),
        ] = None,
        image_topic: ImageTopicOption = None,
        calib_topic: CalibTopicOption = None,
        truth_topic: TruthTopicOption = None,
        truth_frame: TruthFrameOption = None,
    ) -> None:
        """Convert between MCAP logs and plain files.

        MCAP -> DIR writes tracks.csv, camera.yaml, reference.yaml (+ its PNG image),
        truth.csv and truth.tum, estimates.csv and estimate.tum, controls.csv, for whatever
        the log holds. A flight recording (rosbag2 directory, .bag, .db3, MCAP of images)
        -> DIR writes camera.yaml (its CameraInfo) and truth.csv, truth.tum (its truth topic
        in NED/FRD), chosen as --image-topic, --calib-topic, --truth-topic, --truth-frame say;
        its tracks come from `vislog track REC --reference ...`. Tracks CSV -> MCAP builds a
        log from tracks.csv with --calib, --reference and --truth. A truncated input is
        exported as far as it goes, with a warning and exit code 3. Formats:
        docs/log-format.md.

        Examples:

        \b
          vislog export run.mcap -o run_files/
          vislog export tracks.csv --calib cam.yaml --reference ref.yaml -o run.mcap
          vislog export tracks.csv --calib cam.yaml --truth truth.csv -o - | vislog info -
          vislog export flight_bag/ -o flight_files/
          vislog export flight.bag --truth-frame base_link -o flight_files/
        """
        with error_gate():
            code = run_export(
                source, output=output, calib=calib, reference=reference, truth=truth,
                image_topic=image_topic, calib_topic=calib_topic, truth_topic=truth_topic,
                truth_frame=truth_frame,
            )  # fmt: skip
        if code:
            raise typer.Exit(code=code)
