"""Where a landing's CPU goes in a one-process ensemble, against the budget of 40× real time
(``python benchmarks/bench_ensemble_budget.py [--seeds 10]``).

Three measurements, each printed with what it means for the target "one process flies an
ensemble of Fig. 4 landings at >= 40x real time aggregate" (:mod:`vislog.sim.ensemble`, every
flight equal to its ``vislog simulate`` run bit for bit; ``docs/performance.md`` §3):

1. **The parts of a landing.** ``run_ensemble`` flies ``--seeds`` Fig. 4 landings (2 px, flow
   noise 2 px/s: the command's defaults) after one warm-up landing, with timers
   (``time.perf_counter``, each part's exclusive time) around the one-frame estimator, the
   camera simulation, the controller, the re-orthonormalization, the compiled RK4 bursts, the
   reference path, the estimate's prediction and the recorder. Prints each part's seconds per
   landing and share, the ensemble's aggregate real-time factor by CPU, and how much CPU a warm
   landing may take at 40×, also once the process's one-off costs (numba, its cached kernels,
   lazy imports, the reference image: the first landing's CPU beyond a warm one) are spread over
   an ensemble of 10 or 20, as ``bench_simulate.py --only ensemble`` counts them. The same
   ensemble flown first without the timers gives their cost (the two CPU figures).
2. **numba's cost per process**: fresh interpreters, interleaved, ``import numpy`` against
   ``import numpy, numba``, against importing the compiled RK4's module as well (which imports
   ``vislog.sim``) and against calling its cached kernel once (:func:`vislog.sim._rk4_compiled.
   free_steps`: numba loads the machine code from its cache): what a single ``vislog simulate``
   run would pay to share compiled code with the ensembles.
3. **BLAS products in numpy**: of ``--products`` random 3×3 products ``A @ B``, and as many of
   the DLT's ``(3, 25) @ (25, 9)``, how many equal their sums written out left to right (``(a0
   b0 + a1 b1) + a2 b2`` for 3×3): numpy hands them to OpenBLAS, whose kernels
   (chosen per CPU at run time) fuse multiply-adds in their own order, so sums written out in a
   compiled kernel do not reproduce the one-frame estimator's products bit for bit (a kernel
   that copied one CPU's order would differ on the next).
"""

from __future__ import annotations

import argparse
import collections
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from bench_simulate import _sim_s

TARGET_X = 40.0


def _timed(
    acc: dict[str, float], stack: list[float], name: str, f: Callable[..., Any]
) -> Callable[..., Any]:
    """``f`` adding its exclusive wall time to ``acc[name]``: the time of timed calls made inside
    it (the reference path inside the recorder) is counted to them, not to it."""
    pc = time.perf_counter

    def g(*a: Any, **k: Any) -> Any:
        stack.append(0.0)
        t = pc()
        try:
            return f(*a, **k)
        finally:
            dt = pc() - t
            acc[name] += dt - stack.pop()
            if stack:
                stack[-1] += dt

    return g


def _parts(n_seeds: int) -> None:
    import vislog.estimation.frame as frame
    import vislog.sim.camera_clock as camera_clock
    import vislog.sim.camera_sim as camera_sim
    import vislog.sim.closed_loop as closed_loop
    import vislog.sim.reference_path as reference_path
    from vislog.sim import Scenario
    from vislog.sim.ensemble import run_ensemble

    scenario = replace(Scenario(), flow_noise_pxps=Scenario().noise_px)
    c_first = time.process_time()
    # The process's first landing: numba, its cached kernels, lazy imports, the reference image.
    first = run_ensemble(scenario, [0])[0][0]
    c_first = time.process_time() - c_first
    seeds = range(1, n_seeds + 1)
    c0 = time.process_time()
    run_ensemble(scenario, seeds)
    plain = time.process_time() - c0
    acc: dict[str, float] = collections.defaultdict(float)
    stack: list[float] = []
    patches = [
        (frame, "estimate_frame", "one-frame estimator"),
        (closed_loop, "flatness_control", "controller"),
        (closed_loop, "_reorthonormalize_vec", "re-orthonormalization"),
        (camera_sim.CameraSim, "measure", "camera simulation"),
        (camera_clock, "predict_estimate", "estimate prediction"),
        (reference_path.CompositePath, "evaluate", "reference path"),
        (closed_loop._Recorder, "sample", "recorder"),
    ]
    saved = [(obj, attr, getattr(obj, attr)) for obj, attr, _ in patches]
    for obj, attr, name in patches:
        setattr(obj, attr, _timed(acc, stack, name, getattr(obj, attr)))
    advancer = closed_loop._advancer
    closed_loop._advancer = lambda *a, **k: _timed(acc, stack, "RK4 bursts", advancer(*a, **k))
    try:
        c0, w0 = time.process_time(), time.perf_counter()
        out = run_ensemble(scenario, seeds)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    finally:
        closed_loop._advancer = advancer
        for obj, attr, f in saved:
            setattr(obj, attr, f)
    sim_s = sum(_sim_s(r) for r, _ in out)
    n = len(out)
    print(f"1. ensemble of {n} Fig. 4 landings, one process, warm: {sim_s:.1f} s simulated, CPU "
          f"{cpu:.2f} s (wall {wall:.2f} s; without the timers {plain:.2f} s, "
          f"{sim_s / plain:.1f}x): {sim_s / cpu:.1f}x real time by CPU; {cpu / n:.3f} s a landing")  # fmt: skip
    for name, sec in sorted(acc.items(), key=lambda kv: -kv[1]):
        print(f"   {name:24s} {sec / n:6.3f} s a landing  {100 * sec / wall:4.1f} %")
    rest = wall - sum(acc.values())
    print(f"   {'the loop and the rest':24s} {rest / n:6.3f} s a landing  {100 * rest / wall:4.1f} %")  # fmt: skip
    per = cpu / n
    budget = sim_s / n / TARGET_X
    est = acc["one-frame estimator"] / n
    print(f"   at {TARGET_X:g}x a warm landing may take {budget:.3f} s of CPU: {per - budget:.3f} s "
          f"less than now; the one-frame estimator alone takes {est:.3f} s, which leaves "
          f"{budget - est:.3f} s for everything else (now {per - est:.3f} s)")  # fmt: skip
    one_off = c_first - per * _sim_s(first) / (sim_s / n)
    print(f"   the process's first landing took {c_first:.2f} s of CPU: about "
          f"{one_off:.2f} s once per process beyond a warm landing")  # fmt: skip
    for k in (10, 20):
        b_k = budget - one_off / k
        print(f"   an ensemble of {k} in a fresh process (bench_simulate.py --only ensemble "
              f"--seeds {k}) at {TARGET_X:g}x: {b_k:.3f} s a warm landing")  # fmt: skip


def _child_cpu(code: str) -> float:
    """CPU seconds (user + system) of a fresh ``python -c code``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _numba_cost(repeat: int) -> None:
    cases = {
        "import numpy": "import numpy",
        "import numpy, numba": "import numpy, numba",
        "+ import the RK4 module": "import numpy, numba; import vislog.sim._rk4_compiled",
        "+ its cached kernel called": (
            "import numpy as np; from vislog.sim._rk4_compiled import free_steps; "
            "free_steps(np.zeros(18), np.zeros(6), 1e-3, np.ones(10), np.zeros((4, 3)), 1, 0.0)"
        ),
    }
    cpus: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeat):
        for name, code in cases.items():
            cpus[name].append(_child_cpu(code))
    base = min(cpus["import numpy"])
    print(f"2. fresh processes, CPU (user + system) min of {repeat}, interleaved:")
    for name, xs in cpus.items():
        print(f"   {name:28s} {min(xs):.3f} s  (+{min(xs) - base:.3f} s over numpy)")


def _blas_products(n: int) -> None:
    rng = np.random.default_rng(0)
    # A 3x3 product (poses, rotations) and the DLT's moment product (3, 25) @ (25, 9).
    for rows, inner, cols in ((3, 3, 3), (3, 25, 9)):
        A = rng.normal(size=(n, rows, inner))
        B = rng.normal(size=(n, inner, cols))
        same = 0
        for a, b in zip(A, B, strict=True):
            p = a @ b  # one product, as the one-frame path makes them
            q = a[:, 0:1] * b[0]
            for j in range(1, inner):  # the sums written out, left to right
                q = q + a[:, j : j + 1] * b[j]
            same += bool(np.array_equal(p, q))
        print(f"3. random ({rows}, {inner}) @ ({inner}, {cols}) products equal to their sums "
              f"written out left to right: {same} of {n} ({100 * same / n:.1f} %)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="landings in the ensemble")
    parser.add_argument("--repeat", type=int, default=5, help="fresh processes per case")
    parser.add_argument("--products", type=int, default=20000, help="random products per shape")
    args = parser.parse_args()
    _parts(args.seeds)
    _numba_cost(args.repeat)
    _blas_products(args.products)


if __name__ == "__main__":
    main()
