"""Time the closed-loop simulator (``python benchmarks/bench_simulate.py``).

Runs, each repeated (best of ``--repeat``), with the true state in the loop (physics and
control only) and with the paper's pure vision in the loop (simulated camera at 30 Hz, 36 pad
features, 2 px noise, the planar estimators on every frame):

- the default Fig. 4 scenario (30 s limit, ends at touchdown near 22.7 s);
- a full 30 s of simulated flight (the descent starts after the time limit, so no touchdown).

Prints wall time and real-time factor (simulated seconds per wall second) of each.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from vislog.sim import Scenario, TruthObserver, run_closed_loop
from vislog.sim.observers import build_observer


def _time(scenario: Scenario, repeat: int, vision: bool) -> tuple[float, float, str]:
    best = float("inf")
    sim_s = 0.0
    outcome = ""
    for _ in range(repeat):
        # The command's default flow noise: noise_px read in px/s (docs/simulation-vision.md).
        observer = (
            build_observer("vision", scenario, seed=0, flow_noise_pxps=scenario.noise_px).observer
            if vision
            else TruthObserver()
        )
        t0 = time.perf_counter()
        res = run_closed_loop(scenario, observer)
        best = min(best, time.perf_counter() - t0)
        sim_s = res.touchdown.time_s if res.touchdown is not None else scenario.duration_s
        outcome = res.outcome + (
            f" (success={res.touchdown.success})" if res.touchdown is not None else ""
        )
    return best, sim_s, outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    args = parser.parse_args()
    base = Scenario()
    cases = {
        "fig4 landing (1 kHz physics, 100 Hz control)": base,
        "30 s flight, no touchdown": replace(base, hover_until_s=40.0),
    }
    for vision in (False, True):
        for name, scenario in cases.items():
            wall, sim_s, outcome = _time(scenario, args.repeat, vision)
            loop = "vision in the loop" if vision else "true state"
            print(
                f"{loop:18s} | {name}: {sim_s:.2f} s simulated in {wall:.3f} s wall "
                f"-> real-time factor {sim_s / wall:.1f}x; {outcome}"
            )


if __name__ == "__main__":
    main()
