"""Old import path of the landing's reference path; use :mod:`vislog.sim.reference_path`.

A thin alias kept so that existing imports keep working, with the old names:
``Trajectory`` is :class:`~vislog.sim.reference_path.ReferencePath`, ``CompositeTrajectory``
:class:`~vislog.sim.reference_path.CompositePath` and ``hover_trajectory``
:func:`~vislog.sim.reference_path.hover_path`.
"""

from __future__ import annotations

from vislog.sim.reference_path import (
    BlendTerm,
    CompositePath,
    FlatOutput,
    RampTerm,
    ReferencePath,
    hover_path,
    smoothstep,
)

Trajectory = ReferencePath
CompositeTrajectory = CompositePath
hover_trajectory = hover_path

__all__ = [
    "BlendTerm",
    "CompositePath",
    "CompositeTrajectory",
    "FlatOutput",
    "RampTerm",
    "ReferencePath",
    "Trajectory",
    "hover_path",
    "hover_trajectory",
    "smoothstep",
]
