"""Old import path of the vision observers and flight statistics.

A thin alias kept so that existing imports keep working. The code lives in
:mod:`vislog.sim.observers` (observers, :func:`~vislog.sim.observers.build_observer`) and
:mod:`vislog.sim.flight_stats` (estimate errors, ``summary.json``).
"""

from __future__ import annotations

from vislog.sim.flight_stats import (
    error_stats,
    estimate_errors,
    flight_summary,
    shadow_frames,
    used_estimate_errors,
)
from vislog.sim.observers import (
    OBSERVER_KINDS,
    VisionSetup,
    build_observer,
    camera_config_from_scenario,
)
from vislog.sim.observers.base import VisionObserverBase
from vislog.sim.observers.imu import (
    MIN_AIDED_POINTS,
    ImuAidedObserver,
    ImuConfig,
    SimulatedImu,
    attitude_aided_position,
    attitude_aided_velocity,
    pad_points_from_reference,
)
from vislog.sim.observers.vision import VisionObserver

__all__ = [
    "MIN_AIDED_POINTS",
    "OBSERVER_KINDS",
    "ImuAidedObserver",
    "ImuConfig",
    "SimulatedImu",
    "VisionObserver",
    "VisionObserverBase",
    "VisionSetup",
    "attitude_aided_position",
    "attitude_aided_velocity",
    "build_observer",
    "camera_config_from_scenario",
    "error_stats",
    "estimate_errors",
    "flight_summary",
    "pad_points_from_reference",
    "shadow_frames",
    "used_estimate_errors",
]
