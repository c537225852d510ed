"""Shared CLI plumbing: one error gate, stderr messages, and terminal-only progress bars.

Every command body runs inside :func:`error_gate`: a :class:`vislog.errors.VislogError` becomes
one line ``vislog: error: ...`` on stderr and its documented exit code, never a traceback.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from typing import Annotated, Any

import typer

from vislog.errors import EXIT_BAD_INPUT, VislogError


def echo_err(message: str) -> None:
    """Print one message line on stderr (no markup interpretation)."""
    sys.stderr.write(message.rstrip("\n") + "\n")
    sys.stderr.flush()


def warn(message: str) -> None:
    echo_err(f"vislog: warning: {message}")


@contextmanager
def error_gate() -> Iterator[None]:
    """Map user-facing errors to one stderr line and an exit code.

    Inside it, every output's missing parent directories are created (one rule for every
    command, docs/cli.md; removed again when the output is not written)."""
    from vislog.io.atomic import create_parents

    try:
        with create_parents():
            yield
    except VislogError as err:
        echo_err(f"vislog: error: {err}")
        raise typer.Exit(code=err.exit_code) from None
    except BrokenPipeError:
        # The reader of our stdout went away (e.g. `| head`): not an error of ours.
        with suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        raise typer.Exit(code=0) from None
    except KeyboardInterrupt:
        echo_err("vislog: interrupted")
        raise typer.Exit(code=130) from None
    except MemoryError:
        echo_err("vislog: error: out of memory; process the input in smaller pieces")
        raise typer.Exit(code=EXIT_BAD_INPUT) from None
    except OSError as err:
        # The last net under the readers' and writers' own errors: a file the OS refused
        # (a full disk, a read-only or vanished directory) is one line naming it, exit 1.
        echo_err(f"vislog: error: {os_error_message(err)}")
        raise typer.Exit(code=EXIT_BAD_INPUT) from None


def os_error_message(err: OSError) -> str:
    """``<path>: <reason>; <what to do>`` for an ``OSError`` that no reader or writer turned
    into a :class:`vislog.errors.VislogError` (docs/cli.md, "Errors")."""
    import errno

    reason = err.strerror or type(err).__name__
    where = f"{err.filename}: " if err.filename is not None else ""
    if err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        todo = "free some space or write elsewhere"
    elif err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        todo = "check the permissions or use another path"
    else:
        todo = "check the path"
    return f"{where}{reason}; {todo}"


def stderr_is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


#: The topic options of every command that reads a flight recording (estimate, track, info,
#: export, report): one spelling, metavar and meaning everywhere.
ImageTopicOption = Annotated[
    str | None,
    typer.Option(
        "--image-topic",
        metavar="TOPIC",
        help="Recordings: the image topic (needed when there are several).",
    ),
]
FpsOption = Annotated[
    float | None,
    typer.Option(
        "--fps",
        metavar="HZ",
        help="Photos: frame rate for images whose times neither their names (integer ns), a "
        "EuRoC data.csv nor a TUM rgb.txt give; without any, t_s is the frame number and "
        "velocities have the status time_unknown. E.g. --fps 20.",
    ),
]
NoiseOption = Annotated[
    float | None,
    typer.Option(
        "--noise-px",
        metavar="PX",
        help="Known image noise of the feature positions, px (std per axis): the pose "
        "covariances and the one-square rule use it. Default: estimated per frame from the "
        "residuals. Tracks with sigma_px keep their own.",
    ),
]
FlowNoiseOption = Annotated[
    float | None,
    typer.Option(
        "--flow-noise-pxps",
        metavar="PXPS",
        help="Known noise of the image velocities, px/s, for the velocity covariances. "
        "Default: estimated per frame from the residuals.",
    ),
]
CalibTopicOption = Annotated[
    str | None,
    typer.Option(
        "--calib-topic",
        metavar="TOPIC",
        help="Recordings: the CameraInfo topic (default: paired by ROS naming).",
    ),
]
TruthTopicOption = Annotated[
    str | None,
    typer.Option(
        "--truth-topic",
        metavar="TOPIC",
        help="Recordings: the truth topic (needed when there are several).",
    ),
]
TruthFrameOption = Annotated[
    str | None,
    typer.Option(
        "--truth-frame",
        metavar="FRAME",
        help="Recordings: the child frame whose /tf transforms are the truth.",
    ),
]

#: ``--progress/--no-progress`` of the commands with long work (estimate, track).
ProgressOption = Annotated[
    bool | None,
    typer.Option(
        "--progress/--no-progress",
        help="Progress bar on stderr (default: only on a terminal).",
    ),
]


# --- One command line: shared declarations of the output, workers and format flags.
#
# Placeholder (metavar) style, the same on every command (docs/cli.md, "Conventions"): a value is
# an UPPERCASE word that says what it is (FILE, DIR, OUT, N, S, PX, TOPIC, METRIC=VALUE), a
# choice lists its values separated by "|" (csv|parquet|jsonl). tests/cli/test_cli_flags.py
# walks the command tree and checks every option against these rules.


def output_option(help: str, *, metavar: str = "OUT") -> Any:
    """``-o/--output/--out``: every command that writes an output spells it so."""
    return typer.Option(
        "-o",
        "--output",
        "--out",
        metavar=metavar,
        help=help,
        show_default=False,
    )


def workers_option(help: str, *, min: int = 1) -> Any:
    """``--workers`` (alias ``--jobs``, ``-j``): the one name for parallelism."""
    return typer.Option("--workers", "--jobs", "-j", metavar="N", min=min, help=help)


def format_option(choices: tuple[str, ...], help: str) -> Any:
    """``-f/--format`` with its choices listed in ``--help``."""
    return typer.Option("-f", "--format", metavar="|".join(choices), help=help)


def output_format(
    out: str | os.PathLike[str] | None,
    fmt: str | None,
    extensions: Mapping[str, str],
    *,
    default: str = "csv",
    option: str = "-o",
) -> str:
    """The format of an output file: from ``--format`` and the file's extension, which must agree.

    Parameters
    ----------
    out : str or PathLike, optional
        The output name; ``None`` or ``-`` is stdout (``fmt`` or ``default``).
    fmt : str, optional
        ``--format`` as given (already one of the choices).
    extensions : Mapping[str, str]
        Known extensions (lower case, with the dot) -> format.
    default : str
        The format of stdout and of a name without an extension when ``fmt`` is not given.

    Raises
    ------
    vislog.errors.UsageError
        An extension vislog does not know (the message lists the known ones), or a ``--format``
        that contradicts the extension (exit 2).
    """
    from pathlib import PurePath

    from vislog.errors import UsageError

    if out is None or str(out) == "-":
        return fmt or default
    suffix = PurePath(str(out)).suffix.lower()
    known = ", ".join(sorted(extensions))
    if not suffix:
        return fmt or default
    by_ext = extensions.get(suffix)
    if by_ext is None:
        formats = ", ".join(dict.fromkeys(extensions.values()))
        raise UsageError(
            f"{option} {out}: unknown extension {suffix!r}; vislog writes {formats} "
            f"(extensions {known})"
        )
    if fmt is not None and fmt != by_ext:
        raise UsageError(
            f"{option} {out}: --format {fmt} contradicts the extension {suffix} ({by_ext}); "
            "drop --format or rename the file"
        )
    return by_ext
