"""Old import path of the Kalman observer; use :mod:`vislog.sim.observers.kalman`.

A thin alias kept so that existing imports keep working.
"""

from __future__ import annotations

from vislog.sim.observers.kalman import ConstantVelocityKalman, KalmanConfig, KalmanObserver

__all__ = ["ConstantVelocityKalman", "KalmanConfig", "KalmanObserver"]
