"""A Kalman filter that fuses the discrete (pose) and differential (velocity) vision estimates.

This is the paper's future work (its section 6): instead of feeding
single-frame linear estimates to the controller, filter them over time.

Model (per axis of the pad frame ``w``, white-acceleration constant velocity)::

    x = [p_w_b (3), v_w (3)],   x_k+1 = F x_k + w_k,   F = [[I, dt I], [0, I]],
    Q = q_a [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]       (q_a = sigma_a^2, (m/s^2)^2 s)

Measurements, both linear: ``z_p = p_w_b`` from the discrete (homography) pose, and
``z_v = R_w_b v_b`` from the differential estimate rotated by the attitude in use. Their noise is
proportional to the camera's noise and grows steeply with the height ``h`` above the pad (a
fixed pixel error is a metric error proportional to range, and the tilt/translation ambiguity of
a planar target of fixed size grows with range as well)::

    g(h) = max((h / h_ref)^k, 1)
    sigma_p = (a_p sigma_px) g(h) + floor_p
    sigma_v = (a_v sigma_flow + b_v sigma_px) g(h) + floor_v

with ``h_ref = 2 m`` (the reference image), ``k = 2.5`` and ``a_p = 0.0075 m/px``,
``a_v = 0.011 (m/s)/(px/s)``, ``b_v = 0.003 (m/s)/px``: per-axis error stds of the planar
estimates measured with the default pad and camera (e.g. 2 px, 2 px/s: 0.015 m and 0.03 m/s
at 2 m, 0.3 m and 0.5 m/s at 7 m; ``docs/simulation-vision.md``).
Measurements whose normalized innovation squared exceeds
``gate_nis`` (chi-square, 3 dof) are rejected; without an accepted measurement the filter coasts
(prediction only) for at most ``max_coast_s`` before it reports ``valid=False``; the next
measurement pair after such a gap re-initializes the filter.

Attitude and body rates are not filtered here: they come from the vision pose and the
differential estimate (``attitude="vision"``) or from the simulated IMU (``attitude="imu"``).
:class:`~vislog.sim.observers.kalman_model.ModelKalmanObserver` filters them on the commanded
moments (``kalman_attitude = "model"``) and can give this filter the commanded thrust as its
known input (``kalman_position = "model"``: :meth:`ConstantVelocityKalman.predict`'s ``known``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.sim.camera_sim import MeasurementSource
from vislog.sim.observers.base import StateEstimate, VisionObserverBase, frame_usable
from vislog.sim.observers.imu import SimulatedImu
from vislog.sim.state import RigidBodyState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class KalmanConfig:
    """Tuning of :class:`KalmanObserver` (defaults measured with the default pad and camera).

    Attributes
    ----------
    accel_std_mps2 : float
        ``sigma_a``: white-acceleration process noise, m/s^2.
    pos_std_per_px_m, vel_std_per_pxps_mps, vel_std_per_px_mps : float
        ``a_p``, ``a_v``, ``b_v`` of the measurement model (module docstring).
    pos_floor_m, vel_floor_mps : float
        Floors of the measurement stds (so noise-free runs stay well posed).
    ref_height_m, height_exponent : float
        ``h_ref`` (m) and ``k`` of ``g(h)``.
    gate_nis : float
        Innovation gate (chi-square with 3 dof; 16.3 = 0.1 % false rejection).
    max_coast_s : float
        Longest prediction-only interval before the estimate is reported invalid, s.
    """

    accel_std_mps2: float = 1.0
    pos_std_per_px_m: float = 0.0075
    vel_std_per_pxps_mps: float = 0.011
    vel_std_per_px_mps: float = 0.003
    pos_floor_m: float = 0.002
    vel_floor_mps: float = 0.005
    ref_height_m: float = 2.0
    height_exponent: float = 2.5
    gate_nis: float = 16.3
    max_coast_s: float = 1.0


class ConstantVelocityKalman:
    """Linear Kalman filter on ``[p (3), v (3)]`` (module docstring); SI units."""

    def __init__(self, accel_std_mps2: float) -> None:
        self.q = float(accel_std_mps2) ** 2
        self.x = np.zeros(6)
        self.P = np.eye(6) * 1e6
        self.initialized = False

    def reset(self, p: FloatArray, v: FloatArray, pos_std: float, vel_std: float) -> None:
        """Start from a measurement pair."""
        self.x = np.concatenate([p, v]).astype(np.float64)
        self.P = np.diag([pos_std**2] * 3 + [vel_std**2] * 3)
        self.initialized = True

    def predict(self, dt: float, known: tuple[FloatArray, FloatArray] | None = None) -> None:
        """Propagate by ``dt`` seconds; ``known = (Δp, Δv)`` (m, m/s) adds a known input's
        part of the motion over the interval (``kalman_position = "model"``)."""
        if dt <= 0:
            return
        # The white-acceleration model shared with the offline smoother (vislog.fusion.motion;
        # imported here: loading vislog.fusion costs the loops that use no Kalman filter ~10 ms).
        from vislog.fusion.motion import integrator_chain_3d

        F, Q0 = integrator_chain_3d(dt, 2)
        Q = self.q * Q0
        self.x = F @ self.x
        if known is not None:
            self.x = self.x + np.concatenate(known)
        self.P = F @ self.P @ F.T + Q

    def update(self, z: FloatArray, which: str, std: float, gate_nis: float) -> bool:
        """Update with a position (``which="p"``) or velocity (``"v"``) measurement.

        Returns True if accepted (normalized innovation squared below ``gate_nis``).
        """
        sl = slice(0, 3) if which == "p" else slice(3, 6)
        H = np.zeros((3, 6))
        H[:, sl] = np.eye(3)
        y = z - self.x[sl]
        S = self.P[sl, sl] + np.eye(3) * std**2
        Sinv = np.linalg.inv(S)
        nis = float(y @ Sinv @ y)
        if not np.isfinite(nis) or nis > gate_nis:
            return False
        Kg = self.P @ H.T @ Sinv
        self.x = self.x + Kg @ y
        IKH = np.eye(6) - Kg @ H
        self.P = IKH @ self.P @ IKH.T + Kg @ (np.eye(3) * std**2) @ Kg.T  # Joseph form
        return True


class KalmanObserver(VisionObserverBase):
    """Vision estimates (discrete + differential) fused by :class:`ConstantVelocityKalman`.

    Parameters
    ----------
    camera_sim, reference :
        As for :class:`~vislog.sim.observers.vision.VisionObserver`.
    config : KalmanConfig
    attitude : {"vision", "imu"}
        Source of ``R_w_b`` and ``omega_b``.
    imu : SimulatedImu, optional
        Required for ``attitude="imu"``.
    """

    name = "kalman"

    def __init__(
        self,
        camera_sim: MeasurementSource,
        reference: Reference,
        config: KalmanConfig | None = None,
        *,
        attitude: str = "vision",
        imu: SimulatedImu | None = None,
        refine: bool = True,
        robust: bool = False,
    ) -> None:
        super().__init__(camera_sim, reference, refine=refine, robust=robust)
        if attitude not in ("vision", "imu"):
            raise ValueError(f"unknown attitude source {attitude!r}")
        if attitude == "imu" and imu is None:
            raise ValueError("attitude='imu' needs an imu")
        self.config = KalmanConfig() if config is None else config
        self.attitude = attitude
        self.imu = imu
        self.kf = ConstantVelocityKalman(self.config.accel_std_mps2)
        self._t_ns: int | None = None
        self._last_update_ns: int | None = None
        self._R_w_b: FloatArray | None = None
        self._omega_b: FloatArray | None = None
        #: Per frame: (position accepted, velocity accepted).
        self.accepted: list[tuple[bool, bool]] = []

    def _stds(self, height_m: float) -> tuple[float, float]:
        """Measurement stds ``(sigma_p m, sigma_v m/s)`` at ``height_m`` above the pad."""
        c = self.config
        cam = self.camera_sim.config
        g = max((max(height_m, 0.0) / c.ref_height_m) ** c.height_exponent, 1.0)
        s_p = c.pos_std_per_px_m * cam.noise_px * g + c.pos_floor_m
        s_v = (
            c.vel_std_per_pxps_mps * cam.flow_sigma_pxps + c.vel_std_per_px_mps * cam.noise_px
        ) * g + c.vel_floor_mps
        return s_p, s_v

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        """Simulate a frame, estimate, predict to ``t_ns`` and update the filter."""
        cfg = self.config
        m = self.camera_sim.measure(t_ns, truth)
        self.frames.append(m)
        res = self._planar(m)
        self.results.append(res)
        if self.imu is not None and self.attitude == "imu":
            self._R_w_b, self._omega_b = self.imu.measure(truth, int(t_ns))
        pose_ok, vel_ok = frame_usable(res)
        self._attitude_update(int(t_ns), res, pose_ok, vel_ok)
        if self._t_ns is not None:
            self._position_predict(self._t_ns, int(t_ns))
        self._t_ns = int(t_ns)
        acc_p = acc_v = False
        if pose_ok and self._R_w_b is not None:
            z_p = np.asarray(res.p_w_b[0], dtype=np.float64)
            s_p, s_v = self._stds(-float(z_p[2]))
            z_v = self._R_w_b @ np.asarray(res.v_b[0]) if vel_ok else None
            stale = (
                self._last_update_ns is not None
                and (t_ns - self._last_update_ns) * 1e-9 > cfg.max_coast_s
            )
            if not self.kf.initialized or stale:
                # Start, or restart after the gate rejected everything for max_coast_s.
                if z_v is not None:
                    self.kf.reset(z_p, z_v, s_p, s_v)
                    acc_p = acc_v = True
            else:
                acc_p = self.kf.update(z_p, "p", s_p, cfg.gate_nis)
                if z_v is not None:
                    acc_v = self.kf.update(z_v, "v", s_v, cfg.gate_nis)
        self.accepted.append((acc_p, acc_v))
        if acc_p or acc_v:
            self._last_update_ns = int(t_ns)
        if not self.kf.initialized or self._R_w_b is None or self._omega_b is None:
            return None
        assert self._last_update_ns is not None
        coasting_s = (t_ns - self._last_update_ns) * 1e-9
        return self._record(
            StateEstimate(
                t_ns=int(t_ns),
                p_w_b=self.kf.x[:3].copy(),
                v_w=self.kf.x[3:].copy(),
                R_w_b=self._R_w_b.copy(),
                omega_b=self._omega_b.copy(),
                valid=coasting_s <= cfg.max_coast_s and self._attitude_valid(int(t_ns)),
            )
        )

    def _attitude_update(self, t_ns: int, res: Any, pose_ok: bool, vel_ok: bool) -> None:
        """Set the attitude and rates in use from the frame's estimates ``res``
        (``attitude="vision"``: taken as they are; ``"imu"``: already set)."""
        if self.attitude == "vision" and pose_ok:
            self._R_w_b = np.asarray(res.R_w_b[0], dtype=np.float64)
            if vel_ok:
                self._omega_b = np.asarray(res.omega_b[0], dtype=np.float64)

    def _attitude_valid(self, t_ns: int) -> bool:
        """Whether the attitude in use may be flown at ``t_ns`` (always, unfiltered)."""
        return True

    def _position_predict(self, t0_ns: int, t_ns: int) -> None:
        """Propagate the position filter from the last frame ``t0_ns`` to ``t_ns``."""
        self.kf.predict((t_ns - t0_ns) * 1e-9)
