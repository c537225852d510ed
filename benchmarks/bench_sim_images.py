"""Images in the loop against real time (``python benchmarks/bench_sim_images.py``).

The paper's Fig. 4 landing (30 s limit, touchdown near 22.7 s; 640 x 480 camera at 30 Hz, the
default pad, 2 px noise, pure vision) flown with ``vision = "images"`` (each frame rendered, its
features found by the ``vislog track`` front end: :mod:`vislog.video.sim_camera`), and with
``vision = "points"`` as the peer in the same run. On one core: numpy, OpenBLAS and OpenCV on one
thread, and the process pinned to one CPU (``--cpu``). Each flight is timed from building its
observer (the image source's texture pyramid, reference image and ORB banks included) to
touchdown; the real-time factor is simulated seconds per wall second and per CPU second
(``time.process_time``: the core's own time, less sensitive to other processes on a shared
machine). ``--process`` also times the whole command, ``vislog simulate -o OUT.mcap --vision
images``, in a fresh pinned process (imports and output files included).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402


def _fly(vision: str, seed: int) -> tuple[float, float, float, bool]:
    """One Fig. 4 landing: (simulated s, wall s, CPU s, success)."""
    from vislog.sim import Scenario, run_closed_loop
    from vislog.sim.observers import build_observer
    from vislog.video.sim_camera import image_measurement_source

    # as `vislog simulate` resolves it: flow noise = noise_px in px/s
    scenario = replace(Scenario(), flow_noise_pxps=2.0, seed=seed, vision=vision)
    t0, c0 = time.perf_counter(), time.process_time()
    setup = build_observer(
        "vision", scenario, seed=seed, flow_noise_pxps=2.0,
        measurement_source=image_measurement_source() if vision == "images" else None,
    )  # fmt: skip
    res = run_closed_loop(scenario, setup.observer)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim_s = res.touchdown.time_s if res.touchdown is not None else scenario.duration_s
    return sim_s, wall, cpu, bool(res.success)


def _process(cpu: int | None) -> tuple[float, float, float]:
    """``vislog simulate --vision images`` in a fresh process: (simulated s, wall s, CPU s)."""
    import resource

    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "vislog", "simulate", "-o", f"{d}/run.mcap",
               "--csv-dir", f"{d}/run", "--vision", "images"]  # fmt: skip
        pin = None if cpu is None else (lambda: os.sched_setaffinity(0, {cpu}))
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, preexec_fn=pin)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_s = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        summary = json.loads(Path(f"{d}/run/summary.json").read_text())
    return float(summary["touchdown"]["time_s"]), wall, cpu_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="flights per mode (min, median)")
    ap.add_argument("--cpu", type=int, default=0, help="CPU to pin to (-1: no pinning)")
    ap.add_argument("--process", action="store_true", help="also time the whole command")
    args = ap.parse_args()
    cpu = None if args.cpu < 0 else args.cpu
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    import cv2

    cv2.setNumThreads(1)
    rows: dict[str, list[tuple[float, float, float, bool]]] = {"points": [], "images": []}
    for k in range(args.repeat):
        for vision in rows:  # interleaved, so that both see the same machine
            rows[vision].append(_fly(vision, seed=k))
    for vision, runs in rows.items():
        rt_wall = [s / w for s, w, _, _ in runs]
        rt_cpu = [s / c for s, _, c, _ in runs]
        print(
            f"{vision:6s}: {len(runs)} landings ({sum(r[3] for r in runs)} successful), "
            f"{statistics.mean(r[0] for r in runs):.1f} s simulated each; real-time factor by "
            f"wall max {max(rt_wall):.2f}x / median {statistics.median(rt_wall):.2f}x, by CPU "
            f"max {max(rt_cpu):.2f}x / median {statistics.median(rt_cpu):.2f}x"
        )
    p = [c / s for (s, _, c, _) in rows["points"]]
    i = [c / s for (s, _, c, _) in rows["images"]]
    print(
        f"images / points CPU time per simulated second: {statistics.median(i) / statistics.median(p):.2f}x"
    )
    if args.process:
        sim_s, wall, cpu_s = _process(cpu)
        print(f"vislog simulate --vision images (whole process): {sim_s:.1f} s simulated in "
              f"{wall:.1f} s wall, {cpu_s:.1f} s CPU -> {sim_s / wall:.2f}x real time by wall, "
              f"{sim_s / cpu_s:.2f}x by CPU")  # fmt: skip


if __name__ == "__main__":
    main()
