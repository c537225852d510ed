"""``vislog evaluate``: files, CSV columns, determinism across seeds and --jobs, plots, errors."""

from __future__ import annotations

import csv
import json
import struct
import subprocess
from pathlib import Path

import pytest
from _cli import CliRunner

from vislog.cli.main import app
from vislog.viz.evaluation_plots import DISCRETE_SIZE_IN, DPI, MOTION_SIZE_IN, NOISE_SIZE_IN

runner = CliRunner()

HEADS = {
    "noise": [
        "noise_px",
        "algorithm",
        "t_err_deg_mean",
        "t_err_deg_std",
        "w_err_rel_mean",
        "w_err_rel_std",
    ],
    "motion": [
        "translation_axis",
        "rotation_axis",
        "algorithm",
        "t_err_deg_mean",
        "t_err_deg_std",
        "w_err_rel_mean",
        "w_err_rel_std",
    ],
    "discrete": ["noise_px", "method", "r_err_deg_mean", "r_err_deg_std"],
}
SIZES = {"noise": NOISE_SIZE_IN, "motion": MOTION_SIZE_IN, "discrete": DISCRETE_SIZE_IN}


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    w, h = struct.unpack(">II", data[16:24])
    assert data[-8:-4] == b"IEND"
    return w, h


def _invoke(*args: str) -> tuple[int, str, str]:
    res = runner.invoke(app, ["evaluate", *args])
    return res.exit_code, res.stdout, res.stderr


@pytest.mark.parametrize("experiment", ["noise", "motion", "discrete"])
def test_writes_csv_png_json(tmp_path: Path, experiment: str) -> None:
    code, out, err = _invoke(
        experiment, "-o", str(tmp_path), "--trials", "12", "--seed", "1", "-j", "1"
    )
    assert code == 0, err
    assert out == ""
    # one summary line on stderr (no progress bar: stderr is not a terminal here)
    assert err.count("\n") == 1
    assert err.startswith(f"vislog evaluate {experiment}: 12 trials, seed 1; f = 554 px")
    with (tmp_path / f"{experiment}.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][: len(HEADS[experiment])] == HEADS[experiment]
    body = rows[1:]
    assert all(len(r) == len(rows[0]) for r in body)
    if experiment == "noise":
        assert len(body) == 2 * 11
        assert {r[1] for r in body} == {"planar", "eight_point"}
        assert sorted({float(r[0]) for r in body}) == [0.5 * k for k in range(11)]
    elif experiment == "motion":
        assert len(body) == 18
        assert {(r[0], r[1]) for r in body} == {(a, b) for a in "xyz" for b in "xyz"}
    else:
        assert {r[1] for r in body} == {"linear", "refined"}
    meta = json.loads((tmp_path / f"{experiment}.json").read_text())
    assert meta["trials"] == 12
    assert meta["seed"] == 1
    assert meta["setup"]["focal_px"] == 554.0
    assert meta["setup"]["image_size_px"] == [640, 640]
    assert meta["columns"] == rows[0]
    w_in, h_in = SIZES[experiment]
    assert _png_size(tmp_path / f"{experiment}.png") == (round(w_in * DPI), round(h_in * DPI))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_same_seed_same_bytes_and_jobs_independent(tmp_path: Path) -> None:
    a, b, c, d = (tmp_path / n for n in "abcd")
    assert _invoke("noise", "-o", str(a), "--trials", "70", "--seed", "5", "--jobs", "1")[0] == 0
    assert _invoke("noise", "-o", str(b), "--trials", "70", "--seed", "5", "--jobs", "1")[0] == 0
    assert _invoke("noise", "-o", str(c), "--trials", "70", "--seed", "5", "--jobs", "2")[0] == 0
    assert _invoke("noise", "-o", str(d), "--trials", "70", "--seed", "6", "--jobs", "1")[0] == 0
    ref = (a / "noise.csv").read_bytes()
    assert (b / "noise.csv").read_bytes() == ref
    assert (c / "noise.csv").read_bytes() == ref
    assert (d / "noise.csv").read_bytes() != ref
    assert (c / "noise.png").read_bytes() == (a / "noise.png").read_bytes()


def test_motion_jobs_independent(tmp_path: Path) -> None:
    for name, jobs in (("one", "1"), ("two", "2")):
        code, _, err = _invoke("motion", "-o", str(tmp_path / name), "--trials", "70", "-j", jobs)
        assert code == 0, err
    assert (tmp_path / "one" / "motion.csv").read_bytes() == (
        tmp_path / "two" / "motion.csv"
    ).read_bytes()


def test_prefix_and_motion_options(tmp_path: Path) -> None:
    code, _, err = _invoke(
        "motion", "-o", str(tmp_path), "--trials", "3", "--prefix", "eval_",
        "--speed", "2.5", "5", "--rate", "0.5", "1",
    )  # fmt: skip
    assert code == 0, err
    assert {p.name for p in tmp_path.iterdir()} == {
        "eval_motion.csv",
        "eval_motion.png",
        "eval_motion.json",
    }
    meta = json.loads((tmp_path / "eval_motion.json").read_text())
    assert meta["setup"]["speed_range"] == [2.5, 5.0]
    assert meta["setup"]["rate_range_deg"] == [0.5, 1.0]
    assert "|v| 2.5-5 focal lengths/frame" in err


@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (["noise", "--trials", "0"], 2, "--trials"),
        (["noise", "--speed", "5", "2"], 2, "--speed 5 2"),
        (["motion", "--rate", "-1", "2"], 2, "--rate"),
        (["noise", "--prefix", "a/b"], 2, "--prefix"),
        (["noise", "--jobs", "-1"], 2, "--jobs"),
    ],
)
def test_bad_options(tmp_path: Path, args: list[str], code: int, needle: str) -> None:
    rc, _out, err = _invoke(*args, "-o", str(tmp_path / "o"))
    assert rc == code
    assert needle in err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_output_folder_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = _invoke("noise", "-o", str(f), "--trials", "2")
    assert rc == 2
    assert "is a file" in err
    assert "Traceback" not in err


def test_unwritable_output_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    rc, _, err = _invoke("noise", "-o", str(blocker / "sub"), "--trials", "2")
    assert rc == 1
    assert err.startswith("vislog: error: cannot create output folder")
    assert err.count("\n") == 1


REPO = Path(__file__).resolve().parents[2]
EVALUATION_MD = REPO / "docs" / "evaluation.md"


def _documented_commands() -> list[list[str]]:
    """The ``vislog evaluate ...`` lines of docs/evaluation.md's "Commands" block, split."""
    text = EVALUATION_MD.read_text(encoding="utf-8")
    block = text.split("## Commands", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    return [ln.split()[2:] for ln in block.splitlines() if ln.startswith("vislog evaluate ")]


def _table_of(cmd: list[str]) -> str:
    """Repository path of the CSV table a documented command writes."""
    out, prefix = cmd[cmd.index("-o") + 1], cmd[cmd.index("--prefix") + 1]
    return f"{out}/{prefix}{cmd[0]}.csv"


def _committed_tables() -> set[str]:
    """Every CSV file in the repository: git's list where this is a clone, else the files."""
    try:
        res = subprocess.run(
            ["git", "-C", str(REPO), "ls-files", "*.csv"],
            capture_output=True, text=True, check=True, timeout=60,
        )  # fmt: skip
        return set(res.stdout.split())
    except (OSError, subprocess.SubprocessError):
        return {
            p.relative_to(REPO).as_posix()
            for p in REPO.rglob("*.csv")
            if not any(part.startswith(".") or part == "build" for part in p.parts)
        }


DOCUMENTED = _documented_commands()


def test_every_committed_table_has_a_documented_command() -> None:
    """Each committed table comes from one command in docs/evaluation.md, and each command's
    table is committed (so the regeneration test below covers all of them)."""
    tables = [_table_of(c) for c in DOCUMENTED]
    assert len(DOCUMENTED) == 5 and len(set(tables)) == len(tables)
    assert set(tables) == _committed_tables()


@pytest.mark.parametrize("cmd", DOCUMENTED, ids=[_table_of(c) for c in DOCUMENTED])
def test_committed_tables_match_the_documented_commands(tmp_path: Path, cmd: list[str]) -> None:
    """docs/evaluation.md's figures come from these commands; the tables must still agree.

    The command runs as documented, with ``-o`` pointed at a temporary folder and ``-j 1``
    (the results do not depend on ``--jobs``: ``test_same_seed_same_bytes_and_jobs_independent``)."""
    committed = REPO / _table_of(cmd)
    args = list(cmd)
    args[args.index("-o") + 1] = str(tmp_path)
    code, _, err = _invoke(*args, "-j", "1")
    assert code == 0, err
    with committed.open(newline="") as fh:
        want = list(csv.reader(fh))
    with (tmp_path / committed.name).open(newline="") as fh:
        got = list(csv.reader(fh))
    assert got[0] == want[0]
    assert len(got) == len(want)
    for g, w in zip(got[1:], want[1:], strict=True):
        for a, b in zip(g, w, strict=True):
            try:
                fa, fb = float(a), float(b)
            except ValueError:
                assert a == b
                continue
            assert fa == pytest.approx(fb, rel=1e-6, abs=1e-9, nan_ok=True)
    # The protocol files agree too (every EvalSetup field, trials, seed, columns).
    meta_name = committed.with_suffix(".json").name
    assert json.loads((tmp_path / meta_name).read_text()) == json.loads(
        committed.with_suffix(".json").read_text()
    )
