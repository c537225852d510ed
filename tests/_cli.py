"""A typer ``CliRunner`` under which a traceback cannot go unnoticed.

typer's (click's) ``CliRunner.invoke`` catches every exception by default: the command "exits" 1,
the exception is kept in ``Result.exception`` and nothing reaches ``Result.stderr``. A check such
as ``"Traceback" not in res.stderr`` can then never fail. This runner passes
``catch_exceptions=False``: an exception that escapes a command (anything but ``SystemExit``,
which is how typer reports exit codes) is raised in the test and fails it, exactly where the real
``vislog`` would have printed a traceback.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import typer
from typer.testing import CliRunner as _TyperCliRunner
from typer.testing import Result


class CliRunner(_TyperCliRunner):
    """``typer.testing.CliRunner`` with ``catch_exceptions=False`` (uncaught errors fail tests)."""

    def invoke(
        self,
        app: typer.Typer,
        args: str | Sequence[str] | None = None,
        input: bytes | str | None = None,
        env: Mapping[str, str | None] | None = None,
        catch_exceptions: bool = False,
        color: bool = False,
        **extra: Any,
    ) -> Result:
        if catch_exceptions:
            raise ValueError("tests must not hide exceptions: use catch_exceptions=False")
        return super().invoke(
            app, args, input=input, env=env, catch_exceptions=False, color=color, **extra
        )


def app_with(*registers: Any) -> typer.Typer:
    """A ``typer`` app with the commands that each ``register(app)`` adds (a test's own
    ``vislog``, without the rest of the command tree)."""
    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """test app"""

    for register in registers:
        register(app)
    return app


def run_command(register: Any, command: str, *args: object) -> tuple[int, str]:
    """``(exit code, stderr)`` of ``vislog COMMAND ARGS...`` on an app of ``register`` alone
    (each argument as its ``str``)."""
    res = CliRunner().invoke(app_with(register), [command, *[str(a) for a in args]])
    return res.exit_code, res.stderr
