"""The ENU/FLU view of report data, for ROS users (``vislog report --frame enu``).

vislog's pad frame ``w`` is NED (x north, y east, z down) and its body frame FRD; ROS (REP 103)
uses ENU (x east, y north, z up) and FLU (forward, left, up). With ``R_NED_ENU`` and
``R_FRD_FLU`` of :mod:`vislog.geometry.frames` (both involutions):

- positions ``p_enu = R_NED_ENU p_ned``, attitude ``R_enu_flu = R_NED_ENU R_ned_frd R_FRD_FLU``
  (so yaw_enu = 90° − yaw_ned, pitch_enu = −pitch_ned, roll unchanged);
- body velocities ``v_flu = R_FRD_FLU v_frd`` (likewise ω);
- per-frame errors: ``(e_east, e_north, e_up) = (e_y, e_x, −e_z)``, Euler differences
  ``(Δroll, −Δpitch, −Δyaw)``, body velocity errors ``(Δvx, −Δvy, −Δvz)`` (likewise ω).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.evaluation.series import PoseSeries
from vislog.geometry.frames import R_FRD_FLU, R_NED_ENU
from vislog.geometry.so3 import matrix_from_quat_wxyz, quat_wxyz_from_matrix

#: Axis names of the world frame per plot frame.
WORLD_AXES: dict[str, tuple[str, str, str]] = {
    "ned": ("x (north)", "y (east)", "z (down)"),
    "enu": ("x (east)", "y (north)", "z (up)"),
}
#: Axis names of the body frame per plot frame.
BODY_AXES: dict[str, tuple[str, str, str]] = {
    "ned": ("forward", "right", "down"),
    "enu": ("forward", "left", "up"),
}
BODY_NAME = {"ned": "FRD", "enu": "FLU"}


def to_enu(s: PoseSeries) -> PoseSeries:
    """``s`` (pad NED, body FRD) in ENU/FLU; rows with a non-finite pose stay NaN."""
    p = s.p_w_b @ R_NED_ENU.T
    q = np.full_like(s.q_w_b, np.nan)
    ok = np.all(np.isfinite(s.q_w_b), axis=-1) & (np.linalg.norm(s.q_w_b, axis=-1) > 1e-12)
    if np.any(ok):
        R = R_NED_ENU @ matrix_from_quat_wxyz(s.q_w_b[ok]) @ R_FRD_FLU
        q[ok] = quat_wxyz_from_matrix(R)
    v = None if s.v_b is None else s.v_b @ R_FRD_FLU
    w = None if s.omega_b is None else s.omega_b @ R_FRD_FLU
    return dataclasses.replace(s, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)


def enu_errors(errors: Mapping[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
    """The per-frame error columns of a report with the signed components in ENU/FLU."""
    out = dict(errors)
    out["err_x_m"], out["err_y_m"] = errors["err_y_m"], errors["err_x_m"]
    for key in ("err_z_m", "err_pitch_deg", "err_yaw_deg", "err_vy_mps", "err_vz_mps"):
        out[key] = -np.asarray(errors[key], dtype=np.float64)
    for key in ("err_wy_radps", "err_wz_radps"):
        out[key] = -np.asarray(errors[key], dtype=np.float64)
    return out
