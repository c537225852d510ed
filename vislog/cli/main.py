"""Entry point of the ``vislog`` command.

Only typer is imported at start-up; each command imports numpy, OpenCV, mcap or matplotlib
inside its body, so ``vislog --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

try:  # typer vendors click (typer._click) since 0.2x; older releases use click itself
    from typer._click import exceptions as _click_errors
except ImportError:  # pragma: no cover
    from click import exceptions as _click_errors  # type: ignore[no-redef]

from vislog import __version__
from vislog.cli._coerce import install as install_plain_coercers

# OpenCV and its FFmpeg backend print their own log lines on stderr (codec probing, damaged
# frames); vislog reports what matters in its own words. Read by OpenCV when it is imported (in
# a command's body, after this); a user may still set them to debug.
os.environ.setdefault("OPENCV_LOG_LEVEL", "OFF")
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET


def _command_path(ctx: Any) -> str:
    """``vislog CMD [SUB]`` of the context a usage error came from (whatever the program name
    was: ``python -m vislog``, a test runner)."""
    names: list[str] = []
    while ctx is not None and ctx.parent is not None:
        names.append(ctx.info_name or "")
        ctx = ctx.parent
    return " ".join(["vislog", *reversed(names)])


def _stderr_capture(args: Any) -> Any:
    """:func:`vislog.cli._stderr.native_stderr` around a command; nothing around a request for
    help or the version (bare ``vislog``, ``--help``, ``--version``), where no C library runs:
    the help path then imports neither the capture nor the temporary-file module."""
    argv = sys.argv[1:] if args is None else [str(a) for a in args]
    if not argv or "--help" in argv or "--version" in argv:
        return contextlib.nullcontext()
    from vislog.cli._stderr import native_stderr

    return native_stderr()


class VislogGroup(TyperGroup):
    """The root group: click's own errors (unknown option, missing argument, bad choice or
    number) are printed in vislog's ``vislog: error: ...`` form (one line, then a hint line
    ``Try 'vislog CMD --help'.``), exit code 2 kept; ``--help`` output is click's, unchanged."""

    def main(  # type: ignore[override]
        self, args: Any = None, prog_name: str | None = None, **kwargs: Any
    ) -> Any:
        install_plain_coercers(self)  # no pydantic for plain values (vislog.cli._coerce)
        if not kwargs.pop("standalone_mode", True):
            return super().main(args, prog_name, standalone_mode=False, **kwargs)
        try:
            with _stderr_capture(args):  # libjpeg's raw lines: counted, one warning
                rv = super().main(args, prog_name, standalone_mode=False, **kwargs)
        except _click_errors.UsageError as err:
            if type(err).__name__ == "NoArgsIsHelpError":  # bare `vislog`: the help, as click
                err.show()
                sys.exit(err.exit_code)
            message = " ".join(err.format_message().split())
            where = _command_path(err.ctx)
            sys.stderr.write(f"vislog: error: {message}\nTry '{where} --help'.\n")
            sys.exit(err.exit_code)
        except _click_errors.ClickException as err:
            sys.stderr.write(f"vislog: error: {' '.join(err.format_message().split())}\n")
            sys.exit(err.exit_code)
        except typer.Abort:
            sys.stderr.write("vislog: interrupted\n")
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(
    cls=VislogGroup,
    name="vislog",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help=(
        "Vision-guided landing research, offline (Shakernia, Ma, Koo, Sastry, CDC 1999).\n\n"
        "Data goes to stdout, messages to stderr. Exit codes: 0 ok, 1 bad input, 2 usage, "
        "3 finished from a truncated or damaged input, 4 a --fail-above threshold was breached."
        "\n\nExamples:\n\n\b\n  vislog simulate -o run.mcap --csv-dir run/ --duration 12\n"
        "  vislog estimate run.mcap -o run/est.csv\n"
        "  vislog report run/est.csv --truth run/truth.csv -o run/report/\n"
        "  vislog COMMAND --help"
    ),
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"vislog {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_version_callback,
            is_eager=True,
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:
    """Vision-guided landing research, offline."""


#: Every ``vislog`` command, in the order of ``vislog --help`` (docs/cli.md documents each).
COMMANDS = (
    "estimate",
    "info",
    "export",
    "simulate",
    "report",
    "evaluate",
    "track",
    "pad",
    "campaign",
    "batch",
)


def _register() -> None:
    """Import each command module and add its command; a missing module is an error, not a
    silently absent command."""
    import importlib

    for name in COMMANDS:
        importlib.import_module(f"vislog.cli.{name}").register(app)


_register()


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
