"""Start-up of the ``vislog`` command (``python benchmarks/bench_startup.py [--repeat 7]``).

Times, interleaved, ``--repeat`` fresh processes each of:

- ``python -c pass``: the interpreter alone (the floor);
- ``python -c "import typer"``: the CLI library alone (the peer: what any typer command pays);
- ``python -m vislog --help``: vislog's help, the whole process.

Prints min / median wall (``time.perf_counter`` around the child) and CPU (user + system of the
child, ``resource.getrusage(RUSAGE_CHILDREN)``) for each, and vislog's help over typer's import,
both measured in this run. On a machine shared with other processes the wall time waits for a
core; the CPU column is the steadier figure. ``python -X importtime -m vislog --help`` shows
the modules behind the numbers.

Compile vislog's bytecode first (``python -m compileall -q vislog``) where
``PYTHONDONTWRITEBYTECODE`` is set: without ``.pyc`` files every process compiles vislog's
sources again, which an installed package never does.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time

CASES = (
    ("python -c pass", [sys.executable, "-c", "pass"]),
    ("python -c 'import typer'", [sys.executable, "-c", "import typer"]),
    ("vislog --help", [sys.executable, "-m", "vislog", "--help"]),
)


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    walls: dict[str, list[float]] = {name: [] for name, _ in CASES}
    cpus: dict[str, list[float]] = {name: [] for name, _ in CASES}
    for _ in range(args.repeat):
        for name, cmd in CASES:
            c0, t0 = _child_cpu(), time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            walls[name].append(time.perf_counter() - t0)
            cpus[name].append(_child_cpu() - c0)
    for name, _ in CASES:
        w, c = walls[name], cpus[name]
        print(
            f"{name:>26}: wall min {min(w):.3f} s / median {statistics.median(w):.3f} s; "
            f"CPU min {min(c):.3f} s / median {statistics.median(c):.3f} s"
        )
    help_c = statistics.median(cpus["vislog --help"])
    typer_c = statistics.median(cpus["python -c 'import typer'"])
    print(f"vislog --help / import typer (median CPU): {help_c / typer_c:.2f}x")


if __name__ == "__main__":
    main()
