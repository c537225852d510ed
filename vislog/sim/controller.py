"""Flatness-based helicopter controller: outer position loop, inner attitude loop, moment inversion.

Design (``docs/simulation.md`` §3; after Koo & Sastry's outer flatness as used in §5.1 of the
paper, and the geometric SE(3) controller of Lee, Leok & McClamroch, CDC 2010, in NED form):

1. **Outer system, approximately flat.** With the coupling terms ``a1s, b1s, T_T/T_M`` neglected,
   eq. (11) reads ``m p̈ = −T_M R e3 + m g e3``: position and heading are flat outputs, and the
   nominal attitude, thrust and angular velocity follow from ``(p̈, p⃛, ψ, ψ̇)``
   (:func:`nominal_attitude`).
2. **Position loop.** ``F = m (p̈_r − K_p e_p − K_d e_v − K_i ∫e_p − g e3) − R f_par``, with the
   parasitic in-plane force ``f_par = [−T_M sin a1s, T_M sin b1s − T_T, 0]`` of the previous
   controls (switch it off with ``compensate_parasitic=False`` for the pure approximation). The
   desired thrust axis is ``b3d = −F/|F|``, the thrust ``T = −F·(R e3)``, the heading enters
   through ``c1 = (cos ψ, sin ψ, 0)``: ``b2d = b3d × c1/|·|``, ``b1d = b2d × b3d``.
3. **Attitude loop.** ``e_R = ½ vee(R_dᵀR − RᵀR_d)``, ``e_Ω = ω − RᵀR_d ω_d`` and
   ``τ_d = −k_R e_R − k_Ω e_Ω + ω × Jω``.
4. **Moment-map inversion.** ``T_M = T/(cos a1s cos b1s)`` with the previous flapping, then
   Newton's method (analytic 3×3 Jacobian, warm start from the previous controls) solves the full
   moment map ``τ_b(T_M, T_T, a1s, b1s) = τ_d`` for ``(T_T, a1s, b1s)``; the result is clipped to
   the input limits.

The controller is designed on the approximate model and runs on the full model; it consumes an
estimated state, never the truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import vee
from vislog.sim.dynamics import _K, _pack, _saturate4, _wrench
from vislog.sim.observers.base import StateEstimate
from vislog.sim.params import HelicopterParams
from vislog.sim.reference_path import FlatOutput
from vislog.sim.state import Controls

FloatArray = NDArray[np.float64]

_E3 = np.array([0.0, 0.0, 1.0])


def _as3(v: object, name: str) -> FloatArray:
    arr = np.array(v, dtype=np.float64)
    if arr.shape == ():
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be a non-negative scalar or 3-vector, got {v!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True)
class ControllerGains:
    """Gains of the flatness-based controller.

    Attributes
    ----------
    kp_per_s2, kd_per_s, ki_per_s3 : (3,) float64
        Position-loop gains on ``e_p`` (1/s²), ``e_v`` (1/s) and ``∫e_p`` (1/s³), per axis of ``w``.
    integral_limit_ms : float
        Clamp of each component of ``∫e_p``, m s (anti-windup).
    k_R_Nm_per_rad, k_Omega_Nms_per_rad : (3,) float64
        Attitude-loop gains per body axis.
    newton_iters : int
        Newton iterations of the moment-map inversion per control step.
    compensate_parasitic : bool
        Subtract the parasitic rotor force ``R f_par`` of the previous controls in the position
        loop (True) or use the pure Koo-Sastry approximation ``f_b ≈ [0, 0, −T_M]`` (False).
    """

    kp_per_s2: FloatArray
    kd_per_s: FloatArray
    ki_per_s3: FloatArray
    integral_limit_ms: float
    k_R_Nm_per_rad: FloatArray
    k_Omega_Nms_per_rad: FloatArray
    newton_iters: int = 4
    compensate_parasitic: bool = True

    def __post_init__(self) -> None:
        for name in ("kp_per_s2", "kd_per_s", "ki_per_s3", "k_R_Nm_per_rad", "k_Omega_Nms_per_rad"):
            object.__setattr__(self, name, _as3(getattr(self, name), f"ControllerGains.{name}"))
        if not self.integral_limit_ms >= 0.0:
            raise ValueError("ControllerGains.integral_limit_ms must be >= 0")
        if self.newton_iters < 1:
            raise ValueError("ControllerGains.newton_iters must be >= 1")

    @classmethod
    def from_bandwidths(
        cls,
        params: HelicopterParams,
        *,
        position_wn_radps: float = 1.2,
        position_zeta: float = 0.9,
        ki_per_s3: float = 0.15,
        integral_limit_ms: float = 2.0,
        attitude_wn_radps: tuple[float, float, float] = (8.0, 8.0, 4.0),
        attitude_zeta: float = 0.8,
        compensate_parasitic: bool = True,
    ) -> ControllerGains:
        """Gains from loop bandwidths: ``K_p = ω_n²``, ``K_d = 2ζω_n``, ``k_R = J ω_n²``, ``k_Ω = 2ζJω_n``.

        The defaults are the values validated for the X-Cell set (``docs/simulation.md`` §3):
        position ω_n = 1.2 rad/s, ζ = 0.9, K_i = 0.15 s⁻³ (clamped at ±2 m s); attitude
        ω_n = 8 rad/s (roll, pitch) and 4 rad/s (yaw), ζ = 0.8, i.e. well below the ≈38 rad/s
        servo bandwidth.
        """
        wn = np.asarray(attitude_wn_radps, dtype=np.float64)
        J = np.array([params.Ixx_kgm2, params.Iyy_kgm2, params.Izz_kgm2])
        return cls(
            kp_per_s2=np.full(3, position_wn_radps**2),
            kd_per_s=np.full(3, 2.0 * position_zeta * position_wn_radps),
            ki_per_s3=np.full(3, ki_per_s3),
            integral_limit_ms=integral_limit_ms,
            k_R_Nm_per_rad=J * wn**2,
            k_Omega_Nms_per_rad=2.0 * attitude_zeta * J * wn,
            compensate_parasitic=compensate_parasitic,
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class ControllerState:
    """Memory of the controller between steps: integral of ``e_p`` (m s) and the last controls."""

    integral_ms: FloatArray
    u_prev: Controls


def initial_controller_state(u0: Controls) -> ControllerState:
    """Zero integrator and ``u0`` (e.g. the hover trim) as the warm start."""
    return ControllerState(integral_ms=np.zeros(3), u_prev=u0)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a × b`` of two 3-vectors (cheaper than ``np.cross`` for single vectors)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _normalize(u: FloatArray) -> tuple[FloatArray, float]:
    n = float(math.sqrt(float(u @ u)))
    if n < 1e-12:
        raise ValueError("cannot normalise a zero vector")
    return u / n, n


def nominal_attitude(
    a_w: FloatArray, j_w: FloatArray, psi_rad: float, psi_dot_radps: float, g_mps2: float
) -> tuple[FloatArray, FloatArray, float]:
    """Flat map of the approximate outer system: attitude, body rate and specific thrust.

    With ``f_b ≈ [0, 0, −T_M]``, ``p̈ = −(T_M/m) R e3 + g e3``, so ``b3 = −t/|t|`` with
    ``t = p̈ − g e3``, ``T_M/m = |t|``, and the heading fixes ``b2 = b3 × c1/|·|``,
    ``b1 = b2 × b3``, ``c1 = (cos ψ, sin ψ, 0)``. Differentiating once (with ``ṫ = p⃛``) gives
    ``Ṙ`` and ``ω = vee(RᵀṘ)``.

    Parameters
    ----------
    a_w, j_w : (3,) float64
        Reference acceleration (m/s²) and jerk (m/s³) in ``w``.
    psi_rad, psi_dot_radps : float
        Reference heading and its rate.
    g_mps2 : float
        Gravity.

    Returns
    -------
    R_w_b : (3, 3) float64
        Nominal attitude.
    omega_b : (3,) float64
        Nominal body angular velocity, rad/s.
    thrust_per_mass : float
        ``T_M / m``, m/s².
    """
    t = np.asarray(a_w, dtype=np.float64) - g_mps2 * _E3
    n_t, t_norm = _normalize(-t)
    b3 = n_t
    P3 = np.eye(3) - np.outer(b3, b3)
    b3_dot = -(P3 @ np.asarray(j_w, dtype=np.float64)) / t_norm
    c1 = np.array([math.cos(psi_rad), math.sin(psi_rad), 0.0])
    c1_dot = psi_dot_radps * np.array([-math.sin(psi_rad), math.cos(psi_rad), 0.0])
    u = _cross(b3, c1)
    b2, u_norm = _normalize(u)
    u_dot = _cross(b3_dot, c1) + _cross(b3, c1_dot)
    b2_dot = (u_dot - b2 * float(b2 @ u_dot)) / u_norm
    b1 = _cross(b2, b3)
    b1_dot = _cross(b2_dot, b3) + _cross(b2, b3_dot)
    R = np.column_stack([b1, b2, b3])
    R_dot = np.column_stack([b1_dot, b2_dot, b3_dot])
    omega = vee(R.T @ R_dot)
    return R, np.asarray(omega), t_norm


_F64 = np.dtype(np.float64)


def _floats3(v: object) -> tuple[float, float, float]:
    """A 3-vector as three Python floats (one ``tolist``, no per-element numpy call); a float64
    array (the usual case) skips ``np.asarray``, which would return it unchanged."""
    if type(v) is np.ndarray and v.dtype is _F64:
        x, y, z = v.tolist()
    else:
        x, y, z = np.asarray(v, dtype=np.float64).tolist()
    return x, y, z


def _rows3(M: object) -> list[list[float]]:
    """The rows of a 3×3 matrix as lists of Python floats."""
    if type(M) is np.ndarray and M.dtype is _F64:
        rows: list[list[float]] = M.tolist()
    else:
        rows = np.asarray(M, dtype=np.float64).tolist()
    return rows


def _newton(
    tau: tuple[float, float, float],
    TM: float,
    guess: tuple[float, float, float],
    k: _K,
    iters: int,
) -> tuple[float, float, float]:
    """Newton's method on the moment map at fixed ``T_M``: the iterate ``(T_T, a1s, b1s)``.

    Each iteration evaluates the torque of :func:`~vislog.sim.dynamics._wrench` and the
    analytic Jacobian ``∂τ_b/∂(T_T, a1s, b1s)`` at the same point from one set of ``sin``/``cos``/
    ``sqrt`` (the same expressions, so the same bits as calling both), ``Q_M`` once (it depends
    on ``T_M`` alone), and solves the step by Cramer's rule. Stops
    when ``max |τ − τ_b| < 1e-12`` N m or after ``iters`` steps; raises ``ZeroDivisionError`` on a
    singular Jacobian.
    """
    TT, a, b = guess
    t0, t1, t2 = tau
    s = k.sigma
    QM = k.CMQ * TM * math.sqrt(TM) + k.DMQ if TM > 0.0 else k.DMQ
    sQM, nsQM = s * QM, -s * QM
    Kb, Ka, hM, yM, lM, hT, lT = k.Kb, k.Ka, k.hM, k.yM, k.lM, k.hT, k.lT
    CTQ, DTQ = k.CTQ, k.DTQ
    nTM = -TM
    TMhM, TMyM, TMlM = TM * hM, TM * yM, TM * lM
    yMTM = yM * TM
    for _ in range(iters):
        sa = math.sin(a)
        ca = math.cos(a)
        sb = math.sin(b)
        cb = math.cos(b)
        XM = nTM * sa
        YM = TM * sb
        ZM = nTM * ca * cb
        YT = -TT
        aTT = abs(TT)
        sq = math.sqrt(aTT)
        QT = CTQ * aTT * sq + DTQ
        r0 = t0 - (Kb * b - sQM * sa + YM * hM + ZM * yM + YT * hT)
        r1 = t1 - (Ka * a + sQM * sb - QT - XM * hM + ZM * lM)
        r2 = t2 - (nsQM * ca * cb - YM * lM - yM * XM - YT * lT)
        if max(abs(r0), abs(r1), abs(r2)) < 1e-12:
            break
        dQT = 1.5 * CTQ * sq * (1.0 if TT >= 0.0 else -1.0)
        # The Jacobian (rows τx, τy, τz; columns T_T, a1s, b1s).
        ja, jb, jc = -hT, nsQM * ca + TMyM * sa * cb, Kb + TMhM * cb + TMyM * ca * sb
        jd, je, jf = -dQT, Ka + TMhM * ca + TMlM * sa * cb, sQM * cb + TMlM * ca * sb
        jg, jh, ji = lT, sQM * sa * cb + yMTM * ca, sQM * ca * sb - TMlM * cb
        # Cramer's rule
        det = ja * (je * ji - jf * jh) - jb * (jd * ji - jf * jg) + jc * (jd * jh - je * jg)
        if abs(det) < 1e-300:
            raise ZeroDivisionError("singular moment-map Jacobian")
        TT += (r0 * (je * ji - jf * jh) - jb * (r1 * ji - jf * r2) + jc * (r1 * jh - je * r2)) / det
        a += (ja * (r1 * ji - jf * r2) - r0 * (jd * ji - jf * jg) + jc * (jd * r2 - r1 * jg)) / det
        b += (ja * (je * r2 - r1 * jh) - jb * (jd * r2 - r1 * jg) + r0 * (jd * jh - je * jg)) / det
    return TT, a, b


def _invert(
    tau: tuple[float, float, float],
    TM: float,
    guess: tuple[float, float, float],
    k: _K,
    iters: int,
) -> tuple[float, float, float, float]:
    """:func:`_newton` and the residual ``max |τ − τ_b|`` at its iterate, N m."""
    TT, a, b = _newton(tau, TM, guess, k, iters)
    _, _, _, tx, ty, tz = _wrench(TM, TT, a, b, k)
    res = max(abs(tau[0] - tx), abs(tau[1] - ty), abs(tau[2] - tz))
    return TT, a, b, res


def invert_moment_map(
    tau_d_b: FloatArray,
    T_M_N: float,
    params: HelicopterParams,
    *,
    guess: tuple[float, float, float] | None = None,
    iters: int = 8,
) -> tuple[float, float, float, float]:
    """Solve ``τ_b(T_M, T_T, a1s, b1s) = τ_d`` for ``(T_T, a1s, b1s)`` at fixed ``T_M`` (Newton).

    Parameters
    ----------
    tau_d_b : (3,) float64
        Desired body torque, N m.
    T_M_N : float
        Main-rotor thrust, N.
    params : HelicopterParams
        Model (the full moment map of :func:`vislog.sim.dynamics.body_wrench`).
    guess : (T_T_N, a1s_rad, b1s_rad) or None
        Warm start; ``None`` starts from the tail thrust that balances ``Q_M`` and zero flapping.
    iters : int
        Maximum Newton iterations (stops early below 1e-12 N m).

    Returns
    -------
    T_T_N, a1s_rad, b1s_rad : float
        Unclipped solution.
    residual_Nm : float
        ``max |τ_b − τ_d|`` at the solution.
    """
    k = _pack(params)
    tau = (float(tau_d_b[0]), float(tau_d_b[1]), float(tau_d_b[2]))
    if guess is None:
        QM = k.CMQ * max(T_M_N, 0.0) ** 1.5 + k.DMQ
        guess = (k.sigma * QM / k.lT, 0.0, 0.0)
    return _invert(tau, float(T_M_N), guess, k, iters)


def _demand(
    z: Sequence[float], c: Sequence[float]
) -> tuple[float, float, float, float, float, float, float]:
    """The controller's algebra, estimate and reference to torque demand (module docstring, 2-3).

    Float arithmetic and ``sqrt`` only (``sin``/``cos`` come in ``z``): run by the single run in
    Python and by the ensembles compiled (:mod:`vislog.sim._control_compiled`, the same bits).
    ``max``/``min`` of two are written as Python evaluates them. Raises ``ZeroDivisionError``
    where ``b2`` is undefined (thrust axis along both the heading and the current ``b1``).

    ``z`` (43 floats): the estimate's ``p, v`` (m, m/s), ``R`` (rows), ``ω`` (rad/s); the
    reference ``p, v, a, j``; ``cos ψ, sin ψ, ψ̇``; the integral ``∫e_p`` (m s), ``dt`` (s), its
    clamp; the previous ``T_M, T_T`` (N), ``1.0`` to compensate the parasitic force (else
    ``0.0``), ``sin a1s, sin b1s``. ``c`` (21): ``K_p, K_d, K_i, k_R, k_Ω`` (3 each), ``m, g,
    I_xx, I_yy, I_zz, I_xz``. Returns the torque demand ``τ_d`` (N m, 3), the thrust
    ``max(−F·(R e3), 0)`` (N) and the new integral (3).
    """
    px, py, pz, vx, vy, vz = z[0], z[1], z[2], z[3], z[4], z[5]
    r00, r01, r02, r10, r11, r12 = z[6], z[7], z[8], z[9], z[10], z[11]
    r20, r21, r22, wx, wy, wz = z[12], z[13], z[14], z[15], z[16], z[17]
    rpx, rpy, rpz, rvx, rvy, rvz = z[18], z[19], z[20], z[21], z[22], z[23]
    rax, ray, raz, j0, j1, j2 = z[24], z[25], z[26], z[27], z[28], z[29]
    cp, sp, psi_dot, ix, iy, iz = z[30], z[31], z[32], z[33], z[34], z[35]
    dt_s, lim, TMp, TTp, comp, sap, sbp = z[36], z[37], z[38], z[39], z[40], z[41], z[42]
    kp0, kp1, kp2, kd0, kd1, kd2 = c[0], c[1], c[2], c[3], c[4], c[5]
    ki0, ki1, ki2 = c[6], c[7], c[8]
    kR0, kR1, kR2, kW0, kW1, kW2 = c[9], c[10], c[11], c[12], c[13], c[14]
    m, g, Ixx, Iyy, Izz, Ixz = c[15], c[16], c[17], c[18], c[19], c[20]
    epx, epy, epz = px - rpx, py - rpy, pz - rpz
    evx, evy, evz = vx - rvx, vy - rvy, vz - rvz
    # min(max(i + e dt, -lim), lim)
    ix, iy, iz = ix + epx * dt_s, iy + epy * dt_s, iz + epz * dt_s
    ix, iy, iz = (
        (-lim if -lim > ix else ix),
        (-lim if -lim > iy else iy),
        (-lim if -lim > iz else iz),
    )
    ix, iy, iz = (lim if lim < ix else ix), (lim if lim < iy else iy), (lim if lim < iz else iz)
    Fx = m * (rax - kp0 * epx - kd0 * evx - ki0 * ix)
    Fy = m * (ray - kp1 * epy - kd1 * evy - ki1 * iy)
    Fz = m * (raz - kp2 * epz - kd2 * evz - ki2 * iz - g)
    if comp != 0.0:
        f0, f1 = -TMp * sap, TMp * sbp - TTp
        Fx -= r00 * f0 + r01 * f1
        Fy -= r10 * f0 + r11 * f1
        Fz -= r20 * f0 + r21 * f1
    # Degenerate cases are handled: no thrust demanded (keep the current thrust axis), thrust
    # axis along the heading (keep the current b1), singular flat map (no rate feed-forward).
    FF = Fx * Fx + Fy * Fy + Fz * Fz
    if FF > 1e-18:
        nF = math.sqrt(FF)
        z0, z1, z2 = -Fx / nF, -Fy / nF, -Fz / nF  # b3d
    else:
        z0, z1, z2 = r02, r12, r22
    thrust = -(Fx * r02 + Fy * r12 + Fz * r22)
    thrust = 0.0 if thrust < 0.0 else thrust  # max(thrust, 0.0)
    u0, u1, u2 = z1 * 0.0 - z2 * sp, z2 * cp - z0 * 0.0, z0 * sp - z1 * cp  # b3d × c1
    if u0 * u0 + u1 * u1 + u2 * u2 < 1e-18:
        u0, u1, u2 = z1 * r20 - z2 * r10, z2 * r00 - z0 * r20, z0 * r10 - z1 * r00
    n2 = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    y0, y1, y2 = u0 / n2, u1 / n2, u2 / n2  # b2d
    x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0  # b1d = b2d × b3d
    # The body rate ω of nominal_attitude: b3 = −t/|t|, t = p̈ − g e3, heading c1, and
    # ω = vee(RᵀṘ) as ω_x = ½(b3·ḃ2 − b2·ḃ3) and cyclic; none where |t| or |b3 × c1| < 1e-12.
    o0 = o1 = o2 = 0.0
    nx, ny, nz = -rax, -ray, -(raz - g)
    tn = math.sqrt(nx * nx + ny * ny + nz * nz)
    b30, b31, b32 = (nx / tn, ny / tn, nz / tn) if not tn < 1e-12 else (0.0, 0.0, 0.0)
    d = b30 * j0 + b31 * j1 + b32 * j2
    e0, e1 = -psi_dot * sp, psi_dot * cp  # ċ1 = (e0, e1, 0)
    n0, n1, n2_ = b31 * 0.0 - b32 * sp, b32 * cp - b30 * 0.0, b30 * sp - b31 * cp  # b3 × c1
    un = math.sqrt(n0 * n0 + n1 * n1 + n2_ * n2_)
    if not (tn < 1e-12 or un < 1e-12):
        t0, t1, t2 = -(j0 - b30 * d) / tn, -(j1 - b31 * d) / tn, -(j2 - b32 * d) / tn  # ḃ3
        b20, b21, b22 = n0 / un, n1 / un, n2_ / un
        ud0 = (t1 * 0.0 - t2 * sp) + (b31 * 0.0 - b32 * e1)  # u̇ = ḃ3 × c1 + b3 × ċ1
        ud1 = (t2 * cp - t0 * 0.0) + (b32 * e0 - b30 * 0.0)
        ud2 = (t0 * sp - t1 * cp) + (b30 * e1 - b31 * e0)
        e = b20 * ud0 + b21 * ud1 + b22 * ud2
        s0, s1, s2 = (ud0 - b20 * e) / un, (ud1 - b21 * e) / un, (ud2 - b22 * e) / un  # ḃ2
        b10, b11, b12 = b21 * b32 - b22 * b31, b22 * b30 - b20 * b32, b20 * b31 - b21 * b30
        f0 = (s1 * b32 - s2 * b31) + (b21 * t2 - b22 * t1)  # ḃ1 = ḃ2 × b3 + b2 × ḃ3
        f1 = (s2 * b30 - s0 * b32) + (b22 * t0 - b20 * t2)
        f2 = (s0 * b31 - s1 * b30) + (b20 * t1 - b21 * t0)
        o0 = 0.5 * ((b30 * s0 + b31 * s1 + b32 * s2) - (b20 * t0 + b21 * t1 + b22 * t2))
        o1 = 0.5 * ((b10 * t0 + b11 * t1 + b12 * t2) - (b30 * f0 + b31 * f1 + b32 * f2))
        o2 = 0.5 * ((b20 * f0 + b21 * f1 + b22 * f2) - (b10 * s0 + b11 * s1 + b12 * s2))
    # e_R = ½ vee(R_dᵀR − RᵀR_d) = ½ (N21 − N12, N02 − N20, N10 − N01), N = R_dᵀR; the
    # columns of R are c0 = (r00, r10, r20), c1 = (r01, r11, r21), c2 = (r02, r12, r22).
    eRx = 0.5 * ((z0 * r01 + z1 * r11 + z2 * r21) - (y0 * r02 + y1 * r12 + y2 * r22))
    eRy = 0.5 * ((x0 * r02 + x1 * r12 + x2 * r22) - (z0 * r00 + z1 * r10 + z2 * r20))
    eRz = 0.5 * ((y0 * r00 + y1 * r10 + y2 * r20) - (x0 * r01 + x1 * r11 + x2 * r21))
    # e_Ω = ω − Rᵀ(R_d ω_d)
    q0 = x0 * o0 + y0 * o1 + z0 * o2
    q1 = x1 * o0 + y1 * o1 + z1 * o2
    q2 = x2 * o0 + y2 * o1 + z2 * o2
    eWx = wx - (r00 * q0 + r10 * q1 + r20 * q2)
    eWy = wy - (r01 * q0 + r11 * q1 + r21 * q2)
    eWz = wz - (r02 * q0 + r12 * q1 + r22 * q2)
    Jx, Jy, Jz = Ixx * wx - Ixz * wz, Iyy * wy, Izz * wz - Ixz * wx
    return (
        -kR0 * eRx - kW0 * eWx + (wy * Jz - wz * Jy),
        -kR1 * eRy - kW1 * eWy + (wz * Jx - wx * Jz),
        -kR2 * eRz - kW2 * eWz + (wx * Jy - wy * Jx),
        thrust,
        ix,
        iy,
        iz,
    )


#: The last ``(gains, k)`` of :func:`_consts` and their constants; holding them keeps their ids
#: from being reused (both are frozen).
_CONSTS: tuple[ControllerGains, _K, tuple[float, ...], FloatArray] | None = None


def _consts(gains: ControllerGains, k: _K) -> tuple[tuple[float, ...], FloatArray]:
    """The constants ``c`` of :func:`_demand` (gains, mass, gravity, inertia) as floats and as an
    array, cached for the last ``gains`` and ``k``."""
    global _CONSTS
    last = _CONSTS
    if last is not None and last[0] is gains and last[1] is k:
        return last[2], last[3]
    loop = (
        gains.kp_per_s2, gains.kd_per_s, gains.ki_per_s3, gains.k_R_Nm_per_rad,
        gains.k_Omega_Nms_per_rad,
    )  # fmt: skip
    c = (*(e for v in loop for e in _floats3(v)), k.m, k.g, k.Ixx, k.Iyy, k.Izz, k.Ixz)
    c_arr = np.array(c)
    c_arr.setflags(write=False)
    _CONSTS = (gains, k, c, c_arr)
    return c, c_arr


def flatness_control(
    estimate: StateEstimate,
    ref: FlatOutput,
    memory: ControllerState,
    dt_s: float,
    params: HelicopterParams,
    gains: ControllerGains,
    *,
    kernel: Callable[[FloatArray, FloatArray], tuple[float, ...]] | None = None,
) -> tuple[Controls, ControllerState]:
    """One control step: estimated state and reference flat outputs to clipped rotor inputs.

    Parameters
    ----------
    estimate : StateEstimate
        State the controller believes (``p_w_b``, ``v_w``, ``R_w_b``, ``omega_b``).
    ref : FlatOutput
        Reference ``(p, ψ)`` and derivatives at the same time.
    memory : ControllerState
        Integrator and previous controls (warm start of the inversion).
    dt_s : float
        Control period, s (integrator step).
    params : HelicopterParams
        Design model (mass, inertia, moment map, limits).
    gains : ControllerGains
        Loop gains.
    kernel : callable or None
        The compiled :func:`_demand` (``vislog.sim._control_compiled.demand``, the ensembles':
        the same bits); ``None`` runs it in Python.

    Returns
    -------
    controls : Controls
        Commanded inputs, within the limits of ``params``.
    memory : ControllerState
        Updated controller memory.
    """
    k = _pack(params)
    TMp, TTp, ap, bp = memory.u_prev.as_tuple()
    comp = gains.compensate_parasitic
    sap, sbp = (math.sin(ap), math.sin(bp)) if comp else (0.0, 0.0)
    psi = ref.psi
    z = (
        *_floats3(estimate.p_w_b),
        *_floats3(estimate.v_w),
        *(v for row in _rows3(estimate.R_w_b) for v in row),
        *_floats3(estimate.omega_b),
        *_floats3(ref.p),
        *_floats3(ref.v),
        *_floats3(ref.a),
        *_floats3(ref.j),
        math.cos(psi),
        math.sin(psi),
        ref.psi_dot,
        *_floats3(memory.integral_ms),
        dt_s,
        gains.integral_limit_ms,
        TMp,
        TTp,
        1.0 if comp else 0.0,
        sap,
        sbp,
    )
    c, c_arr = _consts(gains, k)
    if kernel is None:
        t0, t1, t2, thrust, ix, iy, iz = _demand(z, c)
    else:
        t0, t1, t2, thrust, ix, iy, iz = kernel(np.array(z), c_arr)
    tau = (t0, t1, t2)
    TM = thrust / (math.cos(ap) * math.cos(bp))
    TM = min(max(TM, 0.0), k.TMmax)
    try:
        TT, a, b = _newton(tau, TM, (TTp, ap, bp), k, gains.newton_iters)
    except ZeroDivisionError:
        TT, a, b = TTp, ap, bp
    if not (math.isfinite(TT) and math.isfinite(a) and math.isfinite(b)):
        # The residual of the last iterate, which the solver evaluates (_invert): math.sin
        # raises on an infinite angle there, as it did before this guard's fallback.
        _wrench(TM, TT, a, b, k)
        TT, a, b = TTp, ap, bp
    u = Controls(*_saturate4(TM, TT, a, b, k))
    return u, ControllerState(integral_ms=np.array([ix, iy, iz]), u_prev=u)
