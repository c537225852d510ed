"""Per-frame Cramér-Rao bounds of the pose and velocity of a simulated flight (test oracle).

Independent of vislog's estimators: only the camera model, the reference's pad geometry and the
true states enter. ``C_f = σ² (Jᵀ J)⁻¹`` with ``J`` the Jacobian of the pinhole projections of
the features observed in frame ``f`` with respect to (position, rotation), and likewise for the
image velocities with respect to (linear, angular velocity) at the known pose.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import exp_so3, matrix_from_quat_wxyz

FloatArray = NDArray[np.float64]


def _xyz(t: Mapping[str, NDArray[np.generic]], keys: tuple[str, str, str]) -> FloatArray:
    return np.stack([np.asarray(t[k], dtype=np.float64) for k in keys], axis=1)


def pose_velocity_crlb(
    tk: TrackLog,
    cam: CameraModel,
    ref: Reference,
    truth: Mapping[str, NDArray[np.generic]],
    *,
    noise_px: float,
    flow_noise_pxps: float,
) -> dict[str, FloatArray]:
    """Per-frame Cramér-Rao bounds (traces, m², rad², (m/s)², (rad/s)²) of pose and velocity.

    ``truth`` holds one row per camera frame (table columns ``t_s, x_m, ..., qw, ...``); keys of
    the result: ``pose_lin``, ``pose_rot``, ``vel_lin``, ``vel_rot``, each ``(F,)``.

    Pad points: the reference features back-projected onto the pad plane from the reference
    pose (``p_w_c0 = (0, 0, -d0)``, ``R_w_c0 = R_b_c``, pinhole camera without distortion).
    Pose Jacobian by central differences of the projection w.r.t. ``p_w_b`` and a right
    rotation increment ``R_w_b exp(δθ)``; velocity Jacobian w.r.t. ``(v_b, ω_b)`` (the image
    velocity is linear in them).
    """
    assert np.allclose(cam.D, 0.0)
    K = cam.K
    d0 = ref.distance_m
    x0 = np.c_[ref.uv_px, np.ones(len(ref.uv_px))] @ np.linalg.inv(K).T
    X_w = (d0 * x0) @ R_B_C_DOWN.T + np.array([0.0, 0.0, -d0])
    assert np.allclose(X_w[:, 2], 0.0, atol=1e-9)
    P = _xyz(truth, ("x_m", "y_m", "z_m"))
    R = matrix_from_quat_wxyz(np.stack([truth[k] for k in ("qw", "qx", "qy", "qz")], 1))
    t_ns = np.rint(np.asarray(truth["t_s"], dtype=np.float64) * 1e9).astype(np.int64)
    F, N = P.shape[0], X_w.shape[0]

    def pix(Pb: FloatArray, Rb: FloatArray) -> FloatArray:
        Rc = Rb @ R_B_C_DOWN
        Xc = np.einsum("fji,nj->fni", Rc, X_w) - np.einsum("fji,fj->fi", Rc, Pb)[:, None]
        return K[0, 0] * Xc[..., :2] / Xc[..., 2:3]

    h = 1e-6
    Jp = np.empty((F, N, 2, 6))
    Jv = np.empty((F, N, 2, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        Rp, Rm = R @ exp_so3(d[3:]), R @ exp_so3(-d[3:])
        Jp[..., k] = (pix(P + d[:3], Rp) - pix(P - d[:3], Rm)) / (2 * h)
        dv = np.einsum("fij,j->fi", R, d[:3])  # body-frame velocity, dt = 1
        Jv[..., k] = (pix(P + dv, Rp) - pix(P - dv, Rm)) / (2 * h)
    seen = np.isfinite(tk.u_px) & np.isfinite(tk.v_px)
    obs = np.zeros((F, N), dtype=bool)
    row = np.searchsorted(t_ns, tk.t_ns[seen])
    col = np.searchsorted(ref.feature_ids, tk.feature_id[seen])
    assert np.array_equal(t_ns[row], tk.t_ns[seen])
    assert np.array_equal(ref.feature_ids[col], tk.feature_id[seen])
    obs[row, col] = True
    out: dict[str, FloatArray] = {}
    for name, J, sigma in (("pose", Jp, noise_px), ("vel", Jv, flow_noise_pxps)):
        Jm = (J * obs[..., None, None]).reshape(F, 2 * N, 6)
        C = sigma**2 * np.linalg.inv(np.einsum("fki,fkj->fij", Jm, Jm))
        out[name + "_lin"] = np.trace(C[:, :3, :3], axis1=1, axis2=2)
        out[name + "_rot"] = np.trace(C[:, 3:, 3:], axis1=1, axis2=2)
    return out
