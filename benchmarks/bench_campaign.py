"""Time ``vislog campaign`` on the embedded Dask cluster for several worker counts
(``python benchmarks/bench_campaign.py --seeds 0-7 --workers 1,2 [--chunk-size 8]``).

Each worker count runs the same campaign (the default Fig. 4 scenario with vision in the loop,
or ``--scenario``) into a fresh folder, cluster start-up included. Prints the wall time, the
aggregate real-time factor (simulated flight seconds of all runs per wall second), the speed-up
over the first worker count, the CPU time of the client and its (finished) worker processes, and checks that ``runs.csv`` is byte-identical for every count.
A chunk (job) flies its static-pad runs as one lockstep ensemble, so ``--chunk-size`` sets the
ensemble size.

``--phases`` also prints where each campaign's wall time went, timed by wrapping the command's
functions from outside (so the same script times an older checkout on ``PYTHONPATH``):
``start`` (importing dask and starting the embedded cluster: ``engine.connect`` until it
yields), ``jobs`` (from there until the last chunk is stored), ``close`` (the cluster's own
close, in the background where the command defers it), ``plots`` (the two PNGs), ``index``
(``index.html``) and ``rest`` (the remainder: the client's own work and any wait for a
deferred close).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import resource
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from vislog.cli.campaign import run_campaign


def _cpu() -> float:
    """CPU seconds of this process and its finished child processes (the cluster's workers)."""
    me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _timed(phases: dict[str, float], name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` adding its wall time to ``phases[name]``."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            phases[name] = phases.get(name, 0.0) + time.perf_counter() - t0

    return wrapper


def _time_phases(phases: dict[str, float]) -> None:
    """Wrap the campaign's functions so that each run fills ``phases`` (``--phases``)."""
    import distributed

    import vislog.cli.campaign as command
    import vislog.cli.runs_html as html
    from vislog.campaign import engine

    connect = engine.connect

    @contextlib.contextmanager
    def timed_connect(*args: Any, **kwargs: Any) -> Iterator[Any]:
        t0 = time.perf_counter()
        with connect(*args, **kwargs) as client:
            t1 = time.perf_counter()
            phases["start"] = t1 - t0
            yield client
            phases["jobs"] = time.perf_counter() - t1

    engine.connect = timed_connect  # type: ignore[assignment]
    cluster = distributed.LocalCluster
    cluster.close = _timed(phases, "close", cluster.close)  # type: ignore[method-assign]
    command._plots = _timed(phases, "plots", command._plots)  # type: ignore[attr-defined]
    html.write_campaign_index = _timed(phases, "index", html.write_campaign_index)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", default="0-7")
    ap.add_argument("--workers", default="1,2", help="comma list of worker counts")
    ap.add_argument("--scenario", type=Path, default=None)
    ap.add_argument("--noise-px", default=None)
    ap.add_argument("--chunk-size", type=int, default=None, help="runs per job [campaign default]")
    ap.add_argument("--set", action="append", default=[], help="as vislog campaign --set")
    ap.add_argument("--phases", action="store_true", help="print where the wall time went")
    args = ap.parse_args()
    phases: dict[str, float] = {}
    if args.phases:
        _time_phases(phases)
    base: tuple[float, bytes] | None = None
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.workers.split(",")):
            out = Path(tmp) / f"w{n}"
            phases.clear()
            t0 = time.perf_counter()
            c0 = _cpu()
            with contextlib.redirect_stderr(io.StringIO()):
                run_campaign(out, args.seeds, noise_px=args.noise_px, scenario=args.scenario,
                             sets=args.set, workers=n, chunk_size=args.chunk_size,
                             progress=False)  # fmt: skip
            wall = time.perf_counter() - t0
            cpu = _cpu() - c0
            with (out / "runs.csv").open(newline="") as fh:
                rows = list(csv.DictReader(fh))
            sim_s = sum(float(r["time_s"]) for r in rows if r["time_s"])
            data = (out / "runs.csv").read_bytes()
            if base is None:
                base = (wall, data)
            same = "identical" if data == base[1] else "DIFFERENT"
            print(
                f"{n} worker(s): {len(rows)} runs in {wall:6.1f} s, {len(rows) / wall:5.2f} runs/s, "
                f"aggregate {sim_s / wall:5.1f}x real time, speed-up {base[0] / wall:4.2f}x, "
                f"CPU {cpu:6.1f} s ({sim_s / cpu:5.1f}x real time per CPU second), runs.csv {same}"
            )
            if args.phases:
                rest = wall - sum(phases.get(k, 0.0) for k in ("start", "jobs", "plots", "index"))
                shown = {**phases, "rest": rest}
                print("  phases: " + ", ".join(f"{k} {v:.2f} s" for k, v in shown.items()))


if __name__ == "__main__":
    main()
