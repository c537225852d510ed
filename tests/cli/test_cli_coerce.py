"""The pydantic-free coercion of plain options (vislog.cli._coerce) against typer's own.

typer's adapter (``typer._coercion.build_runtime_param``, pydantic inside) is the oracle: every
plain parameter of every ``vislog`` command gives the same value, of the same type, or the same
error message, on typed values that are valid, unusual or invalid.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import typer
from typer._coercion import build_runtime_param

from vislog.cli._coerce import install, plain_coercer
from vislog.cli.main import app

VALUES = [
    None, "", "0", "1", "-1", "+7", "007", "42", "123456789012345678", "1234567890123456789",
    " 1", "1 ", "1_000", "1.0", "1.5", "-2.25", ".5", "5.", "1e3", "1E-7", "2.5e+300", "1e400",
    "-1e400", "inf", "-inf", "nan", "NaN", "abc", "1e", "--", "-", "\u0661", "x.mcap", "a b/c",
    0, 1, 2.5, True, False,
]  # fmt: skip


def _outcome(rt: Any, value: Any, param: Any, ctx: Any) -> tuple[str, Any, str]:
    try:
        out = rt.coerce(value, param=param, ctx=ctx)
    except Exception as err:  # typer.BadParameter and anything else: compare the words
        return ("error", type(err).__name__, str(err))
    return ("value", repr(out), type(out).__name__)  # repr: NaN equals NaN


def _plain_params() -> list[tuple[str, Any, Any]]:
    found = []

    def walk(cmd: Any, path: str) -> None:
        for p in cmd.params:
            if plain_coercer(p) is not None:
                found.append((f"{path} {p.name}", cmd, p))
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, f"{path} {name}")

    walk(typer.main.get_command(app), "vislog")
    return found


PLAIN = _plain_params()


def test_most_parameters_of_the_commands_are_plain() -> None:
    """Covers the simulate command's every option, and numbers with a lower bound."""
    names = {name for name, _, _ in PLAIN}
    assert {"vislog simulate seed", "vislog simulate noise_px", "vislog simulate out"} <= names
    assert {"vislog simulate scenario", "vislog simulate csv_dir", "vislog estimate workers"} <= (
        names
    )
    assert len(PLAIN) > 100


@pytest.mark.parametrize(("name", "cmd", "param"), PLAIN, ids=[n for n, _, _ in PLAIN])
def test_plain_coercion_equals_typers(name: str, cmd: Any, param: Any, tmp_path: Path) -> None:
    ctx = typer.Context(cmd, info_name=name.split()[-1])
    fast, oracle = plain_coercer(param), build_runtime_param(param.type_descriptor)
    a_file = tmp_path / "a file.csv"
    a_file.write_text("x\n")
    for value in [*VALUES, str(a_file), str(tmp_path), str(tmp_path / "missing.yaml")]:
        got, want = _outcome(fast, value, param, ctx), _outcome(oracle, value, param, ctx)
        assert got == want, (name, value)


def test_install_covers_parameters_and_the_help_option() -> None:
    """After install, a context's --help option and the command's plain options carry the
    plain coercer; list options keep typer's (none set before parsing)."""
    cmd = typer.main.get_command(app)
    install(cmd)
    sim = cmd.commands["simulate"]
    ctx = sim.context_class(sim, info_name="simulate")
    help_opt = sim.get_help_option(ctx)
    assert help_opt is not None
    assert type(help_opt._runtime_param).__name__ == "_Plain"
    assert all(type(p._runtime_param).__name__ == "_Plain" for p in sim.params)
    report = cmd.commands["report"]
    lists = [p for p in report.params if p.name in ("estimates", "fail_above")]
    assert lists
    assert all(p._runtime_param is None for p in lists)


#: What a simulate run from the defaults does not use: typer's pydantic coercion, numpy.ma
#: (numpy 2's ``unique`` imports it), the offline smoother, thread pools, a TOML reader.
UNUSED = ("pydantic", "numpy.ma", "vislog.fusion", "concurrent.futures", "tomllib")


def test_a_simulate_run_imports_no_pydantic(tmp_path: Path) -> None:
    """The whole command (a 0.2 s flight) runs without importing pydantic or the other modules
    it does not use; a bad number still gets typer's own message (through the adapter, built
    then)."""
    code = (
        "import sys\n"
        "from vislog.cli.main import app\n"
        "try:\n"
        "    app(sys.argv[1:])\n"
        "except SystemExit as e:\n"
        "    print(e.code, 'pydantic' in sys.modules)\n"
        f"    print(*[m for m in {UNUSED!r} if m in sys.modules])\n"
    )
    out = tmp_path / "a.mcap"
    args = ["simulate", "-o", str(out), "--seed", "1", "--noise-px", "2", "--duration", "0.2"]
    run = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=False
    )
    assert run.stdout.split() == ["0", "False"], (run.stdout, run.stderr)
    assert out.stat().st_size > 0
    bad = subprocess.run(
        [sys.executable, "-c", code, "simulate", "-o", str(out), "--seed", "x1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.stdout.split()[:2] == ["2", "True"]
    assert "Invalid value for '--seed': Input should be a valid integer" in bad.stderr
