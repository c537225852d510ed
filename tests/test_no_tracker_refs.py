"""Code, tests and docs say what and why on their own: no issue numbers from the tracker."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ISSUE_NUMBER = re.compile(r"\bissues?\s*#?\s*\d+|(?<![\w&])#\d{1,4}\b(?![\w;-])", re.IGNORECASE)


def test_no_issue_numbers_in_code_tests_or_docs() -> None:
    files = [*ROOT.glob("vislog/**/*.py"), *ROOT.glob("tests/**/*.py"), *ROOT.glob("docs/**/*.md")]
    files += [*ROOT.glob("benchmarks/*.py"), ROOT / "README.md"]
    hits = []
    for path in files:
        if path == Path(__file__).resolve():
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if ISSUE_NUMBER.search(line) and "noqa" not in line:
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    assert not hits, "\n".join(hits)
