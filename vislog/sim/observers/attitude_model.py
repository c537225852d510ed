"""Attitude and body-rate filter driven by the commanded moments (the ``kalman`` observer's
``kalman_attitude = "model"``).

A vision-only loop that feeds each frame's attitude to the attitude controller turns the
frame's attitude error into a torque step (``docs/simulation.md`` §9, "The smoother on
simulated landings"). A flight engineer filters attitude and rates first, with the one input
the flight computer knows exactly: the controls it commanded. This module is that filter.

**Process model.** The rigid body's rotation (paper eq. (12)-(13), body frame FRD)::

    Ṙ_w_b = R_w_b hat(ω_b),      ω̇_b = J⁻¹ (τ_b(u) − ω_b × J ω_b) + b + w,      ḃ = w_b

with ``τ_b(u)`` the moment of the *applied* controls ``u`` (:func:`vislog.sim.dynamics._wrench`
of the design model), which the commanded controls become through the model's servo and rotor
lags (:class:`vislog.sim.actuators.Actuators`, the documented servo, thrust and flapping time
constants, rate and travel limits), ``w`` white of density ``q = ang_accel_std_radps2²``
((rad/s²)²/Hz, per axis) and ``b`` an angular-acceleration bias (the slowly changing moments
the commands leave out, e.g. ground effect on the rotor torque) with a random walk ``w_b`` of
density ``q_b = bias_std_radps3²``.
The commands are held between control ticks; :class:`CommandedAcceleration` steps the actuator
model at ``step_s`` with them and keeps the running integrals of the commanded angular
acceleration ``α = J⁻¹ τ_b(u)``, so the rotation over any interval ``[t_a, t_b]`` is (``Δ =
t_b − t_a``, chunks of at most ``chunk_s``; the gyroscopic term ``g(ω) = −J⁻¹ (ω × J ω)``
taken linear over a chunk, from ``g_a = g(ω_a)`` to ``g_b = g(ω_a + ∫α dt + g_a Δ)``, Heun)::

    ω_b = ω_a + ∫α dt + (g_a + g_b) Δ/2,     φ = ω_a Δ + ∬α dt² + (g_a/3 + g_b/6) Δ²,
    R_b = R_a exp(φ)

**Error state** (multiplicative on SO(3), the right perturbation of the per-frame pose
covariance, :class:`vislog.estimation.estimates.FrameEstimates`): ``R_true = R exp(δθ)``,
``ω_true = ω + δω``, ``b_true = b + δb``, ``x = [δθ (3), δω (3), δb (3)]`` with covariance
``P`` (9 × 9)::

    F = [[exp(φ)ᵀ, Δ I, Δ²/2 I], [0, I + A Δ, Δ I], [0, 0, I]],
    A = −J⁻¹ (hat(ω) J − hat(J ω)),     Q: the exact one of the chain δθ ← δω ← δb for q, q_b

**Measurements**, each applied at its exposure time: the vision attitude ``R_m = R exp(v)``,
innovation ``r = log(Rᵀ R_m)``, ``H = [I, 0]``; the vision body rate ``ω_m = ω + v'``,
``H = [0, I]``; covariances from the per-frame estimator (plus floors). An innovation whose
normalized squared value exceeds ``gate_nis`` (chi-square, 3 dof) is rejected, as in the
position filter (:mod:`vislog.sim.observers.kalman`); after ``max_coast_s`` without an accepted
attitude the filter reports invalid and restarts from the next measurement pair.

**Latency.** The filter's state after a frame's update refers to the frame's exposure time. The
controller gets it ``camera_latency_s`` later and :meth:`ModelAttitudeFilter.predict_mean`
carries it forward through the delay with the commands stored since (the delayed-measurement
filter): nothing measured after the exposure is used, and nothing before the frame reaches the
controller.

**Translation** (``kalman_position = "model"``). :class:`CommandedAcceleration` keeps the same
integrals of the rotor's specific force ``f_b(u)/m``; :meth:`ModelAttitudeFilter.carry` rotates
them by the filter's mean attitude per chunk and adds gravity, ``Δv = ∫(R f_b/m + g e3) dt``,
``Δp = ∬(R f_b/m + g e3) dt²``: the position filter's known input. Units: SI (s, rad, rad/s,
m, m/s, N m, kg m²; ``w`` NED, ``b`` FRD).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import exp_so3, hat, log_so3
from vislog.sim.actuators import ActuatorConfig, Actuators
from vislog.sim.dynamics import _pack, _saturate4, _wrench
from vislog.sim.observers.base import _exp_so3_rows
from vislog.sim.params import HelicopterParams

FloatArray = NDArray[np.float64]

__all__ = [
    "AttitudeFilterConfig",
    "AttitudeState",
    "CommandedAcceleration",
    "ModelAttitudeFilter",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class AttitudeFilterConfig:
    """Tuning of :class:`ModelAttitudeFilter`.

    Attributes
    ----------
    ang_accel_std_radps2 : float
        ``sqrt(q)``: white angular-acceleration process noise, rad/s² per sqrt(Hz), per body
        axis: what the commanded moments do not explain. 0.03 with ``bias_std_radps3 = 0.1``:
        the values whose innovations are chi-square consistent in the simulated landings (mean
        NIS 2.7-3.1 for 3 dof, ``docs/simulation.md`` §9).
    attitude_floor_rad, rate_floor_radps : float
        Added (in quadrature) to the per-frame attitude (rad) and rate (rad/s) stds, so that
        noise-free measurements keep the filter well posed.
    bias_std_radps3 : float
        Random walk of the angular-acceleration bias ``b`` (``ω̇ = … + b + w``), rad/s³ per
        sqrt(Hz): the slowly changing moments the commands do not explain (ground effect on
        the rotor torque, the design model's error).
    bias_init_std_radps2 : float
        Prior std of ``b`` at a (re)start, rad/s² (0 with ``bias_std_radps3 = 0``: no bias).
    gate_nis : float
        Innovation gate per 3-dof measurement (16.3 = 0.1 % false rejection).
    max_coast_s : float
        Longest interval without an accepted attitude before the state is reported invalid, s.
    chunk_s : float
        Longest interval one step of the mean covers (the gyroscopic term is taken linear over
        it), s.
    cov_chunk_s : float
        Longest interval one step of the covariance covers (``F`` taken at its start), s.
    """

    ang_accel_std_radps2: float = 0.03
    attitude_floor_rad: float = 1e-4
    rate_floor_radps: float = 1e-4
    bias_std_radps3: float = 0.1
    bias_init_std_radps2: float = 1.0
    gate_nis: float = 16.3
    max_coast_s: float = 1.0
    chunk_s: float = 0.01
    cov_chunk_s: float = 0.05

    def __post_init__(self) -> None:
        for name in (
            "ang_accel_std_radps2", "attitude_floor_rad", "rate_floor_radps", "bias_std_radps3",
            "bias_init_std_radps2",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"AttitudeFilterConfig.{name} must be >= 0, got {v!r}")
        for name in ("gate_nis", "max_coast_s", "chunk_s", "cov_chunk_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"AttitudeFilterConfig.{name} must be > 0, got {v!r}")


class CommandedAcceleration:
    """The angular acceleration ``α = J⁻¹ τ_b(u)`` the commanded controls produce, and its
    running integrals, on the grid ``t_m = m · step_ns``.

    :meth:`command` records a control tick's command (held until the next); the servo and rotor
    lags (``actuators``; all off: the commands act directly, clipped to the limits) are stepped
    with it at ``step_s`` as the plant steps them (the applied controls of a step are the
    stages' outputs at its start). ``S1[m] = Σ_{i<m} α_i h`` and ``S2[m] = Σ_{i<m} (S1[i] h +
    α_i h²/2)`` are the exact single and double integrals of the piecewise-constant ``α``
    (rad/s, rad) from ``t_0``. Before the first command ``α = 0``.

    Parameters
    ----------
    params : HelicopterParams
        Design model: inertia, moment map, control limits.
    actuators : ActuatorConfig
        The servo and rotor lags the filter assumes.
    step_ns : int
        Model step, ns (the plant's physics step in the closed loop).
    trim : (T_M_N, T_T_N, a1s_rad, b1s_rad), optional
        The actuator stages' state at the start (the closed loop starts at rest in hover trim);
        ``None``: the first command.
    """

    def __init__(
        self,
        params: HelicopterParams,
        actuators: ActuatorConfig,
        step_ns: int,
        *,
        trim: tuple[float, float, float, float] | None = None,
    ) -> None:
        if step_ns <= 0:
            raise ValueError(f"step_ns must be > 0, got {step_ns}")
        self.k = _pack(params)
        self.cfg = actuators
        self.step_ns = int(step_ns)
        self.h = self.step_ns * 1e-9
        J = np.array(
            [
                [params.Ixx_kgm2, 0.0, -params.Ixz_kgm2],
                [0.0, params.Iyy_kgm2, 0.0],
                [-params.Ixz_kgm2, 0.0, params.Izz_kgm2],
            ]
        )
        self.J = J
        self.Jinv = np.linalg.inv(J)
        self._Ji: list[list[float]] = self.Jinv.tolist()
        self._trim = trim
        self._act: Actuators | None = None
        self._cmd: tuple[float, float, float, float] | None = None
        self.S1: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
        self.S2: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
        #: The same integrals of the rotor's specific force ``f_b(u) / m`` (body frame, m/s²;
        #: m/s, m): the translation's known input (``kalman_position = "model"``).
        self.G1: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
        self.G2: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]

    def step_of(self, t_ns: int) -> int:
        """Grid index nearest to ``t_ns``."""
        return round(int(t_ns) / self.step_ns)

    @property
    def filled(self) -> int:
        """Steps whose ``α`` is known: ``S1``, ``S2`` are defined up to this index."""
        return len(self.S1) - 1

    def command(self, t_ns: int, cmd: tuple[float, float, float, float]) -> None:
        """The command ``(T_M N, T_T N, a1s rad, b1s rad)`` issued at ``t_ns`` (held from there).

        The steps before ``t_ns`` are filled with the previous command; the first command also
        starts the actuator stages (at ``trim``, else at the command).
        """
        self.fill(self.step_of(t_ns))
        c = (float(cmd[0]), float(cmd[1]), float(cmd[2]), float(cmd[3]))
        if self._cmd is None and self.cfg.enabled:
            start = c if self._trim is None else self._trim
            self._act = Actuators(self.cfg, start, T_M_max_N=self.k.TMmax, flap_max_rad=self.k.flap)
        self._cmd = c

    def fill(self, m: int) -> None:
        """Extend ``S1``, ``S2`` to index ``m`` with the current command held."""
        k, h, Ji = self.k, self.h, self._Ji
        S1, S2, G1, G2 = self.S1, self.S2, self.G1, self.G2
        hh = 0.5 * h * h
        im = 1.0 / k.m
        while len(S1) - 1 < m:
            if self._cmd is None:
                ax = ay = az = 0.0
                fx, fy, fz = 0.0, 0.0, -k.g  # hover: the rotor carries the weight
            else:
                u = self._act.step(self._cmd, h) if self._act is not None else self._cmd
                fx, fy, fz, tx, ty, tz = _wrench(*_saturate4(u[0], u[1], u[2], u[3], k), k)
                fx, fy, fz = fx * im, fy * im, fz * im
                ax = Ji[0][0] * tx + Ji[0][1] * ty + Ji[0][2] * tz
                ay = Ji[1][0] * tx + Ji[1][1] * ty + Ji[1][2] * tz
                az = Ji[2][0] * tx + Ji[2][1] * ty + Ji[2][2] * tz
            s1, s2 = S1[-1], S2[-1]
            S2.append((s2[0] + s1[0] * h + ax * hh, s2[1] + s1[1] * h + ay * hh,
                       s2[2] + s1[2] * h + az * hh))  # fmt: skip
            S1.append((s1[0] + ax * h, s1[1] + ay * h, s1[2] + az * h))
            g1, g2 = G1[-1], G2[-1]
            G2.append((g2[0] + g1[0] * h + fx * hh, g2[1] + g1[1] * h + fy * hh,
                       g2[2] + g1[2] * h + fz * hh))  # fmt: skip
            G1.append((g1[0] + fx * h, g1[1] + fy * h, g1[2] + fz * h))


@dataclass(frozen=True, slots=True, kw_only=True)
class AttitudeState:
    """The filter's state at grid step ``step``: ``R_w_b`` (3, 3), ``omega_b`` (3,) rad/s, the
    angular-acceleration bias ``bias`` (3,) rad/s² (what the commanded moments leave out) and
    the error-state covariance ``P`` (9, 9) of ``[δθ_b rad, δω_b rad/s, δb rad/s²]``."""

    step: int
    R_w_b: FloatArray
    omega_b: FloatArray
    bias: FloatArray
    P: FloatArray


class ModelAttitudeFilter:
    """Error-state Kalman filter of attitude and body rate on the commanded moments (module
    docstring).

    Parameters
    ----------
    accel : CommandedAcceleration
        The commands' angular acceleration (shared with whoever records the commands).
    config : AttitudeFilterConfig
    """

    def __init__(self, accel: CommandedAcceleration, config: AttitudeFilterConfig) -> None:
        self.accel = accel
        self.config = config
        self.q = config.ang_accel_std_radps2**2
        self.q_b = config.bias_std_radps3**2
        self.chunk = max(1, round(config.chunk_s / accel.h))
        self.cov_chunk = max(1, round(config.cov_chunk_s / accel.h))
        self._J: list[list[float]] = accel.J.tolist()
        self.state: AttitudeState | None = None
        #: Normalized innovations squared of the accepted and rejected updates, in order:
        #: ``(kind "R" or "w", nis, accepted)``.
        self.nis_log: list[tuple[str, float, bool]] = []

    @property
    def initialized(self) -> bool:
        return self.state is not None

    def reset(
        self, step: int, R_w_b: FloatArray, omega_b: FloatArray, cov_R: FloatArray,
        cov_w: FloatArray,
    ) -> None:  # fmt: skip
        """Start at grid ``step`` from a measurement pair and its covariances (3 × 3 each, the
        floors added)."""
        c = self.config
        P = np.zeros((9, 9))
        P[:3, :3] = self._floored(cov_R, c.attitude_floor_rad)
        P[3:6, 3:6] = self._floored(cov_w, c.rate_floor_radps)
        P[6:, 6:] = np.eye(3) * c.bias_init_std_radps2**2
        self.state = AttitudeState(
            step=int(step), R_w_b=np.array(R_w_b, dtype=np.float64),
            omega_b=np.array(omega_b, dtype=np.float64), bias=np.zeros(3), P=P,
        )  # fmt: skip

    def _mean_chunk(
        self,
        R: list[list[float]],
        w: tuple[float, float, float],
        a: int,
        b: int,
        bias: tuple[float, float, float],
    ) -> tuple[list[list[float]], tuple[float, float, float]]:
        """Mean over ``[t_a, t_b]`` (module docstring; the bias ``bias`` rad/s² added to the
        commanded angular acceleration), on plain floats: ``(R_b rows, ω_b)``."""
        acc = self.accel
        acc.fill(b)
        dt = (b - a) * acc.h
        s1a, s1b, s2a, s2b = acc.S1[a], acc.S1[b], acc.S2[a], acc.S2[b]
        g0 = self._gyro(w)
        w1 = tuple(w[i] + s1b[i] - s1a[i] + (g0[i] + bias[i]) * dt for i in range(3))
        g1 = self._gyro(w1)  # type: ignore[arg-type]
        dd = dt * dt
        phi = [
            w[i] * dt
            + (s2b[i] - s2a[i] - s1a[i] * dt)
            + (g0[i] / 3.0 + g1[i] / 6.0 + 0.5 * bias[i]) * dd
            for i in range(3)
        ]
        E = _exp_so3_rows(phi[0], phi[1], phi[2])
        R_b = [[r[0] * E[0][j] + r[1] * E[1][j] + r[2] * E[2][j] for j in range(3)] for r in R]
        w_b = (
            w[0] + s1b[0] - s1a[0] + (0.5 * (g0[0] + g1[0]) + bias[0]) * dt,
            w[1] + s1b[1] - s1a[1] + (0.5 * (g0[1] + g1[1]) + bias[1]) * dt,
            w[2] + s1b[2] - s1a[2] + (0.5 * (g0[2] + g1[2]) + bias[2]) * dt,
        )
        return R_b, w_b

    def _gyro(self, w: tuple[float, float, float]) -> tuple[float, float, float]:
        """``g(ω) = −J⁻¹ (ω × J ω)``, rad/s²."""
        J, Ji = self._J, self.accel._Ji
        jw = [J[i][0] * w[0] + J[i][1] * w[1] + J[i][2] * w[2] for i in range(3)]
        c = (w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2], w[0] * jw[1] - w[1] * jw[0])
        return (
            -(Ji[0][0] * c[0] + Ji[0][1] * c[1] + Ji[0][2] * c[2]),
            -(Ji[1][0] * c[0] + Ji[1][1] * c[1] + Ji[1][2] * c[2]),
            -(Ji[2][0] * c[0] + Ji[2][1] * c[1] + Ji[2][2] * c[2]),
        )

    def _mean(
        self, R_w_b: FloatArray, omega_b: FloatArray, bias: FloatArray, a: int, b: int
    ) -> tuple[FloatArray, FloatArray]:
        """``(R_w_b, ω_b)`` carried from grid ``a`` to ``b`` in chunks of at most ``chunk_s``
        (the bias ``bias`` held)."""
        R, w, _, _ = self._carry(R_w_b, omega_b, bias, a, b, translation=False)
        return R, w

    def _carry(
        self, R_w_b: FloatArray, omega_b: FloatArray, bias: FloatArray, a: int, b: int, *,
        translation: bool,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
        """:meth:`_mean` and, with ``translation``, the known part of the translation over
        ``[t_a, t_b]``: ``Δv = ∫ (R f_b/m + g e3) dt`` (m/s) and ``Δp = ∬ (R f_b/m + g e3) dt²``
        (m; from zero velocity), with ``R`` per chunk the mean of its end attitudes (``w``,
        NED). Without ``translation`` both are zero."""
        R: list[list[float]] = np.asarray(R_w_b, dtype=np.float64).tolist()
        w0, w1, w2 = np.asarray(omega_b, dtype=np.float64).tolist()
        b0, b1, b2 = np.asarray(bias, dtype=np.float64).tolist()
        w, bb = (w0, w1, w2), (b0, b1, b2)
        acc = self.accel
        G1, G2, h, g = acc.G1, acc.G2, acc.h, acc.k.g
        V = [0.0, 0.0, 0.0]
        D = [0.0, 0.0, 0.0]
        s = a
        while s < b:
            e = min(b, s + self.chunk)
            R_e, w = self._mean_chunk(R, w, s, e, bb)
            if translation:
                dt = (e - s) * h
                g1s, g1e, g2s, g2e = G1[s], G1[e], G2[s], G2[e]
                d1 = [g1e[i] - g1s[i] for i in range(3)]
                d2 = [g2e[i] - g2s[i] - g1s[i] * dt for i in range(3)]
                for i in range(3):
                    Ri = [0.5 * (R[i][j] + R_e[i][j]) for j in range(3)]
                    dv = Ri[0] * d1[0] + Ri[1] * d1[1] + Ri[2] * d1[2]
                    dp = Ri[0] * d2[0] + Ri[1] * d2[1] + Ri[2] * d2[2]
                    if i == 2:
                        dv += g * dt
                        dp += 0.5 * g * dt * dt
                    D[i] += V[i] * dt + dp
                    V[i] += dv
            R = R_e
            s = e
        return np.array(R), np.array(w), np.array(D), np.array(V)

    def carry(
        self, state: AttitudeState, step: int
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(R_w_b, ω_b, Δp_w, Δv_w)``: :meth:`predict_mean` of ``state`` to grid ``step`` and
        the commanded thrust's part of the translation over the interval (:meth:`_carry`)."""
        return self._carry(
            state.R_w_b, state.omega_b, state.bias, state.step, max(step, state.step),
            translation=True,
        )  # fmt: skip

    def predict_mean(self, state: AttitudeState, step: int) -> tuple[FloatArray, FloatArray]:
        """``(R_w_b, ω_b)`` of ``state`` carried to grid ``step`` (no covariance; the prediction
        the controller uses between frames and through the camera latency)."""
        return self._mean(state.R_w_b, state.omega_b, state.bias, state.step, max(step, state.step))

    def propagate(self, step: int) -> None:
        """Carry the state and its covariance forward to grid ``step`` (no-op if not later).

        The mean goes in chunks of ``chunk_s``; the covariance in one step ``F P Fᵀ + Q`` per
        ``cov_chunk_s``, with ``F`` at the interval's start rate and its total rotation. Per
        axis the error is a chain ``δθ ← δω ← δb`` with white noise ``q`` on ``δω̇`` and
        ``q_b`` on ``δḃ``, whose exact ``Q`` over ``Δ`` is used.
        """
        st = self.state
        if st is None or step <= st.step:
            return
        R, w, bias, P, s = st.R_w_b, st.omega_b, st.bias, st.P, st.step
        J, Jinv = self.accel.J, self.accel.Jinv
        I3 = np.eye(3)
        q, qb = self.q, self.q_b
        while s < step:
            e = min(step, s + self.cov_chunk)
            R_new, w_new = self._mean(R, w, bias, s, e)
            dt = (e - s) * self.accel.h
            A = -Jinv @ (hat(w) @ J - hat(J @ w))
            F = np.eye(9)
            F[:3, :3] = R_new.T @ R  # exp(φ)ᵀ of the interval's rotation
            F[:3, 3:6] = dt * I3
            F[:3, 6:] = (0.5 * dt * dt) * I3
            F[3:6, 3:6] = I3 + A * dt
            F[3:6, 6:] = dt * I3
            d2, d3, d4, d5 = dt**2, dt**3, dt**4, dt**5
            blocks = (
                (q * d3 / 3.0 + qb * d5 / 20.0, q * d2 / 2.0 + qb * d4 / 8.0, qb * d3 / 6.0),
                (None, q * dt + qb * d3 / 3.0, qb * d2 / 2.0),
                (None, None, qb * dt),
            )
            Q = np.zeros((9, 9))
            for i in range(3):
                for j in range(i, 3):
                    v = blocks[i][j]
                    assert v is not None
                    Q[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] = v * I3
                    Q[3 * j : 3 * j + 3, 3 * i : 3 * i + 3] = v * I3
            P = F @ P @ F.T + Q
            R, w, s = R_new, w_new, e
        self.state = AttitudeState(step=s, R_w_b=R, omega_b=w, bias=bias, P=0.5 * (P + P.T))

    def _update(self, y: FloatArray, sl: slice, cov: FloatArray, kind: str) -> bool:
        st = self.state
        assert st is not None
        P = st.P
        S = P[sl, sl] + cov
        try:
            Sinv = np.linalg.inv(S)
        except np.linalg.LinAlgError:
            return False
        nis = float(y @ Sinv @ y)
        ok = bool(np.isfinite(nis) and nis <= self.config.gate_nis)
        self.nis_log.append((kind, nis, ok))
        if not ok:
            return False
        K = P[:, sl] @ Sinv
        dx = K @ y
        H = np.zeros((3, 9))
        H[:, sl] = np.eye(3)
        IKH = np.eye(9) - K @ H
        P = IKH @ P @ IKH.T + K @ cov @ K.T  # Joseph form
        self.state = AttitudeState(
            step=st.step, R_w_b=st.R_w_b @ exp_so3(dx[:3]), omega_b=st.omega_b + dx[3:6],
            bias=st.bias + dx[6:], P=0.5 * (P + P.T),
        )  # fmt: skip
        return True

    def update_attitude(self, R_meas: FloatArray, cov: FloatArray) -> bool:
        """Update with a measured attitude ``R_meas = R exp(v)``, ``v ~ N(0, cov)`` (3 × 3,
        rad², body frame); True if the gate accepted it."""
        st = self.state
        assert st is not None
        y = np.asarray(log_so3(st.R_w_b.T @ np.asarray(R_meas, dtype=np.float64)))
        return self._update(y, slice(0, 3), self._floored(cov, self.config.attitude_floor_rad), "R")

    def update_rate(self, omega_meas: FloatArray, cov: FloatArray) -> bool:
        """Update with a measured body rate ``ω_m = ω + v``, ``v ~ N(0, cov)`` (rad²/s²)."""
        st = self.state
        assert st is not None
        y = np.asarray(omega_meas, dtype=np.float64) - st.omega_b
        return self._update(y, slice(3, 6), self._floored(cov, self.config.rate_floor_radps), "w")

    @staticmethod
    def _floored(cov: FloatArray, floor: float) -> FloatArray:
        C = np.asarray(cov, dtype=np.float64).reshape(3, 3)
        return 0.5 * (C + C.T) + np.eye(3) * floor**2
