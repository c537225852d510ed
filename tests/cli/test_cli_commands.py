"""Every command documented in docs/cli.md is registered, and a missing module is an error."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import typer

from vislog.cli.main import COMMANDS, app

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def _documented() -> dict[str, set[str]]:
    """``{command: {subcommands}}`` from the first column of the Commands table of docs/cli.md."""
    text = DOCS.read_text(encoding="utf-8")
    table = text.split("## Commands", 1)[1].split("\n## ", 1)[0]
    out: dict[str, set[str]] = {}
    for cell in re.findall(r"^\| `vislog ([^`]+)` \|", table, flags=re.MULTILINE):
        words = cell.split()
        subs = set(words[1].split("\\|")) if len(words) > 1 and "\\|" in words[1] else set()
        out[words[0]] = subs
    return out


def _registered() -> dict[str, set[str]]:
    root = typer.main.get_command(app)
    commands = getattr(root, "commands", {})
    return {name: set(getattr(cmd, "commands", {})) for name, cmd in commands.items()}


def test_every_documented_command_is_registered() -> None:
    documented = _documented()
    registered = _registered()
    # The table lists the ten commands; a parse that finds fewer would make this test vacuous.
    assert set(documented) == {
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
    }
    assert set(registered) == set(documented) == set(COMMANDS)
    assert documented["evaluate"] == {"noise", "motion", "discrete"}
    for name, subs in documented.items():
        assert subs <= registered[name], f"vislog {name}: documented {subs}, has {registered[name]}"


def test_every_registered_command_has_help() -> None:
    from typer.testing import CliRunner

    for name in COMMANDS:
        res = CliRunner().invoke(app, [name, "--help"])
        assert res.exit_code == 0, (name, res.output)
        assert f"vislog {name}" in res.output


def test_a_missing_command_module_fails_the_start_instead_of_dropping_the_command() -> None:
    # Block vislog.cli.info as if it had been renamed: importing the app must fail loudly.
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name == 'vislog.cli.info':\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "        return None\n"
        "sys.meta_path.insert(0, Block())\n"
        "import vislog.cli.main\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode != 0
    assert "ModuleNotFoundError" in res.stderr and "vislog.cli.info" in res.stderr
