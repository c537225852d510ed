"""The ``kalman`` observer with its attitude and rates filtered on the commanded moments
(``kalman_attitude = "model"``, ``docs/simulation.md`` §9).

:class:`ModelKalmanObserver` is :class:`~vislog.sim.observers.kalman.KalmanObserver` (position
and velocity from the constant-velocity Kalman filter of the vision estimates) whose attitude
``R_w_b`` and body rate ``ω_b`` come from
:class:`~vislog.sim.observers.attitude_model.ModelAttitudeFilter` instead of each frame:

- the closed loop hands it every control tick's command (:meth:`command`, the loop's hook);
- each frame's vision attitude and rate update the filter at the frame's exposure time, with
  the per-frame estimator's covariances (``pose_cov``'s rotation block, ``velocity_cov``'s rate
  block; the estimator runs with its covariances on, at the camera's pixel and image-velocity
  noise);
- the estimate the controller uses at a tick (:meth:`predict`) is the delivered frame's filter
  state carried forward with the commands stored since its exposure (the delayed-measurement
  filter), its position by constant velocity as in the other observers.

The estimate is invalid while either filter coasts for longer than its ``max_coast_s``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vislog.data import Reference
from vislog.sim.camera_sim import MeasurementSource
from vislog.sim.observers.attitude_model import (
    AttitudeFilterConfig,
    AttitudeState,
    CommandedAcceleration,
    ModelAttitudeFilter,
)
from vislog.sim.observers.base import FloatArray, StateEstimate, predict_estimate
from vislog.sim.observers.kalman import KalmanConfig, KalmanObserver
from vislog.sim.state import RigidBodyState

__all__ = ["ModelKalmanObserver"]


class ModelKalmanObserver(KalmanObserver):
    """:class:`KalmanObserver` with the attitude filter on the commanded moments.

    Parameters
    ----------
    camera_sim, reference, config :
        As for :class:`KalmanObserver`.
    accel : CommandedAcceleration
        The design model's response to the commands (servo and rotor lags, moment map).
    attitude_config : AttitudeFilterConfig, optional
    position_model : bool
        ``kalman_position = "model"``: the position filter's prediction adds the commanded
        thrust's acceleration ``R f_b(u)/m + g e3`` (the attitude filter's attitude), and its
        white acceleration is ``config.accel_std_mps2`` about that.
    """

    #: Its attitude and rates at a control tick are carried there with the commands: the
    #: attitude design (:func:`vislog.sim.attitude_design.attitude_timing`) sees no camera
    #: delay in them.
    attitude_at_tick = True

    def __init__(
        self,
        camera_sim: MeasurementSource,
        reference: Reference,
        accel: CommandedAcceleration,
        config: KalmanConfig | None = None,
        attitude_config: AttitudeFilterConfig | None = None,
        *,
        position_model: bool = False,
        refine: bool = True,
        robust: bool = False,
    ) -> None:
        super().__init__(camera_sim, reference, config, refine=refine, robust=robust)
        self.attitude = "model"
        self.position_model = bool(position_model)
        self.accel = accel
        self.attitude_filter = ModelAttitudeFilter(
            accel, AttitudeFilterConfig() if attitude_config is None else attitude_config
        )
        self._last_attitude_ns: int | None = None
        self._snapshots: dict[int, AttitudeState] = {}
        #: The last tick's prediction: (delivered frame's stamp, state at the tick, Δp, Δv
        #: of the commanded thrust since the frame).
        self._pred: tuple[int, AttitudeState, FloatArray, FloatArray] | None = None
        #: Per frame: (attitude accepted, rate accepted) by the attitude filter.
        self.attitude_accepted: list[tuple[bool, bool]] = []

    @property
    def estimator_options(self) -> dict[str, Any]:
        """The per-frame estimator with its covariances (the filter's measurement noise), at
        the camera's pixel and image-velocity noise."""
        cam = self.camera_sim.config
        return {
            **super().estimator_options,
            "covariances": True,
            "noise_px": float(cam.noise_px),
            "flow_noise_pxps": float(cam.flow_sigma_pxps),
        }

    def command(self, t_ns: int, cmd: tuple[float, float, float, float]) -> None:
        """The loop's hook: the command ``(T_M, T_T, a1s, b1s)`` issued at the tick ``t_ns``."""
        self.accel.command(t_ns, cmd)

    def _attitude_update(self, t_ns: int, res: Any, pose_ok: bool, vel_ok: bool) -> None:
        """Propagate the attitude filter to the frame and update it with the frame's attitude
        and rate; restart it from a measurement pair after ``max_coast_s`` without an accepted
        attitude."""
        filt = self.attitude_filter
        step = self.accel.step_of(t_ns)
        cov_R = cov_w = None
        if pose_ok and res.pose_cov is not None:
            cov_R = np.asarray(res.pose_cov[0][:3, :3], dtype=np.float64)
            pose_ok = bool(np.isfinite(cov_R).all())
        if vel_ok and res.velocity_cov is not None:
            cov_w = np.asarray(res.velocity_cov[0][3:, 3:], dtype=np.float64)
            vel_ok = bool(np.isfinite(cov_w).all())
        pose_ok = pose_ok and cov_R is not None
        vel_ok = vel_ok and cov_w is not None
        stale = (
            self._last_attitude_ns is not None
            and (t_ns - self._last_attitude_ns) * 1e-9 > filt.config.max_coast_s
        )
        acc_R = acc_w = False
        if not filt.initialized or stale:
            if pose_ok and vel_ok:
                assert cov_R is not None and cov_w is not None
                filt.reset(step, res.R_w_b[0], res.omega_b[0], cov_R, cov_w)
                acc_R = acc_w = True
            else:
                filt.propagate(step)
        else:
            filt.propagate(step)
            if pose_ok:
                acc_R = filt.update_attitude(res.R_w_b[0], cov_R)  # type: ignore[arg-type]
            if vel_ok:
                acc_w = filt.update_rate(res.omega_b[0], cov_w)  # type: ignore[arg-type]
        self.attitude_accepted.append((acc_R, acc_w))
        if acc_R:
            self._last_attitude_ns = t_ns
        st = filt.state
        if st is not None:
            self._R_w_b, self._omega_b = st.R_w_b, st.omega_b
            self._snapshots[t_ns] = st

    def _attitude_valid(self, t_ns: int) -> bool:
        return (
            self._last_attitude_ns is not None
            and (t_ns - self._last_attitude_ns) * 1e-9 <= self.attitude_filter.config.max_coast_s
        )

    def _position_predict(self, t0_ns: int, t_ns: int) -> None:
        """With ``position_model``: the constant-velocity prediction plus the commanded
        thrust's part of the motion from the frame ``t0_ns`` (its attitude filter state) to
        ``t_ns``."""
        snap = self._snapshots.get(t0_ns) if self.position_model else None
        if snap is None:
            super()._position_predict(t0_ns, t_ns)
            return
        _, _, dp, dv = self.attitude_filter.carry(snap, self.accel.step_of(t_ns))
        self.kf.predict((t_ns - t0_ns) * 1e-9, (dp, dv))

    def predict(self, held: StateEstimate, t_ns: int, truth: RigidBodyState) -> StateEstimate:
        """``held`` (a delivered estimate) at the tick ``t_ns``: its frame's attitude filter
        state carried forward with the commands since (``truth`` is not used); its position and
        velocity by constant velocity, plus with ``position_model`` the commanded thrust's
        part of the motion since the frame."""
        snap = self._snapshots.get(int(held.t_ns))
        if snap is None:
            return predict_estimate(held, t_ns)
        step = self.accel.step_of(t_ns)
        start, D0, V0 = snap, np.zeros(3), np.zeros(3)
        cached = self._pred
        if cached is not None and cached[0] == held.t_ns and cached[1].step <= step:
            start, D0, V0 = cached[1], cached[2], cached[3]
        else:
            for k in [k for k in self._snapshots if k < held.t_ns]:
                del self._snapshots[k]
        if self.position_model:
            R, w, D, V = self.attitude_filter.carry(start, step)
            D = D0 + V0 * ((step - start.step) * self.accel.h) + D
            V = V0 + V
        else:
            R, w = self.attitude_filter.predict_mean(start, step)
            D, V = D0, V0
        self._pred = (
            int(held.t_ns),
            AttitudeState(step=step, R_w_b=R, omega_b=w, bias=snap.bias, P=snap.P),
            D,
            V,
        )
        dt = (int(t_ns) - int(held.t_ns)) * 1e-9
        return StateEstimate(
            t_ns=int(t_ns),
            p_w_b=held.p_w_b + held.v_w * dt + D,
            v_w=held.v_w + V,
            R_w_b=R,
            omega_b=w,
            valid=held.valid,
        )
