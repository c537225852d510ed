"""Offline fusion of per-frame pose and velocity estimates over a whole log.

Pure numpy (no file, plot or CLI library): :func:`~vislog.fusion.smoother.smooth_trajectory`
smooths any series of poses ``(R_w_b, p_w_b)`` and body velocities ``(v_b, omega_b)`` with a
fixed-interval Rauch-Tung-Striebel smoother; :mod:`vislog.fusion.motion` holds the motion model
shared with the simulator's Kalman observer.
"""

from __future__ import annotations

from vislog.fusion.motion import integrator_chain, right_jacobian_so3
from vislog.fusion.smoother import (
    SMOOTH_STATUS,
    SmoothConfig,
    SmoothResult,
    smooth_trajectory,
)

__all__ = [
    "SMOOTH_STATUS",
    "SmoothConfig",
    "SmoothResult",
    "integrator_chain",
    "right_jacobian_so3",
    "smooth_trajectory",
]
