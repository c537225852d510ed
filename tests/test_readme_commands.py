"""The README's Usage section runs, top to bottom, in an empty directory.

Marker rule: every fenced block opened with ```sh or ```bash between the heading "## Usage" and
the next "## " heading is run, in order, each as one ``bash -e -o pipefail``-less script (a
pipeline such as ``... | head`` counts by its last command), in one temporary directory shared
by all blocks (later blocks use the files earlier ones made). Blocks meant only to be read
(flight recordings of your own, install or cluster commands) are fenced ```text, or live outside
"## Usage": they are not run. ``vislog`` is this checkout's, through a wrapper script on PATH that
runs ``sys.executable -m vislog``; ``sample_data/`` and ``scenarios/`` are linked into the
directory.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.M | re.S)


def usage_blocks(readme: str) -> list[str]:
    """The ```sh/```bash blocks of the "## Usage" section, in order."""
    start = readme.index("\n## Usage\n")
    nxt = readme.find("\n## ", start + 1)
    section = readme[start : nxt if nxt > 0 else len(readme)]
    return [m.group(2) for m in FENCE.finditer(section) if m.group(1) in ("sh", "bash")]


def test_the_marker_rule() -> None:
    text = "## Usage\n```sh\na\n```\n```text\nb\n```\n```bash\nc\n```\n## Next\n```sh\nd\n```\n"
    assert usage_blocks("x\n" + text) == ["a\n", "c\n"]


@pytest.mark.slow
def test_readme_usage_runs_in_order(tmp_path: Path) -> None:
    blocks = usage_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 8
    bindir = tmp_path / "bin"
    bindir.mkdir()
    wrapper = bindir / "vislog"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m vislog "$@"\n')
    wrapper.chmod(0o755)
    work = tmp_path / "work"
    work.mkdir()
    (work / "sample_data").symlink_to(ROOT / "sample_data")
    (work / "scenarios").symlink_to(ROOT / "scenarios")
    env = {
        **os.environ,
        "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}",
        "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
    }
    for i, block in enumerate(blocks):
        res = subprocess.run(
            ["bash", "-e", "-c", block],
            cwd=work,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, f"README Usage block {i + 1}:\n{block}\n{res.stderr[-2000:]}"
        assert "Traceback" not in res.stderr, block
