"""Entry point of the ``vislog`` command.

Only typer is imported at start-up; each command imports numpy, OpenCV, mcap or matplotlib
inside its body, so ``vislog --help`` stays fast.
"""

from __future__ import annotations

from typing import Annotated

import typer

from vislog import __version__

app = typer.Typer(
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
