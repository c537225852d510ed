"""The observer contract and the shared base of the vision observers.

The closed loop (:func:`vislog.sim.closed_loop.run_closed_loop`) calls :meth:`Observer.observe`
at ``observer.rate_hz`` (the camera rate for vision) with the true state, which a vision observer
may only use to render what its camera sees. It keeps the last valid :class:`StateEstimate` and,
between observations, propagates it to each control tick with a constant-velocity prediction
(:func:`predict_estimate`). ``None`` or ``valid=False`` is a dropout: the last estimate is kept
(and further predicted) and the dropout is counted.

:class:`VisionObserverBase` is the bookkeeping every vision observer shares
(:mod:`vislog.sim.observers.vision`, :mod:`~vislog.sim.observers.imu`,
:mod:`~vislog.sim.observers.kalman`): the seeded camera simulation, the call of the paper's
per-frame estimator and the logs of tracks, estimator results and outputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog
from vislog.estimation.status import USABLE
from vislog.geometry.camera import CameraModel
from vislog.sim.camera_sim import FrameMeasurement, MeasurementSource, tracklog_from_frames
from vislog.sim.state import RigidBodyState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class StateEstimate:
    """Estimated rigid-body state at ``t_ns``, in the frames of :class:`RigidBodyState`.

    Attributes
    ----------
    t_ns : int
        Time the estimate refers to, ns.
    p_w_b : (3,) float64
        Position of the body in the pad frame ``w``, m.
    v_w : (3,) float64
        Velocity in ``w``, m/s.
    R_w_b : (3, 3) float64
        Attitude, body to ``w``.
    omega_b : (3,) float64
        Body angular velocity, rad/s.
    valid : bool
        False marks an estimate the loop must not use (counted as a dropout).
    """

    t_ns: int
    p_w_b: NDArray[np.float64]
    v_w: NDArray[np.float64]
    R_w_b: NDArray[np.float64]
    omega_b: NDArray[np.float64]
    valid: bool = True


class Observer(Protocol):
    """Source of state estimates for the controller, called at ``rate_hz``."""

    rate_hz: float

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        """Estimate at ``t_ns`` (or ``None`` when there is none, e.g. the pad is not visible)."""
        ...


class TruthObserver:
    """The "true state" option: returns the true state, unchanged, at ``rate_hz``.

    Parameters
    ----------
    rate_hz : float
        Observation rate, Hz (default 100 Hz, the control rate of the default scenario).
    """

    def __init__(self, rate_hz: float = 100.0) -> None:
        if not rate_hz > 0.0:
            raise ValueError(f"TruthObserver.rate_hz must be > 0, got {rate_hz}")
        self.rate_hz = float(rate_hz)

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate:
        """The true state at ``t_ns`` as a valid estimate."""
        return StateEstimate(
            t_ns=int(t_ns),
            p_w_b=truth.p_w_b.copy(),
            v_w=truth.v_w.copy(),
            R_w_b=truth.R_w_b.copy(),
            omega_b=truth.omega_b.copy(),
            valid=True,
        )


def predict_estimate(estimate: StateEstimate, t_ns: int) -> StateEstimate:
    """Constant-velocity prediction of ``estimate`` to ``t_ns``.

    ``p(t) = p + v Δt``, ``R(t) = R exp(hat(ω) Δt)``, ``v`` and ``ω`` unchanged, with
    ``Δt = (t_ns − estimate.t_ns)·1e-9`` s (also backwards when ``Δt < 0``).
    """
    dt = (int(t_ns) - int(estimate.t_ns)) * 1e-9
    if dt == 0.0:
        return estimate
    # Plain floats: numpy's per-call cost dominates on 3-vectors (this runs at every control tick);
    # ``R E`` written out, row by row, each entry ``r0 e0j + r1 e1j + r2 e2j``.
    w0, w1, w2 = np.asarray(estimate.omega_b, dtype=np.float64).tolist()
    (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = _exp_so3_rows(w0 * dt, w1 * dt, w2 * dt)
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = np.asarray(estimate.R_w_b, dtype=np.float64).tolist()
    R = np.array(
        [
            [
                a0 * e00 + a1 * e10 + a2 * e20,
                a0 * e01 + a1 * e11 + a2 * e21,
                a0 * e02 + a1 * e12 + a2 * e22,
            ],
            [
                b0 * e00 + b1 * e10 + b2 * e20,
                b0 * e01 + b1 * e11 + b2 * e21,
                b0 * e02 + b1 * e12 + b2 * e22,
            ],
            [
                c0 * e00 + c1 * e10 + c2 * e20,
                c0 * e01 + c1 * e11 + c2 * e21,
                c0 * e02 + c1 * e12 + c2 * e22,
            ],
        ]
    )
    return StateEstimate(
        t_ns=int(t_ns),
        p_w_b=estimate.p_w_b + estimate.v_w * dt,
        v_w=estimate.v_w,
        R_w_b=R,
        omega_b=estimate.omega_b,
        valid=estimate.valid,
    )


def _exp_so3_rows(wx: float, wy: float, wz: float) -> list[list[float]]:
    """Rodrigues' formula of :func:`vislog.geometry.so3.exp_so3` on three floats: rows of ``R``.

    ``R = I + a W + b W²`` with ``W = hat(w)``, ``a = sin θ/θ``, ``b = (1 − cos θ)/θ²`` and the
    same series below ``θ² = 1e-12``; ``W² = w wᵀ − θ² I`` written out.
    """
    xx, yy, zz = wx * wx, wy * wy, wz * wz
    theta2 = xx + yy + zz
    if theta2 < 1e-12:
        a, b = 1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / (theta * theta)
    bxy, bxz, byz = b * wx * wy, b * wx * wz, b * wy * wz
    ax, ay, az = a * wx, a * wy, a * wz
    return [
        [1.0 - b * (yy + zz), bxy - az, bxz + ay],
        [bxy + az, 1.0 - b * (xx + zz), byz - ax],
        [bxz - ay, byz + ax, 1.0 - b * (xx + yy)],
    ]


def frame_usable(res: Any) -> tuple[bool, bool]:
    """Whether the one-frame estimates ``res`` (a ``FrameEstimates`` of one frame, or None) have
    a usable pose and a usable velocity: ``res.pose_ok[0]`` and ``res.velocity_ok[0]``, read
    off the frame's two status codes (without the five numpy calls of each)."""
    if res is None:
        return False, False
    return int(res.pose_code[0]) in USABLE, int(res.velocity_code[0]) in USABLE


class VisionObserverBase:
    """Shared bookkeeping: camera simulation, estimator call, logs of tracks and outputs."""

    #: Name used in logs and summaries.
    name = "vision"

    def __init__(
        self,
        camera_sim: MeasurementSource,
        reference: Reference,
        *,
        refine: bool = True,
        robust: bool = False,
    ) -> None:
        self.camera_sim = camera_sim
        self.reference = reference
        self.refine = refine
        self.robust = robust
        self.rate_hz = float(camera_sim.config.rate_hz)
        self.frames: list[FrameMeasurement] = []
        self.results: list[Any] = []
        self.outputs: list[StateEstimate] = []

    @property
    def camera(self) -> CameraModel:
        return self.camera_sim.camera

    def tracks(self) -> TrackLog:
        """All tracks produced so far (the log's ``/vision/tracks``)."""
        return tracklog_from_frames(self.frames)

    def estimate_columns(self) -> dict[str, np.ndarray]:
        """The estimator's output table of every frame with observations (in-loop, in order)."""
        from vislog.estimation.estimates import concat_columns

        return concat_columns([r for r in self.results if r is not None and len(r.frame)])

    def _planar(self, m: FrameMeasurement) -> Any:
        """The paper's discrete + differential estimates of one frame (F = 1), or None."""
        if m.n_features == 0:
            return None
        from vislog.estimation.frame import estimate_frame
        from vislog.estimation.pipeline import chunk_rng

        # The one-frame path (what an onboard estimator calls); with robust=True it runs the
        # batched RANSAC on the frame with the sampler of estimate_tracks' first chunk.
        return estimate_frame(
            m.uv_px,
            m.feature_id,
            self.camera,
            self.reference,
            duv_pxps=m.duv_pxps,
            t_ns=m.t_ns,
            frame=m.frame,
            rng=chunk_rng(0, 0) if self.robust else None,
            **self.estimator_options,
        )

    @property
    def estimator_options(self) -> dict[str, Any]:
        """Options of the per-frame estimator call (what the batched pipeline needs to give the
        same table from the flight's tracks).

        The loop uses the paper's planar velocities and skips the per-frame covariances: the
        controller does not use them, and they cost about 15 % of a frame.
        """
        return {
            "refine": self.refine,
            "robust": self.robust,
            "velocity_method": "planar",
            "covariances": False,
        }

    def _record(self, est: StateEstimate | None) -> StateEstimate | None:
        if est is not None:
            self.outputs.append(est)
        return est
