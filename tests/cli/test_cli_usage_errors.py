"""Usage errors found by typer/click (unknown option, missing argument or option, a bad
number, an unknown command) are printed in vislog's form for every command: one line
``vislog: error: ...`` and a hint line ``Try 'vislog CMD --help'.``, exit code 2, no usage
block, no ``Traceback``; ``--help`` is still click's help on stdout with exit 0.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from _cli import CliRunner

from vislog.cli.main import COMMANDS, app

EVALUATE = ("evaluate noise", "evaluate motion", "evaluate discrete")
ALL = [c for c in COMMANDS if c != "evaluate"] + list(EVALUATE)

#: (command, arguments, what the message names): a missing argument or required option, and
#: a value that is not a number, for each command that has one.
CASES = [
    *[(cmd, ["--no-such-option"], "--no-such-option") for cmd in ALL],
    ("estimate", [], "LOG"),
    ("info", [], "LOG"),
    ("export", ["in.mcap"], "--output"),
    ("report", ["est.csv"], "--truth"),
    ("track", [], "VIDEO"),
    ("pad", ["p.pdf", "--size-m", "0.5"], "--dictionary"),
    ("estimate", ["x.mcap", "--workers", "many"], "--workers"),
    ("track", ["v.mp4", "--max-features", "lots"], "--max-features"),
    ("simulate", ["-o", "x.mcap", "--seed", "x"], "--seed"),
    ("report", ["e.csv", "-t", "t.csv", "--t-offset", "soon"], "--t-offset"),
    ("pad", ["p.pdf", "--dictionary", "4x4_50", "--size-m", "0.5", "--dpi", "abc"], "--dpi"),
    *[(cmd, ["--trials", "x"], "--trials") for cmd in EVALUATE],
    *[(cmd, ["--trials", "0"], "--trials") for cmd in EVALUATE],
    ("evaluate", ["nois"], "nois"),
    ("", ["bogus"], "bogus"),
]


def _check(code: int, stderr: str, cmd: str, needle: str) -> None:
    assert code == 2, stderr
    assert "Traceback" not in stderr and "Usage:" not in stderr, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 2, stderr
    assert lines[0].startswith("vislog: error: ") and needle in lines[0], stderr
    where = " ".join(["vislog", *cmd.split()])
    assert lines[1] == f"Try '{where} --help'.", stderr


@pytest.mark.parametrize(("cmd", "args", "needle"), CASES, ids=lambda v: str(v))
def test_usage_error_in_vislog_form(cmd: str, args: list[str], needle: str) -> None:
    res = CliRunner().invoke(app, [*cmd.split(), *args])
    _check(res.exit_code, res.stderr, cmd, needle)
    assert res.stdout == ""


@pytest.mark.parametrize(
    ("cmd", "args", "needle"),
    [
        ("estimate", ["--no-such-option"], "--no-such-option"),
        ("pad", ["p.pdf", "--size-m", "0.5"], "--dictionary"),
        *CASES[-3:],
    ],
    ids=lambda v: str(v),
)
def test_usage_error_through_the_real_entry_point(cmd: str, args: list[str], needle: str) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *cmd.split(), *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    _check(res.returncode, res.stderr, cmd, needle)


@pytest.mark.parametrize("cmd", ["", *ALL, "evaluate"])
def test_help_is_clicks_help(cmd: str) -> None:
    res = CliRunner().invoke(app, [*cmd.split(), "--help"])
    assert res.exit_code == 0 and res.stderr == "", res.stderr
    assert res.stdout.startswith("Usage: ") and "--help" in res.stdout
