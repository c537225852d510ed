"""CI installs from the lock, the README's test command is the one CI runs, the lock fits pyproject.

``.ci/run`` also checks, in the environment it built, that every installed distribution is
pinned in the lock at its installed version (``.ci/lock_check.py``); these tests check the files.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"
INSTALL = "pip install -r requirements/lock.txt -e '.[test]'"
PYTEST = "python -m pytest -n auto"


def _pins() -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            m = re.fullmatch(r"([A-Za-z0-9_.-]+)==([A-Za-z0-9_.+!-]+)", line)
            assert m, f"lock line is not name==version: {line!r}"
            pins[canonicalize_name(m[1])] = m[2]
    return pins


def test_readme_test_command_is_what_ci_runs() -> None:
    readme = (ROOT / "README.md").read_text()
    command = next(ln for ln in readme.splitlines() if PYTEST in ln and "venv" in ln)
    assert INSTALL in command and command.rstrip().endswith(PYTEST)
    assert INSTALL in (ROOT / ".ci" / "run").read_text()
    assert PYTEST in (ROOT / ".ci" / "checks").read_text()


def test_every_dependency_is_pinned_within_its_range() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    reqs = [
        *project["project"]["dependencies"],
        *project["project"]["optional-dependencies"]["test"],
    ]
    reqs += project["build-system"]["requires"]
    pins = _pins()
    for text in reqs:
        req = Requirement(text)
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is not in {LOCK.name}"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"{name}=={pins[name]} vs {req}"
        )
    for tool in ("pip", "setuptools"):
        assert tool in pins, f"{tool} is not pinned"
