"""Synthetic planar scenes with exact ground truth, for tests and benchmarks (numpy only).

:func:`synthetic_flight` flies a camera-carrying body over a textured pad (points on ``z = 0``)
along a smooth trajectory and returns the track log (with exact image velocities), the truth and
the reference, all consistent with ``docs/conventions.md``. Noise is added only through the
given ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, StampedPoses, TrackLog
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import hat, matrix_from_euler_zyx, quat_wxyz_from_matrix

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SyntheticFlight:
    tracks: TrackLog
    truth: StampedPoses
    reference: Reference
    camera: CameraModel
    pad_points_w: FloatArray
    R_w_b: FloatArray


def pad_grid(n_side: int = 5, half_size_m: float = 1.0) -> FloatArray:
    """``n_side²`` points on a square grid on the pad plane ``z = 0`` (m); ``(N, 3)``."""
    g = np.linspace(-half_size_m, half_size_m, n_side)
    X, Y = np.meshgrid(g, g, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)


def project_points(
    camera: CameraModel,
    p_w_b: FloatArray,
    R_w_b: FloatArray,
    points_w: FloatArray,
    v_w: FloatArray | None = None,
    omega_b: FloatArray | None = None,
    R_b_c: FloatArray = R_B_C_DOWN,
) -> tuple[FloatArray, FloatArray | None, FloatArray]:
    """Pixels (and exact pixel velocities) of world points seen from body poses.

    Returns ``uv (F, N, 2)``, ``duv (F, N, 2)`` (px/s, or None) and depths ``Z (F, N)``.
    """
    R_w_c = R_w_b @ R_b_c
    X = np.einsum("fji,fnj->fni", R_w_c, points_w[None] - p_w_b[:, None])
    uv = camera.project(X)
    if v_w is None or omega_b is None:
        return uv, None, X[..., 2]
    # Camera velocities in the camera frame (paper convention X' = -(w^ X + v)).
    omega_c = omega_b @ R_b_c  # R_b_c^T omega_b
    v_c = np.einsum("fji,fj->fi", R_w_c, v_w)
    Xd = -(np.einsum("fij,fnj->fni", hat(omega_c), X) + v_c[:, None])
    Z = X[..., 2:3]
    xy = X[..., :2] / Z
    xyd = (Xd[..., :2] - xy * Xd[..., 2:3]) / Z
    h = 1e-6
    duv = (
        camera.pixel_from_normalized(xy + h * xyd) - camera.pixel_from_normalized(xy - h * xyd)
    ) / (2 * h)
    return uv, duv, X[..., 2]


def synthetic_flight(
    n_frames: int = 300,
    *,
    rate_hz: float = 30.0,
    camera: CameraModel | None = None,
    points_w: FloatArray | None = None,
    d0: float = 2.0,
    noise_px: float = 0.0,
    flow_noise_pxps: float = 0.0,
    rng: np.random.Generator | None = None,
    start_p_w_b: tuple[float, float, float] = (1.0, 0.5, -4.0),
) -> SyntheticFlight:
    """A smooth spiral descent over a pad toward the reference pose ``(0, 0, -d0)``.

    The body starts at ``start_p_w_b``, yaws and rocks a little (a few degrees of roll and
    pitch), and ends near the reference. Features outside the image are dropped.
    """
    cam = camera if camera is not None else CameraModel.pinhole(400.0, 640, 480)
    pts = pad_grid() if points_w is None else np.asarray(points_w, dtype=np.float64)
    gen = rng if rng is not None else np.random.default_rng(0)
    t = np.arange(n_frames) / rate_hz
    T = max(t[-1], 1e-9)
    s = t / T
    p0 = np.asarray(start_p_w_b)
    p1 = np.array([0.0, 0.0, -d0])
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    wob = 0.15 * np.sin(2 * np.pi * s)
    dwob = 0.15 * 2 * np.pi * np.cos(2 * np.pi * s) / T
    p = p0 + (p1 - p0) * blend[:, None]
    p[:, 0] += wob
    p[:, 1] += 0.5 * wob
    v_w = (p1 - p0) * dblend[:, None]
    v_w[:, 0] += dwob
    v_w[:, 1] += 0.5 * dwob
    roll = 0.05 * np.sin(2 * np.pi * 0.3 * t)
    pitch = 0.04 * np.cos(2 * np.pi * 0.2 * t)
    yaw = 0.4 * (1 - blend)
    R = matrix_from_euler_zyx(roll, pitch, yaw)
    # omega_b from hat(omega_b) = R^T dR/dt, by central differences of the analytic angles.
    h = 1e-6
    tp, tm = t + h, t - h
    Rp = matrix_from_euler_zyx(
        0.05 * np.sin(2 * np.pi * 0.3 * tp),
        0.04 * np.cos(2 * np.pi * 0.2 * tp),
        0.4 * (1 - _blend(tp / T)),
    )
    Rm = matrix_from_euler_zyx(
        0.05 * np.sin(2 * np.pi * 0.3 * tm),
        0.04 * np.cos(2 * np.pi * 0.2 * tm),
        0.4 * (1 - _blend(tm / T)),
    )
    return _observe(cam, pts, t, p, R, Rp, Rm, h, v_w, d0, noise_px, flow_noise_pxps, gen)


def _observe(
    cam: CameraModel,
    pts: FloatArray,
    t: FloatArray,
    p: FloatArray,
    R: FloatArray,
    Rp: FloatArray,
    Rm: FloatArray,
    h: float,
    v_w: FloatArray,
    d0: float,
    noise_px: float,
    flow_noise_pxps: float,
    gen: np.random.Generator,
) -> SyntheticFlight:
    """The tracks, truth and reference of a flight given its path.

    ``t`` (F,) s; ``p`` (F, 3) m and ``R`` (F, 3, 3) the body pose in the pad frame (NED);
    ``Rp``, ``Rm`` the attitude at ``t +- h`` (``omega_b`` from ``hat(omega_b) = R^T dR/dt`` by
    central differences); ``v_w`` (F, 3) m/s. Pixel and flow noise are drawn from ``gen`` in
    that order. The reference is the noise-free view from ``(0, 0, -d0)``, level, yaw 0.
    """
    W = np.swapaxes(R, 1, 2) @ (Rp - Rm) / (2 * h)
    omega_b = 0.5 * np.stack(
        [W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], 1
    )
    uv, duv, Z = project_points(cam, p, R, pts, v_w, omega_b)
    assert duv is not None
    F, N = uv.shape[:2]
    visible = cam.in_image(uv) & (Z > 0)
    if noise_px > 0:
        uv = uv + gen.normal(0.0, noise_px, uv.shape)
    if flow_noise_pxps > 0:
        duv = duv + gen.normal(0.0, flow_noise_pxps, duv.shape)
    fr = np.repeat(np.arange(F), N).reshape(F, N)
    ids = np.broadcast_to(np.arange(N), (F, N))
    t_ns = np.round(t * 1e9).astype(np.int64)
    tn = np.broadcast_to(t_ns[:, None], (F, N))
    tracks = TrackLog(
        t_ns=tn[visible], frame=fr[visible], feature_id=ids[visible],
        u_px=uv[..., 0][visible], v_px=uv[..., 1][visible],
        du_pxps=duv[..., 0][visible], dv_pxps=duv[..., 1][visible],
    )  # fmt: skip
    uv0, _, _ = project_points(cam, np.array([[0.0, 0.0, -d0]]), np.eye(3)[None], pts)
    ref = Reference(distance_m=d0, feature_ids=np.arange(N), uv_px=uv0[0])
    v_b = np.einsum("fji,fj->fi", R, v_w)
    truth = StampedPoses(
        t_ns=t_ns, p_w_b=p, q_w_b=quat_wxyz_from_matrix(R), v_b=v_b, omega_b=omega_b
    )
    return SyntheticFlight(
        tracks=tracks, truth=truth, reference=ref, camera=cam, pad_points_w=pts, R_w_b=R
    )


def _blend(s: FloatArray) -> FloatArray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _logistic(t: FloatArray, t0: float, width_s: float) -> FloatArray:
    return 1.0 / (1.0 + np.exp(-(t - t0) / width_s))


def _manoeuvre_path(t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Position ``(F, 3)`` (m, NED) and ZYX angles ``(F, 3)`` (rad) of the manoeuvring flight."""
    # Sideways jinks of 0.5-0.6 m in about half a second (peak accelerations near 4 m/s^2), a
    # slow weave, two descents of 1.2 m, one quick, and sharp yaw steps.
    x = 0.3 * np.sin(2 * np.pi * t / 6.0) + 0.5 * _logistic(t, 5.0, 0.25)
    x -= 0.6 * _logistic(t, 11.0, 0.2)
    y = 0.25 * np.sin(2 * np.pi * t / 4.0) - 0.5 * _logistic(t, 8.0, 0.25)
    y += 0.5 * _logistic(t, 14.0, 0.2)
    z = -5.0 + 1.2 * _logistic(t, 7.0, 0.3) + 1.2 * _logistic(t, 12.5, 0.2)
    yaw = 0.3 * np.sin(2 * np.pi * t / 7.0) + 0.6 * _logistic(t, 4.0, 0.15)
    yaw -= 0.9 * _logistic(t, 10.0, 0.15)
    return np.stack([x, y, z], axis=1), yaw


def manoeuvring_flight(
    n_frames: int = 540,
    *,
    rate_hz: float = 30.0,
    noise_px: float = 0.0,
    flow_noise_pxps: float = 0.0,
    rng: np.random.Generator | None = None,
) -> SyntheticFlight:
    """A hovering multirotor's flight with sharp manoeuvres over a 7 x 7 point pad, exact truth.

    Quick sideways jinks (0.5 m in about 0.5 s), two drops of 1.2 m (5 m down to 2.6 m), yaw steps of 0.6-0.9 rad
    in a few tenths of a second; roll and pitch follow the horizontal acceleration as a
    multirotor's do (``roll = a_y / g``, ``pitch = -a_x / g`` in the yaw-rotated frame).
    Velocities and rates are exact derivatives (central differences, step 1e-5 s, of the
    analytic path). Noise enters only through ``rng``, as in :func:`synthetic_flight`.
    """
    cam = CameraModel.pinhole(400.0, 640, 480)
    pts = pad_grid(7, 1.5)
    gen = rng if rng is not None else np.random.default_rng(0)
    t = np.arange(n_frames) / rate_hz
    h = 1e-5

    def attitude(tt: FloatArray) -> tuple[FloatArray, FloatArray]:
        p, yaw = _manoeuvre_path(tt)
        a = (_manoeuvre_path(tt + 1e-3)[0] - 2 * p + _manoeuvre_path(tt - 1e-3)[0]) / 1e-6
        c, s = np.cos(yaw), np.sin(yaw)
        ax_h = c * a[:, 0] + s * a[:, 1]
        ay_h = -s * a[:, 0] + c * a[:, 1]
        return p, matrix_from_euler_zyx(ay_h / 9.81, -ax_h / 9.81, yaw)

    p, R = attitude(t)
    (pp, Rp), (pm, Rm) = attitude(t + h), attitude(t - h)
    v_w = (pp - pm) / (2 * h)
    d0 = 2.0
    return _observe(cam, pts, t, p, R, Rp, Rm, h, v_w, d0, noise_px, flow_noise_pxps, gen)
