"""Time series of poses (and optional velocities, plane estimates, statuses) for evaluation.

A :class:`PoseSeries` holds either an estimate table (one row per camera frame) or a ground
truth. Frames and units follow ``docs/conventions.md``: positions ``p_w_b`` in the pad frame
``w`` (NED), m; attitudes ``R_w_b`` as Hamilton quaternions ``(qw, qx, qy, qz)``; velocities in
the body frame (FRD); the plane estimate ``(d, n)`` in the camera frame. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.data import StampedPoses

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
StrArray = NDArray[np.str_]


_G = TypeVar("_G", bound=np.generic)


def _sub(a: NDArray[_G] | None, ix: NDArray[np.intp] | NDArray[np.bool_]) -> NDArray[_G] | None:
    return None if a is None else a[ix]


def _col(a: ArrayLike | None, n: int, width: int | None, name: str) -> FloatArray | None:
    if a is None:
        return None
    arr = np.asarray(a, dtype=np.float64)
    shape = (n,) if width is None else (n, width)
    if arr.shape != shape:
        raise ValueError(f"PoseSeries.{name} must have shape {shape}, got {arr.shape}")
    return arr


@dataclass(frozen=True, slots=True, kw_only=True)
class PoseSeries:
    """Poses over time, with optional body velocities, plane estimates and per-frame statuses.

    Attributes
    ----------
    t_s : (F,) float64
        Time stamps, s.
    p_w_b : (F, 3) float64
        Body origin in the pad frame ``w`` (NED), m. NaN rows are failed frames.
    q_w_b : (F, 4) float64
        ``R_w_b`` as Hamilton quaternions ``(qw, qx, qy, qz)`` (need not be normalised).
    v_b : (F, 3) float64 or None
        Linear velocity in the body frame (FRD), ``R_w_b^T dp_w_b/dt``, m/s.
    omega_b : (F, 3) float64 or None
        Angular velocity in the body frame, rad/s.
    d_m : (F,) float64 or None
        Distance of the camera to the pad plane, m (estimates only).
    n_c : (F, 3) float64 or None
        Pad normal in the camera frame, pointing from the camera toward the pad (estimates only).
    pose_status, velocity_status : (F,) str or None
        ``"ok"`` or a reason string, per frame (estimates only).
    frame : (F,) int64 or None
        Camera frame index.
    t_ns : (F,) int64 or None
        The same stamps as ``t_s`` in integer ns, where the source has them exactly (a log, a
        recording, an estimate table's ``t_ns`` column): association then works on these, exact
        at any magnitude (float64 seconds of an epoch stamp, ~1.7e9 s, resolve only ~0.2 us).
    """

    t_s: FloatArray
    p_w_b: FloatArray
    q_w_b: FloatArray
    v_b: FloatArray | None = None
    omega_b: FloatArray | None = None
    d_m: FloatArray | None = None
    n_c: FloatArray | None = None
    pose_status: StrArray | None = None
    velocity_status: StrArray | None = None
    frame: IntArray | None = None
    t_ns: IntArray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64).ravel()
        n = t.shape[0]
        object.__setattr__(self, "t_s", t)
        for name, width in (("p_w_b", 3), ("q_w_b", 4), ("v_b", 3), ("omega_b", 3), ("n_c", 3)):
            object.__setattr__(self, name, _col(getattr(self, name), n, width, name))
        object.__setattr__(self, "d_m", _col(self.d_m, n, None, "d_m"))
        for name in ("pose_status", "velocity_status"):
            val = getattr(self, name)
            if val is not None:
                arr = np.asarray(val, dtype=np.str_).ravel()
                if arr.shape[0] != n:
                    raise ValueError(f"PoseSeries.{name} has {arr.shape[0]} entries, expected {n}")
                object.__setattr__(self, name, arr)
        if self.frame is not None:
            fr = np.asarray(self.frame, dtype=np.int64).ravel()
            if fr.shape[0] != n:
                raise ValueError(f"PoseSeries.frame has {fr.shape[0]} entries, expected {n}")
            object.__setattr__(self, "frame", fr)
        if self.t_ns is not None:
            tn = np.asarray(self.t_ns).ravel()
            if tn.dtype.kind not in "iu" or tn.shape[0] != n:
                raise ValueError(
                    f"PoseSeries.t_ns must be ({n},) integers, got {tn.dtype} {tn.shape}"
                )
            object.__setattr__(self, "t_ns", tn.astype(np.int64))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def pose_valid(self) -> NDArray[np.bool_]:
        """(F,) True where the position and the quaternion are finite (and the quaternion non-zero)."""
        qn = np.linalg.norm(self.q_w_b, axis=-1)
        return np.all(np.isfinite(self.p_w_b), axis=-1) & np.isfinite(qn) & (qn > 1e-12)

    @property
    def velocity_valid(self) -> NDArray[np.bool_]:
        """(F,) True where the linear or the angular velocity is finite; all False without them."""
        ok = np.zeros(len(self), dtype=bool)
        for arr in (self.v_b, self.omega_b):
            if arr is not None:
                ok |= np.all(np.isfinite(arr), axis=-1)
        return ok

    def take(self, idx: ArrayLike) -> PoseSeries:
        """The rows ``idx`` (integer indices or a boolean mask) as a new series."""
        ix = np.asarray(idx)
        return PoseSeries(
            t_s=self.t_s[ix],
            p_w_b=self.p_w_b[ix],
            q_w_b=self.q_w_b[ix],
            v_b=_sub(self.v_b, ix),
            omega_b=_sub(self.omega_b, ix),
            d_m=_sub(self.d_m, ix),
            n_c=_sub(self.n_c, ix),
            pose_status=_sub(self.pose_status, ix),
            velocity_status=_sub(self.velocity_status, ix),
            frame=_sub(self.frame, ix),
            t_ns=_sub(self.t_ns, ix),
        )

    @classmethod
    def from_trajectory(cls, traj: StampedPoses) -> PoseSeries:
        """A series from :class:`vislog.data.StampedPoses` (``t_s = t_ns * 1e-9``, and ``t_ns``)."""
        return cls(
            t_s=np.asarray(traj.t_ns, dtype=np.float64) * 1e-9,
            t_ns=np.asarray(traj.t_ns, dtype=np.int64),
            p_w_b=traj.p_w_b,
            q_w_b=traj.q_w_b,
            v_b=traj.v_b,
            omega_b=traj.omega_b,
        )
