"""One command line: the same flags mean the same on every command.

The rules (docs/cli.md, "Conventions") are checked by walking the click command tree that typer
builds (``typer.main.get_command``), so a command or option added later is held to them too.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import typer
from _cli import CliRunner

from vislog.cli.main import app
from vislog.evaluation.time_offset import suggest_time_offset

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap"
#: Commands that only read (print to stdout): no -o.
READ_ONLY = {"info"}
#: Placeholder style: an UPPERCASE word (FILE, DIR, N, METRIC=VALUE, FILE.mcap, MIN MAX) or a
#: choice list a|b|c (one entry may be an UPPERCASE placeholder: default|h|BOARD.yaml).
WORD = r"[A-Z][A-Z0-9_]*(?:=[A-Z][A-Z0-9_]*)?(?:\.[a-z0-9]+)?"
METAVAR = re.compile(rf"^{WORD}(?: {WORD})*$")
CHOICE = re.compile(rf"^(?:[a-z0-9-]+|{WORD})(?:\|(?:[a-z0-9-]+|{WORD}))+$")


def _commands() -> Iterator[tuple[str, Any]]:
    def walk(cmd: Any, path: list[str]) -> Iterator[tuple[str, Any]]:
        yield " ".join(path), cmd
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, [*path, name])

    yield from walk(typer.main.get_command(app), [])


COMMANDS = dict(_commands())
LEAVES = {n: c for n, c in COMMANDS.items() if not hasattr(c, "commands")}


def _options(cmd: Any) -> list[Any]:
    return [p for p in cmd.params if p.param_type_name == "option"]


def test_the_walk_sees_every_command() -> None:
    assert {"estimate", "track", "report", "export", "simulate", "info", "pad"} <= set(LEAVES)
    assert {"evaluate noise", "evaluate motion", "evaluate discrete"} <= set(LEAVES)


@pytest.mark.parametrize("name", sorted(LEAVES))
def test_flag_names_are_the_same_everywhere(name: str) -> None:
    cmd = LEAVES[name]
    opts = _options(cmd)
    out = [o for o in opts if "-o" in o.opts]
    if name.split()[0] in READ_ONLY:
        assert not out
    else:
        assert len(out) == 1 and {"-o", "--output", "--out"} <= set(out[0].opts), name
    for o in opts:
        names = set(o.opts)
        if names & {"--workers", "--jobs", "-j"}:
            assert {"--workers", "--jobs", "-j"} <= names, (name, o.opts)
        if "--format" in names:
            assert "-f" in names, (name, o.opts)
        assert not names & {"--jobs", "-j"} or "--workers" in names


@pytest.mark.parametrize("name", sorted(LEAVES))
def test_one_placeholder_style_and_choices_listed(name: str) -> None:
    for p in LEAVES[name].params:
        if getattr(p, "is_flag", False) or p.name == "help":
            continue
        mv = p.metavar
        assert mv is not None, f"{name} {p.opts}: no metavar (typer would print <type>)"
        assert METAVAR.match(mv) or CHOICE.match(mv), f"{name} {p.opts}: metavar {mv!r}"
        choices = p.type_descriptor.choices
        if choices is not None:  # an Enum / Literal: the metavar lists exactly its values
            assert mv.split("|") == [str(getattr(c, "value", c)) for c in choices]


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_examples_in_its_help(name: str) -> None:
    res = CliRunner().invoke(app, [*name.split(), "--help"])
    assert res.exit_code == 0
    text = res.stdout
    assert "Examples:" in text, name
    examples = text.split("Examples:", 1)[1]
    assert re.search(r"^\s+vislog " + re.escape(name), examples, re.M), name


def _invoke(*args: Any) -> tuple[int, str, str]:
    res = CliRunner().invoke(app, [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["-o", "est.json"], ["unknown extension '.json'", "csv, parquet, jsonl, mcap"]),
        (["-o", "est.xlsx"], ["unknown extension '.xlsx'", "csv, parquet, jsonl, mcap"]),
        (["-o", "est.csv", "--format", "parquet"], ["--format parquet contradicts", ".csv"]),
        (["-o", "est.parquet", "-f", "csv"], ["--format csv contradicts"]),
    ],
)
def test_estimate_output_extension_rule(
    tmp_path: Path, args: list[str], needles: list[str]
) -> None:
    args = [str(tmp_path / a) if a.startswith("est.") else a for a in args]
    code, out, err = _invoke("estimate", SAMPLE, *args)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: -o ")
    assert all(n in lines[0] for n in needles), lines[0]
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_extension_and_format_that_agree_write_that_format(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    code, _, err = _invoke("estimate", SAMPLE, "-o", tmp_path / "a" / "e.PQ", "-f", "parquet")
    assert code == 0, err
    assert pq.read_table(tmp_path / "a" / "e.PQ").num_rows > 0  # parents created, Parquet
    code, _, err = _invoke("estimate", SAMPLE, "-o", tmp_path / "e.jsonl", "--jobs", "1")
    assert code == 0, err
    assert json.loads((tmp_path / "e.jsonl").read_text().splitlines()[0])["frame"] == 0


def test_other_commands_refuse_unknown_extensions(tmp_path: Path) -> None:
    code, _, err = _invoke("track", tmp_path / "v.mp4", "-o", tmp_path / "t.txt")
    assert code == 2 and "unknown extension '.txt'" in err and "mcap, csv" in err
    code, _, err = _invoke("simulate", "-o", tmp_path / "run.json", "--duration", "0.1")
    assert code == 2 and "unknown extension '.json'" in err
    # export in both directions: says what it wrote; CSV -> MCAP needs .mcap
    code, _, err = _invoke("export", SAMPLE, "-o", tmp_path / "files")
    assert code == 0 and "wrote " in err and "tracks.csv" in err
    tracks = tmp_path / "files" / "tracks.csv"
    code, _, err = _invoke("export", tracks, "-o", tmp_path / "back.csv")
    assert code == 2 and "unknown extension '.csv'" in err and not (tmp_path / "back.csv").exists()
    code, _, err = _invoke("export", tracks, "--calib", tmp_path / "files" / "camera.yaml",
                           "-o", tmp_path / "new" / "back.mcap")  # fmt: skip
    assert code == 0 and f"wrote {tmp_path / 'new' / 'back.mcap'}" in err and "camera" in err
    assert (tmp_path / "new" / "back.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"


# --------------------------------------------------------------------------------------------
# report: --fail-above names, time offset


def _truth_and_estimates(tmp: Path, *, late_s: float, seed: int = 0) -> None:
    """Truth at 50 Hz along a curved descent; estimates at 20 Hz stamped ``late_s`` late."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0.0, 12.0, 0.02), 10)
    p = np.column_stack([3 * np.cos(0.5 * t), 2 * np.sin(0.7 * t), -(6.0 - 0.4 * t)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    cols = ["t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"]
    pd.DataFrame(np.column_stack([t, p, q]), columns=cols).to_csv(tmp / "truth.csv", index=False)
    k = np.arange(0, t.size, 5)
    pe = p[k] + rng.normal(scale=0.03, size=(k.size, 3))
    est = np.column_stack([t[k] + late_s, pe, q[k]])
    pd.DataFrame(est, columns=cols).to_csv(tmp / "est.csv", index=False)


def test_fail_above_takes_the_printed_names(tmp_path: Path) -> None:
    _truth_and_estimates(tmp_path, late_s=0.0)
    base = ("report", tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "-f", "json")
    code, out, _ = _invoke(*base)
    rmse = json.loads(out)["pos_err_m"]["rmse"]
    for name in ("pos_rmse_m", "pos_err_m.rmse"):
        assert _invoke(*base, "--fail-above", f"{name}={rmse * 0.9}")[0] == 4
        assert _invoke(*base, "--fail-above", f"{name}={rmse * 1.1}")[0] == 0
    code, _, err = _invoke(*base, "--fail-above", "pos_err_m.rmsee=0.1")
    assert code == 2 and "did you mean pos_err_m.rmse" in err
    assert len(err.strip().splitlines()) == 1 and err.count(",") < 10  # a few, not 170


@pytest.mark.parametrize("late_s", [0.5, -0.3])
def test_a_shifted_truth_time_base_is_detected(tmp_path: Path, late_s: float) -> None:
    _truth_and_estimates(tmp_path, late_s=late_s)
    code, _, err = _invoke(
        "report", tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "--t-max-diff", 1
    )
    assert code == 0
    m = re.search(r"warning: .*try --t-offset (-?[0-9.]+)", err)
    assert m, err
    assert abs(float(m.group(1)) - (-late_s)) <= 0.05  # one estimate frame period
    code, _, err = _invoke(
        "report", tmp_path / "est.csv", "-t", tmp_path / "truth.csv", "--t-offset", m.group(1)
    )
    assert code == 0 and "--t-offset" not in err  # with the suggestion: no warning


def test_no_offset_warning_when_aligned(tmp_path: Path) -> None:
    _truth_and_estimates(tmp_path, late_s=0.0)
    code, _, err = _invoke("report", tmp_path / "est.csv", "-t", tmp_path / "truth.csv")
    assert code == 0 and "t-offset" not in err


def test_suggest_time_offset_closed_form() -> None:
    # A pure sine: the residual is zero only at the true shift (within the search reach).
    t = np.arange(0.0, 20.0, 0.01)
    p = np.column_stack([np.sin(t), np.cos(0.3 * t), 0 * t])
    te = np.arange(1.0, 19.0, 0.04)
    pe = np.column_stack([np.sin(te - 0.37), np.cos(0.3 * (te - 0.37)), 0 * te])
    s = suggest_time_offset(te, pe, t, p)
    assert s is not None and abs(s.t_offset_s + 0.37) < 0.04 / 5
    assert s.residual_m < 0.01 * s.residual_given_m and s.is_better(0.0)
    assert not s.is_better(s.t_offset_s)  # at the suggestion: nothing better to suggest


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["estimate", SAMPLE, "--format", "xml"], "--format"),
        (["estimate", SAMPLE, "--velocity-method", "fast"], "--velocity-method"),
        (["report", SAMPLE, "-t", SAMPLE, "-f", "yaml"], "--format"),
        (["report", SAMPLE, "-t", SAMPLE, "--sync", "spline"], "--sync"),
        (["report", SAMPLE, "-t", SAMPLE, "--mount", "up"], "--mount"),
        (["report", SAMPLE, "-t", SAMPLE, "--plot-format", "gif"], "--plot-format"),
        (["simulate", "-o", "x.mcap", "--observer", "oracle"], "--observer"),
        (["pad", "p.pdf", "--dictionary", "DICT_4X4_50", "--size-m", "1", "--layout", "x"],
         "--layout"),
    ],
)  # fmt: skip
def test_listed_choices_are_enforced(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[Any], option: str
) -> None:
    """A choice flag's metavar lists its values; any other value is a usage error naming it."""
    monkeypatch.chdir(tmp_path)
    cmd = LEAVES[args[0]]
    opt = next(p for p in _options(cmd) if option in p.opts)
    choices = opt.metavar.split("|")
    assert len(choices) > 1 and args[-1] not in choices
    code, _, err = _invoke(*args)
    assert code == 2 and option in err and "Traceback" not in err
    assert all(c in err for c in choices), err  # the message lists what is valid
    assert list(tmp_path.iterdir()) == []
