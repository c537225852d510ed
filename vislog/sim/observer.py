"""Old import path of the observer contract; use :mod:`vislog.sim.observers.base`.

A thin alias kept so that ``from vislog.sim.observer import StateEstimate`` keeps working.
"""

from __future__ import annotations

from vislog.sim.observers.base import Observer, StateEstimate, TruthObserver, predict_estimate

__all__ = ["Observer", "StateEstimate", "TruthObserver", "predict_estimate"]
