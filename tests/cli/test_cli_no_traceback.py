"""Bad input to each command, through the real ``python -m vislog`` in a subprocess.

The per-command tests run in-process through ``tests/_cli.py``'s runner (which lets exceptions
through); these cases add the real entry point (``vislog/__main__.py``, ``cli/main.py``'s command
registration) and the real stderr of the process, where a traceback would be printed.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (["simulate", "missing.toml", "-o", "x.mcap"], 1, "scenario file not found"),
        (
            [
                "track",
                "nope.mp4",
                "--calib",
                "nope.yaml",
                "--reference",
                "nope.yaml",
                "-o",
                "t.csv",
            ],
            1,
            "nope.yaml does not exist",
        ),
        (["report", "missing.csv", "-t", "missing.csv"], 1, "missing.csv does not exist"),
        (["evaluate", "noise", "-o", "afile/sub", "--trials", "2"], 1, "cannot create output"),
        (["evaluate", "noise", "--trials", "0"], 2, "--trials"),
        (["info", "missing.mcap"], 1, "missing.mcap does not exist"),
        (["info", "afile"], 1, "not an MCAP file"),
        (["export", "missing.mcap", "-o", "out"], 1, "missing.mcap does not exist"),
        (["export", "afile", "-o", "out"], 1, "lacks required column t_s"),
    ],
    ids=lambda v: "-".join(v[:2]) if isinstance(v, list) else None,
)
def test_bad_input_gives_one_error_line_and_no_traceback(
    tmp_path: Path, args: list[str], code: int, needle: str
) -> None:
    (tmp_path / "afile").write_text("x\n")
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == code, res.stderr
    assert needle in res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines[0].startswith("vislog: error: "), res.stderr
    # click's usage errors add one hint line, which is not an error line
    assert len(lines) == 1 or (code == 2 and len(lines) == 2 and lines[1].startswith("Try "))
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.mcap").exists()
