"""Simulated downward camera: pad features -> noisy pixels and image velocities (numpy only).

Geometry (``docs/conventions.md``): the camera sits at ``p_b_c`` in the body frame with
orientation ``R_b_c`` (default :data:`vislog.geometry.frames.R_B_C_DOWN`), so

.. math::

    p_{w c} = p_{w b} + R_{w b} p_{b c}, \\qquad R_{w c} = R_{w b} R_{b c},
    \\qquad X_c = R_{w c}^T (q_w - p_{w c}).

Image velocities are the exact time derivative of the projection along the true motion
(paper eq. 2, ``dX/dt = -hat(omega_c) X - v_c``):

.. math::

    \\dot X_c = -\\omega_c \\times X_c - R_{w c}^T \\dot p_{w c}, \\quad
    \\dot p_{w c} = v_w + R_{w b} (\\omega_b \\times p_{b c}), \\quad
    \\omega_c = R_{b c}^T \\omega_b,

    \\dot x = (\\dot X_{1:2} - x \\dot Z) / Z,

then through the pinhole (``du = f_x dx_1 + s dx_2``, ``dv = f_y dx_2``) or, with lens
distortion, the directional derivative of :meth:`CameraModel.pixel_from_normalized` along
``dx`` (central difference, relative error ~1e-9).

Noise model (all from one seeded :class:`numpy.random.Generator`): i.i.d. Gaussian pixel noise
``noise_px`` per coordinate; i.i.d. Gaussian image-velocity noise ``flow_noise_pxps`` per
coordinate, by default **numerically equal to** ``noise_px`` (in px/s): the paper's "2 pixels
standard deviation" on the optical flow read in the unit of the measured flow. At 30 Hz that is
a frame-to-frame displacement error of 0.07 px, what a pyramidal KLT tracker reaches on
high-contrast corners; the absolute pixel noise models the (larger) localisation error of a
corner against the stored reference image. The per-frame reading (``noise_px * rate_hz`` =
60 px/s at 2 px, 30 Hz) makes the differential estimate useless for control -- measured with
the default pad and camera: 0.8 m/s mean velocity error at 2 m and 14 m/s at 7 m, against
0.03 m/s and 0.5 m/s with the default -- and is available by setting ``flow_noise_pxps``.
A feature is dropped with probability ``dropout_prob`` per frame, and a whole frame with
probability ``frame_dropout_prob``.
Field-of-view culling keeps features with depth above ``min_depth_m`` whose true *and*
measured pixels lie inside the image.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.data import Reference, TrackLog
from vislog.estimation._linalg import cross3
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import N_W_LEVEL, R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.sim.pad import Pad, default_pad

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Desired (reference) configuration of the body: 2 m above the pad centre, level, yaw 0.
P_DESIRED_W = np.array([0.0, 0.0, -2.0])


def default_camera() -> CameraModel:
    """640 x 480 ideal pinhole, f = 400 px (77 x 62 deg field of view)."""
    return CameraModel.pinhole(400.0, 640, 480)


class _BodyState(Protocol):
    """Anything with the fields of :class:`vislog.sim.state.RigidBodyState`."""

    @property
    def p_w_b(self) -> FloatArray: ...
    @property
    def v_w(self) -> FloatArray: ...
    @property
    def R_w_b(self) -> FloatArray: ...
    @property
    def omega_b(self) -> FloatArray: ...


def camera_pose(
    p_w_b: ArrayLike, R_w_b: ArrayLike, R_b_c: ArrayLike = R_B_C_DOWN, p_b_c: ArrayLike = (0, 0, 0)
) -> tuple[FloatArray, FloatArray]:
    """Camera pose in ``w`` from the body pose; ``(..., 3), (..., 3, 3) -> p_w_c, R_w_c``."""
    p = np.asarray(p_w_b, dtype=np.float64)
    R = np.asarray(R_w_b, dtype=np.float64)
    pbc = np.asarray(p_b_c, dtype=np.float64)
    return p + R @ pbc, R @ np.asarray(R_b_c, dtype=np.float64)


def points_in_camera(points_w: ArrayLike, p_w_c: ArrayLike, R_w_c: ArrayLike) -> FloatArray:
    """``X_c = R_w_c^T (q_w - p_w_c)``: ``(M, 3)`` points, ``(..., 3)``/``(..., 3, 3)`` poses
    -> ``(..., M, 3)`` (m)."""
    q = np.asarray(points_w, dtype=np.float64)
    p = np.asarray(p_w_c, dtype=np.float64)
    R = np.asarray(R_w_c, dtype=np.float64)
    rel = q - p[..., None, :]  # (..., M, 3)
    return np.einsum("...ji,...mj->...mi", R, rel)


def project_points(
    camera: CameraModel, points_w: ArrayLike, p_w_c: ArrayLike, R_w_c: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Pixels and depths of pad points seen from camera poses.

    Parameters
    ----------
    camera : CameraModel
    points_w : (M, 3)
        Points in ``w``, m.
    p_w_c, R_w_c : (..., 3), (..., 3, 3)
        Camera poses in ``w``.

    Returns
    -------
    uv_px : (..., M, 2)
        Pixels (distorted); NaN where the depth is not positive.
    depth_m : (..., M)
        ``Z`` in the camera frame, m.
    """
    X = points_in_camera(points_w, p_w_c, R_w_c)
    Z = X[..., 2]
    safe = np.where(Z > 1e-12, Z, np.nan)
    uv = camera.pixel_from_normalized(X[..., :2] / safe[..., None])
    return uv, Z


def project_velocities(
    camera: CameraModel,
    points_w: ArrayLike,
    p_w_b: ArrayLike,
    v_w: ArrayLike,
    R_w_b: ArrayLike,
    omega_b: ArrayLike,
    R_b_c: ArrayLike = R_B_C_DOWN,
    p_b_c: ArrayLike = (0, 0, 0),
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Pixels, exact pixel velocities and depths of pad points along the body motion.

    Parameters
    ----------
    points_w : (M, 3)
        Points in ``w``, m.
    p_w_b, v_w : (..., 3)
        Body position (m) and velocity ``dp_w_b/dt`` (m/s) in ``w``.
    R_w_b : (..., 3, 3)
        Body orientation.
    omega_b : (..., 3)
        Body angular velocity in ``b``, rad/s.
    R_b_c, p_b_c : (3, 3), (3,)
        Camera mount.

    Returns
    -------
    uv_px : (..., M, 2)
        Pixels.
    duv_pxps : (..., M, 2)
        ``d(u, v)/dt``, px/s (module docstring).
    depth_m : (..., M)
        Depth ``Z``, m.
    """
    R_b_c = np.asarray(R_b_c, dtype=np.float64)
    p_b_c = np.asarray(p_b_c, dtype=np.float64)
    R_w_b = np.asarray(R_w_b, dtype=np.float64)
    omega_b = np.asarray(omega_b, dtype=np.float64)
    p_w_c, R_w_c = camera_pose(p_w_b, R_w_b, R_b_c, p_b_c)
    X = points_in_camera(points_w, p_w_c, R_w_c)
    pdot_w_c = np.asarray(v_w, dtype=np.float64) + np.einsum(
        "...ij,...j->...i", R_w_b, cross3(omega_b, p_b_c)
    )
    v_c = np.einsum("...ji,...j->...i", R_w_c, pdot_w_c)
    omega_c = omega_b @ R_b_c  # R_b_c^T omega_b, batch-safe
    Xdot = -cross3(omega_c[..., None, :], X) - v_c[..., None, :]
    Z = X[..., 2]
    safe = np.where(Z > 1e-12, Z, np.nan)[..., None]
    x = X[..., :2] / safe
    xdot = (Xdot[..., :2] - x * Xdot[..., 2:3]) / safe
    uv = camera.pixel_from_normalized(x)
    if camera.has_distortion:
        speed = np.linalg.norm(xdot, axis=-1, keepdims=True)
        eps = 1e-6 / np.where(speed > 1e-12, speed, 1.0)
        duv = (
            camera.pixel_from_normalized(x + eps * xdot)
            - camera.pixel_from_normalized(x - eps * xdot)
        ) / (2.0 * eps)
    else:
        K = camera.K
        duv = np.stack(
            [K[0, 0] * xdot[..., 0] + K[0, 1] * xdot[..., 1], K[1, 1] * xdot[..., 1]], -1
        )
    return uv, duv, Z


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraSimConfig:
    """Simulated camera: intrinsics, mount, rate and measurement-noise model.

    Attributes
    ----------
    camera : CameraModel
        Intrinsics; default 640 x 480, f = 400 px.
    rate_hz : float
        Frame rate (default 30 Hz, the Berkeley vision system).
    R_b_c, p_b_c : (3, 3), (3,)
        Camera mount in the body frame (default looking down, at the body origin).
    noise_px : float
        Std of the i.i.d. Gaussian pixel noise per coordinate, px (default 2, the paper's).
    flow_noise_pxps : float or None
        Std of the image-velocity noise per coordinate, px/s; ``None``: ``noise_px`` (module
        docstring).
    dropout_prob : float
        Probability that a visible feature is missing from a frame (per feature per frame).
    frame_dropout_prob : float
        Probability that a whole frame is lost (no features at all).
    min_depth_m : float
        Features closer than this along the optical axis are not seen, m.
    quantum_px : float
        The tracker reports pixels (px) and image velocities (px/s) rounded to this step
        (default 1e-4, far below the noise; 0 disables). The logs then hold exactly the values
        the estimators saw in the loop, so re-estimating a log reproduces the in-loop estimates.
    """

    camera: CameraModel = field(default_factory=default_camera)
    rate_hz: float = 30.0
    R_b_c: FloatArray = field(default_factory=lambda: R_B_C_DOWN.copy())
    p_b_c: FloatArray = field(default_factory=lambda: np.zeros(3))
    noise_px: float = 2.0
    flow_noise_pxps: float | None = None
    dropout_prob: float = 0.0
    frame_dropout_prob: float = 0.0
    min_depth_m: float = 0.02
    quantum_px: float = 1e-4

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"camera rate must be positive, got {self.rate_hz}")
        if not (np.isfinite(self.noise_px) and self.noise_px >= 0):
            raise ValueError(f"pixel noise must be >= 0 px, got {self.noise_px}")
        if self.flow_noise_pxps is not None and not (
            np.isfinite(self.flow_noise_pxps) and self.flow_noise_pxps >= 0
        ):
            raise ValueError(f"flow noise must be >= 0 px/s, got {self.flow_noise_pxps}")
        if not (np.isfinite(self.quantum_px) and self.quantum_px >= 0):
            raise ValueError(f"pixel quantum must be >= 0 px, got {self.quantum_px}")
        if not 0.0 <= self.dropout_prob < 1.0:
            raise ValueError(f"dropout probability must be in [0, 1), got {self.dropout_prob}")
        if not 0.0 <= self.frame_dropout_prob < 1.0:
            raise ValueError(
                f"frame dropout probability must be in [0, 1), got {self.frame_dropout_prob}"
            )
        if self.camera.width <= 0 or self.camera.height <= 0:
            raise ValueError("the simulated camera needs an image size (width, height)")
        object.__setattr__(self, "R_b_c", np.asarray(self.R_b_c, dtype=np.float64).reshape(3, 3))
        object.__setattr__(self, "p_b_c", np.asarray(self.p_b_c, dtype=np.float64).reshape(3))

    @property
    def flow_sigma_pxps(self) -> float:
        """The effective image-velocity noise std, px/s."""
        if self.flow_noise_pxps is None:
            return float(self.noise_px)
        return float(self.flow_noise_pxps)


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameMeasurement:
    """What the simulated tracker reports for one frame (K visible features).

    Attributes
    ----------
    t_ns, frame : int
    feature_id : (K,) int64
    uv_px, duv_pxps : (K, 2) float64
        Measured (noisy) pixels and image velocities.
    uv_true_px, duv_true_pxps : (K, 2) float64
        The noise-free values, for evaluation.
    velocity_lag_s : float
        How much older than ``t_ns`` the image velocities are, s: 0 for the exact derivatives
        of points mode; half the frame interval for the backward differences of images in the
        loop (:mod:`vislog.video.sim_camera`), which measure the motion between the two frames.
    """

    t_ns: int
    frame: int
    feature_id: IntArray
    uv_px: FloatArray
    duv_pxps: FloatArray
    uv_true_px: FloatArray
    duv_true_pxps: FloatArray
    velocity_lag_s: float = 0.0

    @property
    def n_features(self) -> int:
        return int(self.feature_id.shape[0])

    def as_tracklog(self) -> TrackLog:
        """This frame as a one-frame :class:`TrackLog` (with image velocities)."""
        k = self.n_features
        return TrackLog(
            t_ns=np.full(k, self.t_ns, dtype=np.int64),
            frame=np.full(k, self.frame, dtype=np.int64),
            feature_id=self.feature_id,
            u_px=self.uv_px[:, 0],
            v_px=self.uv_px[:, 1],
            du_pxps=self.duv_pxps[:, 0],
            dv_pxps=self.duv_pxps[:, 1],
        )


def tracklog_from_frames(frames: list[FrameMeasurement]) -> TrackLog:
    """Concatenate frame measurements into one long-format :class:`TrackLog`."""
    if not frames:
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.int64)
        return TrackLog(t_ns=zi, frame=zi, feature_id=zi, u_px=z, v_px=z, du_pxps=z, dv_pxps=z)
    counts = [f.n_features for f in frames]
    uv = np.concatenate([f.uv_px for f in frames]).reshape(-1, 2)
    duv = np.concatenate([f.duv_pxps for f in frames]).reshape(-1, 2)
    return TrackLog(
        t_ns=np.repeat([f.t_ns for f in frames], counts).astype(np.int64),
        frame=np.repeat([f.frame for f in frames], counts).astype(np.int64),
        feature_id=np.concatenate([f.feature_id for f in frames]).astype(np.int64),
        u_px=uv[:, 0],
        v_px=uv[:, 1],
        du_pxps=duv[:, 0],
        dv_pxps=duv[:, 1],
    )


class CameraSim:
    """Seeded measurement generator for one camera looking at one pad.

    Parameters
    ----------
    config : CameraSimConfig
    pad : Pad, optional
        Defaults to :func:`vislog.sim.pad.default_pad`.
    rng : numpy.random.Generator
        The only source of randomness (noise and dropouts).
    """

    def __init__(
        self, config: CameraSimConfig, rng: np.random.Generator, pad: Pad | None = None
    ) -> None:
        self.config = config
        self.pad = default_pad() if pad is None else pad
        self.rng = rng
        self._frame = 0

    @property
    def camera(self) -> CameraModel:
        return self.config.camera

    def measure(self, t_ns: int, truth: _BodyState) -> FrameMeasurement:
        """Simulate the tracker output of one frame at ``t_ns`` from the true body state.

        The random draws have a fixed size per frame (all M features), so a seed gives the same
        noise sequence whatever is visible.
        """
        cfg = self.config
        M = self.pad.n_features
        uv, duv, Z = _project_frame(
            cfg.camera,
            self.pad.points_w,
            truth.p_w_b,
            truth.v_w,
            truth.R_w_b,
            truth.omega_b,
            cfg.R_b_c,
            cfg.p_b_c,
        )
        noise_uv = self.rng.standard_normal((M, 2)) * cfg.noise_px
        noise_duv = self.rng.standard_normal((M, 2)) * cfg.flow_sigma_pxps
        keep_draw = self.rng.random(M) >= cfg.dropout_prob
        keep_frame = bool(self.rng.random() >= cfg.frame_dropout_prob)
        uv_meas = _quantize(uv + noise_uv, cfg.quantum_px)
        duv_meas = _quantize(duv + noise_duv, cfg.quantum_px)
        # Seen: true and measured pixels in the image (one in_image call on both, stacked; NaN fails
        # its comparisons, so an in-image pixel is finite, and the rows not seen are never
        # read), image velocity finite (np.all over the last axis, without its overhead).
        inside = cfg.camera.in_image(np.concatenate((uv, uv_meas)))  # (2 M,)
        fd = np.isfinite(duv)
        visible = inside[:M] & inside[M:] & fd[:, 0] & fd[:, 1] & (cfg.min_depth_m < Z) & keep_draw
        if not keep_frame:
            visible[:] = False
        frame = self._frame
        self._frame += 1
        seen = np.flatnonzero(visible)  # one index for the five gathers
        return FrameMeasurement(
            t_ns=int(t_ns),
            frame=frame,
            feature_id=self.pad.feature_ids.take(seen),
            uv_px=uv_meas.take(seen, axis=0),
            duv_pxps=duv_meas.take(seen, axis=0),
            uv_true_px=uv.take(seen, axis=0),
            duv_true_pxps=duv.take(seen, axis=0),
        )


def _project_frame(
    camera: CameraModel,
    points_w: FloatArray,
    p_w_b: ArrayLike,
    v_w: ArrayLike,
    R_w_b: ArrayLike,
    omega_b: ArrayLike,
    R_b_c: FloatArray,
    p_b_c: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`project_velocities` of one body state (``(3,)``, ``(3, 3)``), bit for bit.

    Without lens distortion the same operations run on the columns of the ``(M, 3)`` points
    (the 3-vector cross product on floats), about half the numpy calls of the batched function
    (``tests/sim/test_vision_camera.py`` compares them); other shapes and distorting cameras
    take :func:`project_velocities` itself. Returns pixels ``(M, 2)``, pixel velocities
    ``(M, 2)`` px/s and depths ``(M,)`` m.
    """
    p = np.asarray(p_w_b, dtype=np.float64)
    v = np.asarray(v_w, dtype=np.float64)
    R = np.asarray(R_w_b, dtype=np.float64)
    w = np.asarray(omega_b, dtype=np.float64)
    if camera.has_distortion or p.shape != (3,) or R.shape != (3, 3) or w.shape != (3,):
        return project_velocities(camera, points_w, p, v, R, w, R_b_c, p_b_c)
    # camera_pose and points_in_camera
    p_w_c, R_w_c = p + R @ p_b_c, R @ R_b_c
    X = np.einsum("...ji,...mj->...mi", R_w_c, np.asarray(points_w) - p_w_c[None, :])
    w0, w1, w2 = w.tolist()
    q0, q1, q2 = p_b_c.tolist()
    wxq = np.array([w1 * q2 - w2 * q1, w2 * q0 - w0 * q2, w0 * q1 - w1 * q0])
    pdot_w_c = v + np.einsum("...ij,...j->...i", R, wxq)
    v_c0, v_c1, v_c2 = np.einsum("...ji,...j->...i", R_w_c, pdot_w_c).tolist()
    o0, o1, o2 = (w @ R_b_c).tolist()
    X0, X1, Z = X[:, 0], X[:, 1], X[:, 2]
    # Xdot = -(omega_c x X) - v_c, by columns
    Xd0 = -(o1 * Z - o2 * X1) - v_c0
    Xd1 = -(o2 * X0 - o0 * Z) - v_c1
    Xd2 = -(o0 * X1 - o1 * X0) - v_c2
    safe = np.where(Z > 1e-12, Z, np.nan)
    x0, x1 = X0 / safe, X1 / safe
    xd0, xd1 = (Xd0 - x0 * Xd2) / safe, (Xd1 - x1 * Xd2) / safe
    (k00, k01, k02), (_, k11, k12), _ = camera.K.tolist()
    uv = np.empty((X.shape[0], 2))
    uv[:, 0] = k00 * x0 + k01 * x1 + k02
    uv[:, 1] = k11 * x1 + k12
    duv = np.empty((X.shape[0], 2))
    duv[:, 0] = k00 * xd0 + k01 * xd1
    duv[:, 1] = k11 * xd1
    return uv, duv, Z


class MeasurementSource(Protocol):
    """What a vision observer measures a camera frame with (``Scenario.vision``).

    :class:`CameraSim` (``vision = "points"``: projected pad features plus noise) is one; the
    image-based source of ``vision = "images"`` (a rendered image whose features the video front
    end finds) lives above the core, in :mod:`vislog.video.sim_camera`, because it needs OpenCV,
    and reaches the observers through :func:`vislog.sim.observers.build_observer`'s
    ``measurement_source``.

    Attributes
    ----------
    config : CameraSimConfig
        The camera (intrinsics, mount, rate) and the additive noise model.
    pad : Pad
        The pad whose features are measured (ids and positions in ``w``).
    """

    config: CameraSimConfig
    pad: Pad

    @property
    def camera(self) -> CameraModel: ...

    def measure(self, t_ns: int, truth: _BodyState) -> FrameMeasurement:
        """The features found in the frame taken at ``t_ns`` (ns) from the true state ``truth``
        (pixels ``(K, 2)``, image velocities ``(K, 2)`` px/s, by feature id)."""
        ...


#: Builds the measurement source of ``vision = "images"``: ``(config, rng, pad, reference) ->
#: MeasurementSource``, with ``rng`` the camera's seeded generator and ``reference`` the stored
#: reference the estimators use (:func:`vislog.sim.observers.build_observer`).
MeasurementSourceFactory = Callable[
    [CameraSimConfig, np.random.Generator, Pad, Reference], MeasurementSource
]


def quantize(a: FloatArray, quantum: float) -> FloatArray:
    """Round to multiples of ``quantum`` (``round(a / quantum) * quantum``; 0: unchanged)."""
    if quantum <= 0:
        return a
    return np.round(a / quantum) * quantum


_quantize = quantize


def make_reference(
    camera: CameraModel | None = None,
    pad: Pad | None = None,
    *,
    R_b_c: ArrayLike = R_B_C_DOWN,
    p_b_c: ArrayLike = (0.0, 0.0, 0.0),
    p_d_w: ArrayLike = P_DESIRED_W,
    yaw_d: float = 0.0,
    image_path: str | None = None,
) -> Reference:
    """The stored reference image: noise-free pixels of the pad seen from the desired pose.

    The body is at ``p_d_w`` (default ``(0, 0, -2)`` m), level, with yaw ``yaw_d``; only the
    features inside the image are stored. The reference camera ``c0`` then has
    ``R_w_c0 = R_w_d R_b_c``, ``p_w_c0 = p_d + R_w_d p_b_c``, distance ``d0 = -z(p_w_c0)`` to the
    level pad and normal ``n_c0 = R_w_c0^T (0, 0, 1)``.
    """
    camera = default_camera() if camera is None else camera
    pad = default_pad() if pad is None else pad
    R_w_d = matrix_from_euler_zyx(0.0, 0.0, yaw_d)
    p_w_c0, R_w_c0 = camera_pose(np.asarray(p_d_w, dtype=np.float64), R_w_d, R_b_c, p_b_c)
    d0 = -float(p_w_c0[2])
    if d0 <= 0:
        raise ValueError(f"the reference camera must be above the pad (z < 0), got z = {-d0}")
    uv, Z = project_points(camera, pad.points_w, p_w_c0, R_w_c0)
    seen = (Z > 0) & np.all(np.isfinite(uv), axis=-1) & camera.in_image(np.nan_to_num(uv, nan=-1e9))
    return Reference(
        distance_m=d0,
        normal_c0=R_w_c0.T @ N_W_LEVEL,
        feature_ids=pad.feature_ids[seen],
        uv_px=uv[seen],
        R_w_c0=R_w_c0,
        p_w_c0=p_w_c0,
        R_b_c=np.asarray(R_b_c, dtype=np.float64),
        p_b_c=np.asarray(p_b_c, dtype=np.float64),
        image_path=image_path,
    )
