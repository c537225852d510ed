"""Fail unless every installed distribution is pinned in the lock, at the version installed.

Usage: ``python .ci/lock_check.py requirements/lock.txt`` inside the environment to check. The
project itself (``vislog``, installed editable) is the one exception.
"""

from __future__ import annotations

import re
import sys
from importlib.metadata import distributions
from pathlib import Path


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def main(lock: str) -> int:
    pins: dict[str, str] = {}
    for line in Path(lock).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[_norm(name)] = version.strip()
    bad = []
    for dist in distributions():
        name = _norm(dist.metadata["Name"])
        if name == "vislog":
            continue
        if pins.get(name) != dist.version:
            bad.append(f"{name}=={dist.version} (lock: {pins.get(name, 'absent')})")
    if bad:
        print(f"lock_check: installed outside {lock}: " + ", ".join(sorted(bad)), file=sys.stderr)
        print("lock_check: run 'bash .ci/latest --lock' and commit the lock", file=sys.stderr)
        return 1
    print(f"lock_check: {len(pins)} pins in {lock}, every installed distribution among them")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
