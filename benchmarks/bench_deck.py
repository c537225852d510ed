"""Time deck landings against static-pad landings (``python benchmarks/bench_deck.py``).

The same scenario (``scenarios/ship_deck.toml``, seed 4) is flown on the static pad (sea state 0:
:func:`vislog.sim.run_closed_loop`) and on the ship deck at sea states 2, 4 and 6
(:func:`vislog.sim.deck_loop.run_deck_loop`), with the true state and with the paper's vision in
the loop. Deck landings wait for a quiescent period, so they fly longer; compare the real-time
factor (simulated seconds per wall second, best of ``--repeat``).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from vislog.sim import TruthObserver, run_closed_loop
from vislog.sim.deck import ShipDeck
from vislog.sim.deck_loop import run_deck_loop
from vislog.sim.observers import build_observer
from vislog.sim.scenario import Scenario, load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "ship_deck.toml"


def _once(scenario: Scenario, vision: bool) -> tuple[float, float, str]:
    observer = (
        build_observer("vision", scenario, seed=scenario.seed, flow_noise_pxps=2.0).observer
        if vision
        else TruthObserver()
    )
    t0 = time.perf_counter()
    if scenario.deck is None or scenario.deck.sea_state == 0:
        res = run_closed_loop(replace(scenario, deck=None), observer)
    else:
        res, _ = run_deck_loop(scenario, observer, ShipDeck(scenario.deck, scenario.seed))
    wall = time.perf_counter() - t0
    sim_s = res.touchdown.time_s if res.touchdown is not None else scenario.duration_s
    ok = res.touchdown is not None and res.touchdown.success
    return wall, sim_s, f"{res.outcome} (success={ok})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    args = parser.parse_args()
    base = replace(load_scenario(SCENARIO), seed=4)
    assert base.deck is not None
    for vision in (False, True):
        for ss in (0, 2, 4, 6):
            sc = replace(base, deck=replace(base.deck, sea_state=ss))
            runs = [_once(sc, vision) for _ in range(args.repeat)]
            wall = min(r[0] for r in runs)
            sim_s, outcome = runs[0][1], runs[0][2]
            loop = "vision in the loop" if vision else "true state"
            pad = "static pad" if ss == 0 else f"deck, sea state {ss}"
            print(
                f"{loop:18s} | {pad:18s}: {sim_s:6.2f} s simulated in {wall:6.3f} s wall "
                f"-> real-time factor {sim_s / wall:5.1f}x; {outcome}"
            )


if __name__ == "__main__":
    main()
