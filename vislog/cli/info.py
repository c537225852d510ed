"""``vislog info LOG``: what a log holds (topics, counts, duration, truncation)."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from vislog.cli._common import (
    CalibTopicOption,
    ImageTopicOption,
    TruthFrameOption,
    TruthTopicOption,
    error_gate,
    warn,
)


def _fmt_s(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def format_info(info: dict[str, Any]) -> str:
    """Human-readable summary of :func:`vislog.io.logs.mcap.log_info`'s dict."""
    yes = {True: "yes", False: "no"}
    lines = [
        f"file:        {info['file']} ({info['size_bytes']} bytes)",
        f"profile:     {info['profile'] or '(none)'}   library: {info['library'] or '(unknown)'}",
        f"truncated:   {yes[bool(info['truncated'])]}",
        f"messages:    {info['message_count']}",
        f"time:        {_fmt_s(info['start_s'])} .. {_fmt_s(info['end_s'])} s "
        f"(duration {_fmt_s(info['duration_s'])} s)",
        f"tracks:      {info['frames_with_tracks']} frames with tracks, "
        f"{info['observations']} observations",
        f"calibration: {yes[info['has_calibration']]}   reference: {yes[info['has_reference']]}"
        f"   truth: {yes[info['has_truth']]}   estimates: {yes[info['has_estimates']]}",
        "topics:",
    ]
    width = max([len(t["topic"]) for t in info["topics"]] + [5])
    for t in info["topics"]:
        lines.append(
            f"  {t['topic']:<{width}}  {t['messages']:>8}  {t['schema'] or '(no schema)'}"
            f" [{t['message_encoding']}]"
        )
    if not info["topics"]:
        lines.append("  (none)")
    for a in info["attachments"]:
        lines.append(f"attachment:  {a['name']} ({a['media_type']}, {a['size_bytes']} bytes)")
    for name, values in info["metadata"].items():
        kv = ", ".join(f"{k}={v}" for k, v in values.items())
        lines.append(f"metadata:    {name}: {kv}")
    return "\n".join(lines)


def _is_recording(log: str) -> bool:
    """Whether ``log`` is a flight recording (a bag) rather than an MCAP log or stdin."""
    from pathlib import Path

    from vislog.errors import InputError
    from vislog.io.recording import is_recording

    if log == "-":
        return False
    try:
        return is_recording(Path(log))
    except (OSError, InputError):
        return False  # the MCAP reader reports it


_TOPIC_FLAGS = ("--image-topic", "--calib-topic", "--truth-topic", "--truth-frame")


def run_recording_info(
    path: str,
    *,
    as_json: bool = False,
    image_topic: str | None = None,
    calib_topic: str | None = None,
    truth_topic: str | None = None,
    truth_frame: str | None = None,
) -> int:
    """Print the summary of a flight recording (``vislog info REC``).

    Text: :meth:`vislog.io.recording.Recording.summary`; JSON:
    :meth:`~vislog.io.recording.Recording.describe`. The recording's notes go to stderr as
    warnings. Reads the index (or, for a file without one, every record once), not the images.

    Returns
    -------
    int
        0, or :data:`vislog.errors.EXIT_TRUNCATED` for a truncated or damaged recording.
    """
    import orjson

    from vislog.errors import EXIT_TRUNCATED
    from vislog.io.recording import open_recording

    with open_recording(
        path,
        image_topic=image_topic,
        calib_topic=calib_topic,
        truth_topic=truth_topic,
        truth_frame=truth_frame,
    ) as rec:
        if as_json:
            text = orjson.dumps(rec.describe(), option=orjson.OPT_INDENT_2).decode()
        else:
            text = rec.summary()
        typer.echo(text)
        for n in rec.notes:
            warn(n)
        if rec.truncated:
            warn(f"{rec.path} is truncated or damaged; the summary covers what was readable")
            return EXIT_TRUNCATED
    return 0


def run_info(log: str, *, as_json: bool = False) -> int:
    """Print the summary of an MCAP log on stdout (the body of ``vislog info``).

    Parameters
    ----------
    log : str
        Path of an MCAP log, or ``"-"`` for stdin.
    as_json : bool
        Print the summary as indented JSON instead of text.

    Returns
    -------
    int
        The exit code: 0, or :data:`vislog.errors.EXIT_TRUNCATED` for a truncated or damaged
        log (summarised as far as it is readable, with a warning on stderr). An unreadable input
        raises :class:`vislog.errors.InputError`.
    """
    import orjson

    from vislog.errors import EXIT_TRUNCATED
    from vislog.io.logs.mcap import log_info

    info = log_info(log)
    typer.echo(
        orjson.dumps(info, option=orjson.OPT_INDENT_2).decode() if as_json else format_info(info)
    )
    for w in info["warnings"]:
        warn(w)
    if info["truncated"]:
        warn(f"{info['file']} is truncated or damaged; the summary covers what was readable")
        return EXIT_TRUNCATED
    return 0


def register(app: typer.Typer) -> None:
    """Add ``vislog info`` to ``app``."""

    @app.command("info")
    def info_command(
        log: Annotated[
            str,
            typer.Argument(
                metavar="LOG",
                help="MCAP log, flight recording (rosbag2 directory, .mcap, .db3, ROS 1 .bag), or - for stdin.",
            ),
        ],
        as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
        image_topic: ImageTopicOption = None,
        calib_topic: CalibTopicOption = None,
        truth_topic: TruthTopicOption = None,
        truth_frame: TruthFrameOption = None,
    ) -> None:
        """Summarise an MCAP log: topics, schemas, message counts, duration, frames with
        tracks, and whether calibration, reference and truth are present.

        A flight recording (rosbag2 directory, ROS 1 .bag, .db3, MCAP of camera images) is
        summarised as topics, types, counts, rates and duration, and which topics vislog will
        use for images, calibration and truth, and why; the topic flags show the choice they
        make. A truncated or damaged input is still summarised (every complete message
        counts); the command then prints a warning on stderr and exits with 3.

        Examples:

        \b
          vislog info run.mcap
          vislog info run.mcap --json | jq .frames_with_tracks
          cat run.mcap | vislog info -
          vislog info flight_bag/
          vislog info flight.bag --truth-frame base_link --json | jq .uses
        """
        with error_gate():
            from vislog.errors import UsageError

            flags = (image_topic, calib_topic, truth_topic, truth_frame)
            if _is_recording(log):
                code = run_recording_info(
                    log,
                    as_json=as_json,
                    image_topic=image_topic,
                    calib_topic=calib_topic,
                    truth_topic=truth_topic,
                    truth_frame=truth_frame,
                )
            else:
                given = [f for f, v in zip(_TOPIC_FLAGS, flags, strict=True) if v is not None]
                if given:
                    raise UsageError(
                        f"{', '.join(given)} apply to a recording (bag); {log} is an MCAP log"
                    )
                code = run_info(log, as_json=as_json)
        if code:
            raise typer.Exit(code=code)
