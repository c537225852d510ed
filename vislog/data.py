"""Domain records shared by the core, I/O and CLI layers (numpy only).

Every record is a frozen dataclass of numpy arrays. Shapes, frames and units are in the field
names and in ``docs/conventions.md``; times are ``int64`` nanoseconds (``t_ns``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.board import Board, Charuco, Chessboard
from vislog.geometry.camera import CameraModel
from vislog.geometry.circlegrid import CircleGrid
from vislog.geometry.frames import R_B_C_DOWN

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _as_float(a: object, shape: tuple[int, ...] | None = None, name: str = "array") -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def in_frame_order(frame: IntArray, feature_id: IntArray) -> bool:
    """Whether each ``(frame, feature_id)`` pair comes after the one before it.

    That is, sorted by frame, then feature id, with no pair twice: the order of a
    :class:`TrackLog` as the readers return it. ``frame`` and ``feature_id`` are ``(K,)``.
    """
    d_fr = np.diff(frame)
    return bool(np.all((d_fr > 0) | ((d_fr == 0) & (np.diff(feature_id) > 0))))


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackLog:
    """Feature observations in long format: one entry per (frame, feature).

    Attributes
    ----------
    t_ns : (K,) int64
        Acquisition time of the observation's camera frame, ns.
    frame : (K,) int64
        Camera frame index.
    feature_id : (K,) int64
        Id of the tracked feature (the same id as in the reference's ``features``).
    u_px, v_px : (K,) float64
        Pixel coordinates (column, row), distorted (as measured).
    du_pxps, dv_pxps : (K,) float64 or None
        Measured image velocities, px/s; ``None`` when the tracker gave none.
    sigma_px : (K,) float64 or None
        Standard deviation of each observation's pixel position, px, per image axis (the front
        ends' corner uncertainty, ``docs/video.md``); NaN where unknown, ``None`` when no entry
        is known. The refinement weights each corner's residual by ``1 / sigma_px**2``.
    """

    t_ns: IntArray
    frame: IntArray
    feature_id: IntArray
    u_px: FloatArray
    v_px: FloatArray
    du_pxps: FloatArray | None = None
    dv_pxps: FloatArray | None = None
    sigma_px: FloatArray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.frame).shape[0]
        for name in ("t_ns", "frame", "feature_id"):
            arr = np.asarray(getattr(self, name), dtype=np.int64).ravel()
            if arr.shape[0] != n:
                raise ValueError(f"TrackLog.{name} has {arr.shape[0]} entries, expected {n}")
            object.__setattr__(self, name, arr)
        for name in ("u_px", "v_px", "du_pxps", "dv_pxps", "sigma_px"):
            val = getattr(self, name)
            if val is None:
                continue
            farr = np.asarray(val, dtype=np.float64).ravel()
            if farr.shape[0] != n:
                raise ValueError(f"TrackLog.{name} has {farr.shape[0]} entries, expected {n}")
            object.__setattr__(self, name, farr)
        if (self.du_pxps is None) != (self.dv_pxps is None):
            raise ValueError("TrackLog needs both du_pxps and dv_pxps, or neither")

    @property
    def n_observations(self) -> int:
        return int(self.frame.shape[0])

    @property
    def has_velocities(self) -> bool:
        return self.du_pxps is not None

    @property
    def has_sigma(self) -> bool:
        """Whether the log carries a per-observation pixel sigma (the ``sigma_px`` column)."""
        return self.sigma_px is not None


@dataclass(frozen=True, slots=True, kw_only=True)
class Reference:
    """The stored reference image of the pad and what is known about where it was taken.

    Attributes
    ----------
    distance_m : float
        ``d0``: distance of the reference camera ``c0`` to the pad plane, m.
    normal_c0 : (3,) float64
        Unit pad normal in ``c0``, pointing from the camera toward the pad.
    feature_ids : (M,) int64
        Ids of the features seen in the reference image.
    uv_px : (M, 2) float64
        Their pixel coordinates in the reference image (same camera as the log).
    R_w_c0 : (3, 3) float64
        Orientation of ``c0`` in the pad frame ``w``. Default ``R_b_c`` (body level, yaw 0).
    p_w_c0 : (3,) float64
        Position of ``c0`` in ``w``, m. Default ``(0, 0, -d0)``.
    R_b_c : (3, 3) float64
        Camera mount: orientation of the camera in the body frame. Default: looking down.
    p_b_c : (3,) float64
        Camera position in the body frame, m. Default 0.
    image_path : str or None
        Path of the reference image (for video ingest), absolute or relative to the cwd.
    xy_c0 : (M, 2) float64 or None
        Normalized (undistorted) reference image points ``x0`` of the features, when the
        reference comes from pad geometry (``pad_points`` or ``board`` in ``reference.yaml``):
        the estimators then use them as they are instead of undistorting ``uv_px``, whose rows
        are NaN until a calibration is known (:meth:`with_pixels`).
    pad_xy_m : (M, 2) float64 or None
        The features' positions on the pad plane ``z = 0`` of ``w`` (north, east), m, when known.
    board : vislog.geometry.board.Board or None
        The fiducial board the features are the corners of (``docs/conventions.md``).
    chessboard : vislog.geometry.board.Chessboard or None
        The chessboard target the features are the inner corners of (``docs/conventions.md``).
    charuco : vislog.geometry.board.Charuco or None
        The ChArUco board the features are the ChArUco corners of (``docs/conventions.md``).
    circlegrid : vislog.geometry.circlegrid.CircleGrid or None
        The circle grid the features are the circle centres of (``docs/conventions.md``).
    """

    distance_m: float
    normal_c0: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    feature_ids: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    uv_px: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    R_w_c0: FloatArray | None = None
    p_w_c0: FloatArray | None = None
    R_b_c: FloatArray = field(default_factory=lambda: R_B_C_DOWN.copy())
    p_b_c: FloatArray = field(default_factory=lambda: np.zeros(3))
    image_path: str | None = None
    xy_c0: FloatArray | None = None
    pad_xy_m: FloatArray | None = None
    board: Board | None = None
    chessboard: Chessboard | None = None
    charuco: Charuco | None = None
    circlegrid: CircleGrid | None = None

    def __post_init__(self) -> None:
        d0 = float(self.distance_m)
        if not np.isfinite(d0) or d0 <= 0:
            raise ValueError(
                f"reference distance_m must be a positive number, got {self.distance_m!r}"
            )
        n = _as_float(self.normal_c0, (3,), "normal_c0")
        norm = float(np.linalg.norm(n))
        if not np.isfinite(norm) or norm < 1e-9:
            raise ValueError("reference normal_c0 must be a non-zero 3-vector")
        ids = np.asarray(self.feature_ids, dtype=np.int64).ravel()
        uv = _as_float(self.uv_px).reshape(-1, 2)
        for name in ("xy_c0", "pad_xy_m"):
            val = getattr(self, name)
            if val is not None:
                object.__setattr__(self, name, _as_float(val, (ids.shape[0], 2), name))
        if self.xy_c0 is not None and uv.shape[0] == 0:
            uv = np.full((ids.shape[0], 2), np.nan)
        if uv.shape[0] != ids.shape[0]:
            raise ValueError("reference feature_ids and uv_px differ in length")
        # A set, not np.unique: numpy 2's unique imports numpy.ma (10 ms) on its first call.
        if len(set(ids.tolist())) != ids.size:
            raise ValueError("reference feature ids must be unique")
        R_b_c = _as_float(self.R_b_c, (3, 3), "R_b_c")
        R_w_c0 = R_b_c.copy() if self.R_w_c0 is None else _as_float(self.R_w_c0, (3, 3), "R_w_c0")
        p_w_c0 = (
            np.array([0.0, 0.0, -d0])
            if self.p_w_c0 is None
            else _as_float(self.p_w_c0, (3,), "p_w_c0")
        )
        for name, R in (("R_b_c", R_b_c), ("R_w_c0", R_w_c0)):
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
                raise ValueError(f"reference {name} must be a rotation matrix")
        object.__setattr__(self, "distance_m", d0)
        object.__setattr__(self, "normal_c0", n / norm)
        object.__setattr__(self, "feature_ids", ids)
        object.__setattr__(self, "uv_px", uv)
        object.__setattr__(self, "R_b_c", R_b_c)
        object.__setattr__(self, "R_w_c0", R_w_c0)
        object.__setattr__(self, "p_w_c0", p_w_c0)
        object.__setattr__(self, "p_b_c", _as_float(self.p_b_c, (3,), "p_b_c"))

    def with_pixels(self, camera: CameraModel) -> Reference:
        """This reference with ``uv_px`` projected from ``xy_c0`` through ``camera`` (its
        distortion included); unchanged when it has no ``xy_c0``."""
        if self.xy_c0 is None:
            return self
        return replace(self, uv_px=camera.pixel_from_normalized(self.xy_c0))


@dataclass(frozen=True, slots=True, kw_only=True)
class StampedPoses:
    """Body poses (and optionally body velocities) stamped in ns, in the pad frame ``w``.

    The logged form of a ground truth or an estimate (``/truth/*``, ``/vislog/estimate/*`` of
    the MCAP log); :class:`vislog.evaluation.series.PoseSeries` is the form ``vislog report``
    compares (seconds, statuses). Also importable under its old name ``Trajectory``.

    Attributes
    ----------
    t_ns : (F,) int64
        Time stamps, ns.
    p_w_b : (F, 3) float64
        Body origin in ``w`` (NED), m.
    q_w_b : (F, 4) float64
        Body orientation ``R_w_b`` as Hamilton quaternions ``(qw, qx, qy, qz)``.
    v_b : (F, 3) float64 or None
        Linear velocity in the body frame, ``R_w_b^T dp_w_b/dt``, m/s.
    omega_b : (F, 3) float64 or None
        Angular velocity in the body frame, ``hat(omega_b) = R_w_b^T dR_w_b/dt``, rad/s.
    """

    t_ns: IntArray
    p_w_b: FloatArray
    q_w_b: FloatArray
    v_b: FloatArray | None = None
    omega_b: FloatArray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_ns, dtype=np.int64).ravel()
        n = t.shape[0]
        object.__setattr__(self, "t_ns", t)
        object.__setattr__(self, "p_w_b", _as_float(self.p_w_b, (n, 3), "p_w_b"))
        object.__setattr__(self, "q_w_b", _as_float(self.q_w_b, (n, 4), "q_w_b"))
        for name in ("v_b", "omega_b"):
            val = getattr(self, name)
            if val is not None:
                object.__setattr__(self, name, _as_float(val, (n, 3), name))

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


#: Old name of :class:`StampedPoses`, kept for existing callers.
Trajectory = StampedPoses
