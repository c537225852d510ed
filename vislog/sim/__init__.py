"""Closed-loop helicopter landing simulator (pure numpy; ``docs/simulation.md``).

Full rigid-body model of Shakernia et al. (CDC 1999) eqs. (11)-(13) with main- and tail-rotor force
and moment generation (:mod:`vislog.sim.dynamics`, :mod:`vislog.sim.params`), a flatness-based
controller (:mod:`vislog.sim.controller`, :mod:`vislog.sim.reference_path`), the Fig. 4 landing
scenario (:mod:`vislog.sim.scenario`), the observers (:mod:`vislog.sim.observers`: truth, vision,
IMU-aided, Kalman), the closed loop with its touchdown verdict (:mod:`vislog.sim.closed_loop`) and
the statistics of a flight (:mod:`vislog.sim.flight_stats`).
"""

from __future__ import annotations

from vislog.sim.closed_loop import SimResult, Touchdown, run_closed_loop
from vislog.sim.observers.base import Observer, StateEstimate, TruthObserver
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario, load_scenario
from vislog.sim.state import Controls, RigidBodyState

__all__ = [
    "Controls",
    "HelicopterParams",
    "Observer",
    "RigidBodyState",
    "Scenario",
    "SimResult",
    "StateEstimate",
    "Touchdown",
    "TruthObserver",
    "load_scenario",
    "run_closed_loop",
]
