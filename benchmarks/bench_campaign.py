"""Time ``vislog campaign`` on the embedded Dask cluster for several worker counts
(``python benchmarks/bench_campaign.py --seeds 0-7 --workers 1,2 [--chunk-size 8]``).

Each worker count runs the same campaign (the default Fig. 4 scenario with vision in the loop,
or ``--scenario``) into a fresh folder, cluster start-up included. Prints the wall time, the
aggregate real-time factor (simulated flight seconds of all runs per wall second), the speed-up
over the first worker count, the CPU time of the client and its (finished) worker processes, and checks that ``runs.csv`` is byte-identical for every count.
A chunk (job) flies its static-pad runs as one lockstep ensemble, so ``--chunk-size`` sets the
ensemble size.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import resource
import tempfile
import time
from pathlib import Path

from vislog.cli.campaign import run_campaign


def _cpu() -> float:
    """CPU seconds of this process and its finished child processes (the cluster's workers)."""
    me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", default="0-7")
    ap.add_argument("--workers", default="1,2", help="comma list of worker counts")
    ap.add_argument("--scenario", type=Path, default=None)
    ap.add_argument("--noise-px", default=None)
    ap.add_argument("--chunk-size", type=int, default=None, help="runs per job [campaign default]")
    ap.add_argument("--set", action="append", default=[], help="as vislog campaign --set")
    args = ap.parse_args()
    base: tuple[float, bytes] | None = None
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.workers.split(",")):
            out = Path(tmp) / f"w{n}"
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


if __name__ == "__main__":
    main()
