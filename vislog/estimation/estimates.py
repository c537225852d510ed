"""The pipeline's per-frame result table: :class:`FrameEstimates`, its columns, and joining chunks.

Split from :mod:`vislog.estimation.pipeline` (which re-exports every name here); the columns are
a contract (``docs/cli.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.estimation.status import reasons, status_names, usable

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["COLUMNS", "DIAGNOSTICS", "STD_COLUMNS", "FrameEstimates", "concat_estimates"]

#: The output table's leading columns, in order (a contract: docs/cli.md).
COLUMNS = (
    "t_s", "frame", "n_features", "pose_status", "velocity_status",
    "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "roll_rad", "pitch_rad", "yaw_rad",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
    "d_m", "nx", "ny", "nz",
)  # fmt: skip
#: Diagnostics that follow the leading columns.
DIAGNOSTICS = (
    "t_ns", "pose_cond", "velocity_cond", "reproj_rms_px", "n_inliers", "n_velocities",
    "pose_solution", "pose_score", "pose_runner_up_score",
    "velocity_solution", "velocity_score", "velocity_runner_up_score", "refine_iterations",
)  # fmt: skip
#: 1-sigma columns after the diagnostics: square roots of the diagonals of
#: :attr:`FrameEstimates.pose_cov` and :attr:`FrameEstimates.velocity_cov`, in their order.
STD_COLUMNS = (
    "x_std_m", "y_std_m", "z_std_m", "rx_std_rad", "ry_std_rad", "rz_std_rad",
    "vx_std_mps", "vy_std_mps", "vz_std_mps", "wx_std_radps", "wy_std_radps", "wz_std_radps",
)  # fmt: skip


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameEstimates:
    """Per-frame estimates of a log; arrays over frames ``F``.

    ``.ok`` is True where both the pose and the velocity are usable (``.pose_ok``,
    ``.velocity_ok`` each alone); ``.reason()`` says why not.

    Attributes
    ----------
    frame, t_ns : (F,) int64
        Frame index and time stamp (ns) of the frame's first observation.
    n_features : (F,) int64
        Valid features matched to the reference.
    pose_code, velocity_code : (F,) int8
        :class:`~vislog.estimation.status.Status` codes.
    p_w_b : (F, 3)
        Body position in the pad frame ``w`` (NED), m.
    R_w_b : (F, 3, 3), q_w_b : (F, 4), euler_zyx : (F, 3)
        Body attitude: matrix, quaternion ``(qw, qx, qy, qz)``, ``(roll, pitch, yaw)`` rad.
    v_b : (F, 3), omega_b : (F, 3)
        Body linear (m/s) and angular (rad/s) velocity in the body frame (FRD).
    d_m : (F,), n_c : (F, 3)
        Distance of the camera to the pad plane (m) and the pad normal in the camera frame.
    diagnostics : dict[str, ndarray]
        See :data:`DIAGNOSTICS`.
    pose_cov : (F, 6, 6), optional
        Covariance of the pose error ``[δθ_b (rad), δp_w (m)]`` with
        ``R_w_b,true = R_w_b exp(δθ_b)`` (body frame FRD, right perturbation) and
        ``p_w_b,true = p_w_b + δp_w`` (pad frame ``w``, NED); NaN where the pose is not usable
        (:mod:`vislog.estimation.uncertainty`). None only for directly built instances.
    velocity_cov : (F, 6, 6), optional
        Covariance of ``[v_b (m/s), ω_b (rad/s)]`` (body frame); NaN where the velocity is not
        usable, and with ``velocity_method="eight-point"``.
    """

    frame: IntArray
    t_ns: IntArray
    n_features: IntArray
    pose_code: NDArray[np.int8]
    velocity_code: NDArray[np.int8]
    p_w_b: FloatArray
    R_w_b: FloatArray
    q_w_b: FloatArray
    euler_zyx: FloatArray
    v_b: FloatArray
    omega_b: FloatArray
    d_m: FloatArray
    n_c: FloatArray
    diagnostics: dict[str, NDArray[np.generic]]
    pose_cov: FloatArray | None = None
    velocity_cov: FloatArray | None = None

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    @property
    def ok(self) -> BoolArray:
        """``(F,)`` True where both the pose and the velocity are usable."""
        return self.pose_ok & self.velocity_ok

    @property
    def pose_ok(self) -> BoolArray:
        """``(F,)`` True where the pose status is usable."""
        return usable(self.pose_code)

    @property
    def velocity_ok(self) -> BoolArray:
        """``(F,)`` True where the velocity status is usable."""
        return usable(self.velocity_code)

    @property
    def pose_status(self) -> NDArray[np.str_]:
        """``(F,)`` table strings of the pose statuses (``"ok"``, ...)."""
        return status_names(self.pose_code)

    @property
    def velocity_status(self) -> NDArray[np.str_]:
        """``(F,)`` table strings of the velocity statuses."""
        return status_names(self.velocity_code)

    def reason(self) -> NDArray[np.str_]:
        """Why each frame is not :attr:`ok`, in words.

        Returns
        -------
        (F,) str
            ``"ok"``, or ``"pose: <reason>"`` and/or ``"velocity: <reason>"`` (joined by
            ``"; "``) for the statuses that are not usable.
        """
        pose = np.char.add("pose: ", reasons(self.pose_code))
        vel = np.char.add("velocity: ", reasons(self.velocity_code))
        p_ok, v_ok = self.pose_ok, self.velocity_ok
        both = np.char.add(np.char.add(pose, "; "), vel)
        out = np.where(p_ok, np.where(v_ok, "ok", vel), np.where(v_ok, pose, both))
        return np.asarray(out, dtype=np.str_)

    def columns(self, t0_ns: int | None = None) -> dict[str, NDArray[np.generic]]:
        """The output table: :data:`COLUMNS`, :data:`DIAGNOSTICS`, then :data:`STD_COLUMNS`.

        Parameters
        ----------
        t0_ns : int, optional
            Time origin of ``t_s``: ``t_s = (t_ns - t0_ns) * 1e-9``; absolute when omitted.

        Returns
        -------
        dict of str to (F,) ndarray
            One array per column, in table order (``docs/cli.md`` says what each means).
        """
        t0 = 0 if t0_ns is None else int(t0_ns)
        cols: dict[str, NDArray[np.generic]] = {
            "t_s": (self.t_ns - t0) * 1e-9,
            "frame": self.frame,
            "n_features": self.n_features,
            "pose_status": self.pose_status,
            "velocity_status": self.velocity_status,
        }
        for i, k in enumerate(("x_m", "y_m", "z_m")):
            cols[k] = self.p_w_b[:, i]
        for i, k in enumerate(("qw", "qx", "qy", "qz")):
            cols[k] = self.q_w_b[:, i]
        for i, k in enumerate(("roll_rad", "pitch_rad", "yaw_rad")):
            cols[k] = self.euler_zyx[:, i]
        for i, k in enumerate(("vx_mps", "vy_mps", "vz_mps")):
            cols[k] = self.v_b[:, i]
        for i, k in enumerate(("wx_radps", "wy_radps", "wz_radps")):
            cols[k] = self.omega_b[:, i]
        cols["d_m"] = self.d_m
        for i, k in enumerate(("nx", "ny", "nz")):
            cols[k] = self.n_c[:, i]
        cols["t_ns"] = self.t_ns
        for k in DIAGNOSTICS[1:]:
            cols[k] = self.diagnostics[k]
        F = len(self)
        for cov, keys in ((self.pose_cov, STD_COLUMNS[:6]), (self.velocity_cov, STD_COLUMNS[6:])):
            diag = (
                np.full((F, 6), np.nan)
                if cov is None
                else np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
            )
            # pose_cov is ordered [rotation, position]; the table lists x, y, z first.
            order = (3, 4, 5, 0, 1, 2) if keys[0] == "x_std_m" else range(6)
            for k, i in zip(keys, order, strict=True):
                cols[k] = diag[:, i]
        return cols


def concat_estimates(parts: list[FrameEstimates]) -> FrameEstimates:
    """Concatenate chunked results along frames."""
    if len(parts) == 1:
        return parts[0]
    diag = {k: np.concatenate([p.diagnostics[k] for p in parts]) for k in parts[0].diagnostics}
    return FrameEstimates(
        frame=np.concatenate([p.frame for p in parts]),
        t_ns=np.concatenate([p.t_ns for p in parts]),
        n_features=np.concatenate([p.n_features for p in parts]),
        pose_code=np.concatenate([p.pose_code for p in parts]),
        velocity_code=np.concatenate([p.velocity_code for p in parts]),
        p_w_b=np.concatenate([p.p_w_b for p in parts]),
        R_w_b=np.concatenate([p.R_w_b for p in parts]),
        q_w_b=np.concatenate([p.q_w_b for p in parts]),
        euler_zyx=np.concatenate([p.euler_zyx for p in parts]),
        v_b=np.concatenate([p.v_b for p in parts]),
        omega_b=np.concatenate([p.omega_b for p in parts]),
        d_m=np.concatenate([p.d_m for p in parts]),
        n_c=np.concatenate([p.n_c for p in parts]),
        diagnostics=diag,
        pose_cov=_concat_cov([p.pose_cov for p in parts], [len(p) for p in parts]),
        velocity_cov=_concat_cov([p.velocity_cov for p in parts], [len(p) for p in parts]),
    )


def concat_columns(parts: list[FrameEstimates]) -> dict[str, NDArray[np.generic]]:
    """The table of ``parts`` one after another: ``np.concatenate`` of each part's
    :meth:`FrameEstimates.columns`, the same arrays, computed on the joined fields at once (a
    closed loop's hundreds of one-frame results). Extra diagnostics some parts carry are not
    columns and are left out."""
    if not parts:
        return {}
    fields = ("frame", "t_ns", "n_features", "pose_code", "velocity_code", "p_w_b", "R_w_b",
              "q_w_b", "euler_zyx", "v_b", "omega_b", "d_m", "n_c")  # fmt: skip
    joined = {k: np.concatenate([getattr(p, k) for p in parts]) for k in fields}
    diag = {k: np.concatenate([p.diagnostics[k] for p in parts]) for k in DIAGNOSTICS[1:]}
    sizes = [len(p) for p in parts]
    return FrameEstimates(
        **joined,
        diagnostics=diag,
        pose_cov=_concat_cov([p.pose_cov for p in parts], sizes),
        velocity_cov=_concat_cov([p.velocity_cov for p in parts], sizes),
    ).columns()


def _concat_cov(covs: list[FloatArray | None], sizes: list[int]) -> FloatArray | None:
    """Concatenate per-part covariances (a part without one contributes NaN)."""
    if all(c is None for c in covs):
        return None
    return np.concatenate(
        [np.full((k, 6, 6), np.nan) if c is None else c for c, k in zip(covs, sizes, strict=True)]
    )
