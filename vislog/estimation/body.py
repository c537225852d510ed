"""The pipeline's last step: camera-frame estimates to the body in the pad frame ``w``.

``R_w_c = R_w_c0 R_c0_c``, ``p_w_c = R_w_c0 p_c0_c + p_w_c0``; ``R_w_b = R_w_c R_b_c^T``,
``p_w_b = p_w_c - R_w_b p_b_c``; ``ω_b = R_b_c ω_c``, ``v_b = R_b_c v_c - ω_b × p_b_c``
(``docs/conventions.md``), and the covariances likewise
(:func:`~vislog.estimation.uncertainty.pose_cov_body`,
:func:`~vislog.estimation.uncertainty.velocity_cov_body`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.estimation import discrete
from vislog.estimation._linalg import cross3
from vislog.estimation.uncertainty import pose_cov_body, velocity_cov_body
from vislog.geometry.so3 import euler_zyx_from_matrix, quat_wxyz_from_matrix

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["body_covariances", "body_frame"]


def body_covariances(
    pose_cov_c: FloatArray | None,
    vel_cov_c: FloatArray,
    est: discrete.DiscreteEstimate,
    R_w_b: FloatArray,
    pose_ok: BoolArray,
    vel_ok: BoolArray,
    reference: Reference,
) -> tuple[FloatArray | None, FloatArray | None]:
    """``pose_cov`` and ``velocity_cov`` of :class:`FrameEstimates` from the camera-frame ones
    (:func:`~vislog.estimation.uncertainty.pose_cov_body`, ``velocity_cov_body``), NaN where
    the pose (velocity) is not usable."""
    if pose_cov_c is None:  # no covariances asked for
        return None, None
    assert reference.R_w_c0 is not None
    R_w_c = reference.R_w_c0 @ est.R
    pose_cov = pose_cov_body(pose_cov_c, R_w_c, R_w_b, reference.R_b_c, reference.p_b_c)
    pose_cov[~pose_ok] = np.nan
    velocity_cov = velocity_cov_body(vel_cov_c, reference.R_b_c, reference.p_b_c)
    velocity_cov[~vel_ok] = np.nan
    return pose_cov, velocity_cov


def body_frame(
    est: discrete.DiscreteEstimate,
    omega_c: FloatArray,
    v_c: FloatArray,
    pose_ok: BoolArray,
    vel_ok: BoolArray,
    reference: Reference,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Camera estimates to the body in ``w`` (module docstring): ``p_w_b, R_w_b, q_w_b,
    euler_zyx, ω_b, v_b``, NaN where the pose (or the velocity) is not usable."""
    R_w_c0 = reference.R_w_c0
    p_w_c0 = reference.p_w_c0
    R_b_c = reference.R_b_c
    p_b_c = reference.p_b_c
    assert R_w_c0 is not None and p_w_c0 is not None
    R_w_c = R_w_c0 @ est.R
    p_w_c = est.p @ R_w_c0.T + p_w_c0
    R_w_b = R_w_c @ R_b_c.T
    p_w_b = p_w_c - np.einsum("fij,j->fi", R_w_b, p_b_c)
    omega_b = omega_c @ R_b_c.T
    v_b = v_c @ R_b_c.T - cross3(omega_b, p_b_c)
    for arr in (R_w_b, p_w_b):
        arr[~pose_ok] = np.nan
    for arr in (omega_b, v_b):
        arr[~vel_ok] = np.nan
    R_valid = R_w_b if pose_ok.all() else np.where(pose_ok[:, None, None], R_w_b, np.eye(3))
    q = quat_wxyz_from_matrix(R_valid)
    q[~pose_ok] = np.nan
    eul = euler_zyx_from_matrix(R_valid)
    eul[~pose_ok] = np.nan
    return p_w_b, R_w_b, q, eul, omega_b, v_b
