"""Renamed and moved modules keep their old import paths as aliases of the same objects."""

from __future__ import annotations

import importlib

import pytest

ALIASES = [
    # (old module, old name, new module, new name)
    ("vislog.sim.observer", "StateEstimate", "vislog.sim.observers.base", "StateEstimate"),
    ("vislog.sim.observer", "TruthObserver", "vislog.sim.observers", "TruthObserver"),
    ("vislog.sim.observer", "predict_estimate", "vislog.sim.observers", "predict_estimate"),
    ("vislog.sim.vision", "build_observer", "vislog.sim.observers", "build_observer"),
    ("vislog.sim.vision", "VisionObserver", "vislog.sim.observers.vision", "VisionObserver"),
    ("vislog.sim.vision", "ImuAidedObserver", "vislog.sim.observers.imu", "ImuAidedObserver"),
    ("vislog.sim.vision", "flight_summary", "vislog.sim.flight_stats", "flight_summary"),
    ("vislog.sim.kalman", "KalmanObserver", "vislog.sim.observers.kalman", "KalmanObserver"),
    ("vislog.sim.trajectory", "Trajectory", "vislog.sim.reference_path", "ReferencePath"),
    ("vislog.sim.trajectory", "CompositeTrajectory", "vislog.sim.reference_path", "CompositePath"),
    ("vislog.sim.trajectory", "hover_trajectory", "vislog.sim.reference_path", "hover_path"),
    ("vislog.data", "Trajectory", "vislog.data", "StampedPoses"),
    ("vislog.evaluation", "evaluate", "vislog.evaluation", "compare_to_truth"),
    ("vislog.evaluation.metrics", "evaluate", "vislog.evaluation.metrics", "compare_to_truth"),
]


@pytest.mark.parametrize(("old_mod", "old", "new_mod", "new"), ALIASES)
def test_old_name_is_the_new_object(old_mod: str, old: str, new_mod: str, new: str) -> None:
    assert getattr(importlib.import_module(old_mod), old) is getattr(
        importlib.import_module(new_mod), new
    )
