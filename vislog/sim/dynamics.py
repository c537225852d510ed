"""Full rigid-body helicopter model, eqs. (11)-(13) of Shakernia et al. (CDC 1999), and RK4.

Model (``docs/simulation.md`` §1; frames NED / FRD, ``R_w_b = Rz(ψ) Ry(θ) Rx(φ)``):

.. math::

    \\ddot p = \\tfrac1m R f_b + g e_3, \\qquad \\dot R = R \\hat\\omega, \\qquad
    \\dot\\omega = J^{-1}(\\tau_b - \\omega \\times J\\omega)

with the force and moment generation of main and tail rotor

.. math::

    f_b = \\begin{bmatrix} X_M \\\\ Y_M + Y_T \\\\ Z_M \\end{bmatrix}, \\quad
    X_M = -T_M \\sin a_{1s},\\ Y_M = T_M \\sin b_{1s},\\ Z_M = -T_M \\cos a_{1s}\\cos b_{1s},\\
    Y_T = -T_T

    \\tau_b = r_M \\times f_M + r_T \\times f_T + (R_M, M_M + M_T, N_M)

    R_M = K_b b_{1s} - \\sigma Q_M \\sin a_{1s},\\ M_M = K_a a_{1s} + \\sigma Q_M \\sin b_{1s},\\
    N_M = -\\sigma Q_M \\cos a_{1s} \\cos b_{1s},\\ M_T = -Q_T

    Q_M = C_M^Q T_M^{1.5} + D_M^Q, \\qquad Q_T = C_T^Q |T_T|^{1.5} + D_T^Q

where ``r_M = (-l_M, y_M, -h_M)``, ``r_T = (-l_T, 0, -h_T)`` and ``σ = rotor_direction``. The
lever-arm terms are the exact cross products (including ``-y_M X_M`` in yaw, which the notes drop;
it is zero for ``y_M = 0``). The applied controls are the commanded ones clipped to the limits of
:class:`~vislog.sim.params.HelicopterParams`, optionally behind a first-order lag.

Two layers: the public, array-based functions (:func:`derivative`, :func:`rk4_step`,
:func:`body_wrench`, :func:`hover_trim`) for tests and callers, and a scalar kernel on flat lists
of Python floats (``_deriv_vec`` / ``_rk4_vec``) that the closed loop runs 1,000 times per simulated
second; both evaluate the same code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import matrix_from_euler_zyx, project_to_so3
from vislog.sim.params import HelicopterParams
from vislog.sim.state import Controls, RigidBodyState, StateDerivative

FloatArray = NDArray[np.float64]


class _K(NamedTuple):
    """Parameters unpacked to Python floats for the scalar kernel."""

    m: float
    g: float
    Ixx: float
    Iyy: float
    Izz: float
    Ixz: float
    iJxx: float
    iJyy: float
    iJzz: float
    iJxz: float
    hM: float
    lM: float
    yM: float
    lT: float
    hT: float
    Ka: float
    Kb: float
    CMQ: float
    DMQ: float
    CTQ: float
    DTQ: float
    sigma: float
    flap: float
    TMmax: float
    TTmin: float
    TTmax: float
    tau: float


#: The last plant packed by :func:`_pack` and its constants (the controller packs its plant every
#: control tick): ``(params, k)``; holding ``params`` keeps its id from being reused.
_PACKED: tuple[HelicopterParams, _K] | None = None


def _pack(params: HelicopterParams) -> _K:
    """The plant constants of ``params`` (frozen), cached for the last ``params`` object."""
    global _PACKED
    last = _PACKED
    if last is not None and last[0] is params:
        return last[1]
    k = _pack_new(params)
    _PACKED = (params, k)
    return k


def _pack_new(params: HelicopterParams) -> _K:
    det = params.Ixx_kgm2 * params.Izz_kgm2 - params.Ixz_kgm2**2
    return _K(
        m=float(params.mass_kg),
        g=float(params.g_mps2),
        Ixx=float(params.Ixx_kgm2),
        Iyy=float(params.Iyy_kgm2),
        Izz=float(params.Izz_kgm2),
        Ixz=float(params.Ixz_kgm2),
        iJxx=float(params.Izz_kgm2 / det),
        iJyy=float(1.0 / params.Iyy_kgm2),
        iJzz=float(params.Ixx_kgm2 / det),
        iJxz=float(params.Ixz_kgm2 / det),
        hM=float(params.h_M_m),
        lM=float(params.l_M_m),
        yM=float(params.y_M_m),
        lT=float(params.l_T_m),
        hT=float(params.h_T_m),
        Ka=float(params.K_a_Nm_per_rad),
        Kb=float(params.K_b_Nm_per_rad),
        CMQ=float(params.C_MQ),
        DMQ=float(params.D_MQ_Nm),
        CTQ=float(params.C_TQ),
        DTQ=float(params.D_TQ_Nm),
        sigma=float(params.rotor_direction),
        flap=float(params.flap_max_rad),
        TMmax=float(params.T_M_max_N),
        TTmin=float(params.T_T_min_N),
        TTmax=float(params.T_T_max_N),
        tau=float(params.actuator_tau_s),
    )


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def _saturate4(
    TM: float, TT: float, a: float, b: float, k: _K
) -> tuple[float, float, float, float]:
    return (
        _clip(TM, 0.0, k.TMmax),
        _clip(TT, k.TTmin, k.TTmax),
        _clip(a, -k.flap, k.flap),
        _clip(b, -k.flap, k.flap),
    )


def _wrench(
    TM: float, TT: float, a: float, b: float, k: _K
) -> tuple[float, float, float, float, float, float]:
    """Body force (N) and torque (N m) of the rotors, eq. (11) and the moment map (scalar)."""
    sa = math.sin(a)
    ca = math.cos(a)
    sb = math.sin(b)
    cb = math.cos(b)
    XM = -TM * sa
    YM = TM * sb
    ZM = -TM * ca * cb
    YT = -TT
    QM = k.CMQ * TM * math.sqrt(TM) + k.DMQ if TM > 0.0 else k.DMQ
    aTT = abs(TT)
    QT = k.CTQ * aTT * math.sqrt(aTT) + k.DTQ
    s = k.sigma
    # r_M x f_M with r_M = (-lM, yM, -hM); r_T x f_T with r_T = (-lT, 0, -hT).
    tx = k.Kb * b - s * QM * sa + YM * k.hM + ZM * k.yM + YT * k.hT
    ty = k.Ka * a + s * QM * sb - QT - XM * k.hM + ZM * k.lM
    tz = -s * QM * ca * cb - YM * k.lM - k.yM * XM - YT * k.lT
    return XM, YM + YT, ZM, tx, ty, tz


def _deriv_vec(
    x: list[float],
    cmd: tuple[float, float, float, float],
    k: _K,
    wrench: tuple[float, float, float, float, float, float] | None = None,
) -> list[float]:
    """Scalar kernel of :func:`derivative` on the flat state of ``RigidBodyState.to_vector``.

    ``wrench`` may carry the rotors' body force and torque when they do not depend on the state
    (no actuator lag: they are a function of the held controls alone).
    """
    if wrench is not None and k.tau <= 0.0:
        fx, fy, fz, tx, ty, tz = wrench
    else:
        TMc, TTc, ac, bc = _saturate4(cmd[0], cmd[1], cmd[2], cmd[3], k)
        if k.tau > 0.0:
            TM, TT, a, b = x[18], x[19], x[20], x[21]
        else:
            TM, TT, a, b = TMc, TTc, ac, bc
        fx, fy, fz, tx, ty, tz = _wrench(TM, TT, a, b, k)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = x[6:15]
    wx, wy, wz = x[15], x[16], x[17]
    im = 1.0 / k.m
    ax = (r00 * fx + r01 * fy + r02 * fz) * im
    ay = (r10 * fx + r11 * fy + r12 * fz) * im
    az = (r20 * fx + r21 * fy + r22 * fz) * im + k.g
    # J w and w x J w
    Jx = k.Ixx * wx - k.Ixz * wz
    Jy = k.Iyy * wy
    Jz = k.Izz * wz - k.Ixz * wx
    mx = tx - (wy * Jz - wz * Jy)
    my = ty - (wz * Jx - wx * Jz)
    mz = tz - (wx * Jy - wy * Jx)
    out = [
        x[3],
        x[4],
        x[5],
        ax,
        ay,
        az,
        # R hat(w), row by row: (R_i1 wz - R_i2 wy, R_i2 wx - R_i0 wz, R_i0 wy - R_i1 wx)
        r01 * wz - r02 * wy,
        r02 * wx - r00 * wz,
        r00 * wy - r01 * wx,
        r11 * wz - r12 * wy,
        r12 * wx - r10 * wz,
        r10 * wy - r11 * wx,
        r21 * wz - r22 * wy,
        r22 * wx - r20 * wz,
        r20 * wy - r21 * wx,
        k.iJxx * mx + k.iJxz * mz,
        k.iJyy * my,
        k.iJxz * mx + k.iJzz * mz,
    ]
    if k.tau > 0.0:
        it = 1.0 / k.tau
        out += [(TMc - TM) * it, (TTc - TT) * it, (ac - a) * it, (bc - b) * it]
    return out


def _rk4_vec(
    x: list[float], cmd: tuple[float, float, float, float], h: float, k: _K
) -> list[float]:
    """One classical RK4 step of the flat state (controls held constant: zero-order hold)."""
    if k.tau <= 0.0 and len(x) == 18:
        return _rk4_rigid(x, _wrench(*_saturate4(cmd[0], cmd[1], cmd[2], cmd[3], k), k), h, k)
    h2 = 0.5 * h
    # Without actuator lag the rotor wrench depends on the held controls only: once per step.
    w = None if k.tau > 0.0 else _wrench(*_saturate4(cmd[0], cmd[1], cmd[2], cmd[3], k), k)
    k1 = _deriv_vec(x, cmd, k, w)
    k2 = _deriv_vec([xi + h2 * di for xi, di in zip(x, k1, strict=True)], cmd, k, w)
    k3 = _deriv_vec([xi + h2 * di for xi, di in zip(x, k2, strict=True)], cmd, k, w)
    k4 = _deriv_vec([xi + h * di for xi, di in zip(x, k3, strict=True)], cmd, k, w)
    h6 = h / 6.0
    return [
        xi + h6 * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
    ]


def _rigid_consts(k: _K) -> tuple[float, ...]:
    """The constants ``c`` of :func:`_rk4_rigid_c` for the plant ``k``."""
    return (1.0 / k.m, k.g, k.Ixx, k.Iyy, k.Izz, k.Ixz, k.iJxx, k.iJyy, k.iJzz, k.iJxz)


def _rk4_rigid(
    x: list[float], w: tuple[float, float, float, float, float, float], h: float, k: _K
) -> list[float]:
    """:func:`_rk4_vec` of the 18-entry state without lag, for the rotor wrench ``w``; fused.

    Every sum and product is the one of :func:`_rk4_vec` and :func:`_deriv_vec`, in the same
    order (only the lookups and the list handling differ), so the step is bit-identical to the
    general kernel (``tests/sim/test_sim_dynamics.py``). The derivative of ``p`` is the stage's
    ``v``, so the stages carry only ``(v, R, ω)``.
    """
    return _rk4_rigid_c(x, w, h, _rigid_consts(k))


def _rk4_rigid_c(
    x: list[float],
    w: tuple[float, float, float, float, float, float],
    h: float,
    c: tuple[float, ...],
) -> list[float]:
    """:func:`_rk4_rigid` with the plant constants ``c`` of :func:`_rigid_consts` given.

    ``x`` is the flat 18-entry state ``(p, v, R row-major, ω)`` of ``RigidBodyState.to_vector``
    (``w`` frame, m, m/s; body rates rad/s), ``w = (f_b, τ_b)`` the rotor wrench (N, N m),
    ``c = (1/m, g, Ixx, Iyy, Izz, Ixz, iJxx, iJyy, iJzz, iJxz)``, ``h`` the step (s). Each stage's
    slope ``k_j`` is :func:`_deriv_vec`'s ``(ṗ, v̇, Ṙ, ω̇)`` (paper eqs. 11-13 with the rotor wrench
    held): ``ṗ = v``, ``v̇ = R f / m + g e3``, ``Ṙ = R ω^``, ``ω̇ = J⁻¹ (τ - ω × J ω)``. Written out
    as one function on local floats (no calls, no lists per stage: this runs 1,000 times per
    simulated second); every sum and product is the one of :func:`_rk4_vec` and
    :func:`_deriv_vec`, in their order, so the step is bit-identical to the general kernel
    (``tests/sim/test_sim_dynamics.py``). ``kJ_i`` is entry ``i`` of the slope of stage ``J``.
    """
    fx, fy, fz, tx, ty, tz = w
    im, g, Ixx, Iyy, Izz, Ixz, iJxx, iJyy, iJzz, iJxz = c
    p0, p1, p2, v0, v1, v2, a00, a01, a02, a10, a11, a12, a20, a21, a22, o0, o1, o2 = x
    h2 = 0.5 * h
    h6 = h / 6.0
    # fmt: off
    # k1: the slope at x itself
    Jx, Jy, Jz = Ixx * o0 - Ixz * o2, Iyy * o1, Izz * o2 - Ixz * o0
    mx, my, mz = tx - (o1 * Jz - o2 * Jy), ty - (o2 * Jx - o0 * Jz), tz - (o0 * Jy - o1 * Jx)
    k1_3 = (a00 * fx + a01 * fy + a02 * fz) * im
    k1_4 = (a10 * fx + a11 * fy + a12 * fz) * im
    k1_5 = (a20 * fx + a21 * fy + a22 * fz) * im + g
    k1_6, k1_7, k1_8 = a01 * o2 - a02 * o1, a02 * o0 - a00 * o2, a00 * o1 - a01 * o0
    k1_9, k1_10, k1_11 = a11 * o2 - a12 * o1, a12 * o0 - a10 * o2, a10 * o1 - a11 * o0
    k1_12, k1_13, k1_14 = a21 * o2 - a22 * o1, a22 * o0 - a20 * o2, a20 * o1 - a21 * o0
    k1_15, k1_16, k1_17 = iJxx * mx + iJxz * mz, iJyy * my, iJxz * mx + iJzz * mz
    # k2: the slope at x + h2 k1 (its p-slope is the stage's v)
    s2_0, s2_1, s2_2 = v0 + h2 * k1_3, v1 + h2 * k1_4, v2 + h2 * k1_5
    r00, r01, r02 = a00 + h2 * k1_6, a01 + h2 * k1_7, a02 + h2 * k1_8
    r10, r11, r12 = a10 + h2 * k1_9, a11 + h2 * k1_10, a12 + h2 * k1_11
    r20, r21, r22 = a20 + h2 * k1_12, a21 + h2 * k1_13, a22 + h2 * k1_14
    wx, wy, wz = o0 + h2 * k1_15, o1 + h2 * k1_16, o2 + h2 * k1_17
    Jx, Jy, Jz = Ixx * wx - Ixz * wz, Iyy * wy, Izz * wz - Ixz * wx
    mx, my, mz = tx - (wy * Jz - wz * Jy), ty - (wz * Jx - wx * Jz), tz - (wx * Jy - wy * Jx)
    k2_3 = (r00 * fx + r01 * fy + r02 * fz) * im
    k2_4 = (r10 * fx + r11 * fy + r12 * fz) * im
    k2_5 = (r20 * fx + r21 * fy + r22 * fz) * im + g
    k2_6, k2_7, k2_8 = r01 * wz - r02 * wy, r02 * wx - r00 * wz, r00 * wy - r01 * wx
    k2_9, k2_10, k2_11 = r11 * wz - r12 * wy, r12 * wx - r10 * wz, r10 * wy - r11 * wx
    k2_12, k2_13, k2_14 = r21 * wz - r22 * wy, r22 * wx - r20 * wz, r20 * wy - r21 * wx
    k2_15, k2_16, k2_17 = iJxx * mx + iJxz * mz, iJyy * my, iJxz * mx + iJzz * mz
    # k3: the slope at x + h2 k2 (its p-slope is the stage's v)
    s3_0, s3_1, s3_2 = v0 + h2 * k2_3, v1 + h2 * k2_4, v2 + h2 * k2_5
    r00, r01, r02 = a00 + h2 * k2_6, a01 + h2 * k2_7, a02 + h2 * k2_8
    r10, r11, r12 = a10 + h2 * k2_9, a11 + h2 * k2_10, a12 + h2 * k2_11
    r20, r21, r22 = a20 + h2 * k2_12, a21 + h2 * k2_13, a22 + h2 * k2_14
    wx, wy, wz = o0 + h2 * k2_15, o1 + h2 * k2_16, o2 + h2 * k2_17
    Jx, Jy, Jz = Ixx * wx - Ixz * wz, Iyy * wy, Izz * wz - Ixz * wx
    mx, my, mz = tx - (wy * Jz - wz * Jy), ty - (wz * Jx - wx * Jz), tz - (wx * Jy - wy * Jx)
    k3_3 = (r00 * fx + r01 * fy + r02 * fz) * im
    k3_4 = (r10 * fx + r11 * fy + r12 * fz) * im
    k3_5 = (r20 * fx + r21 * fy + r22 * fz) * im + g
    k3_6, k3_7, k3_8 = r01 * wz - r02 * wy, r02 * wx - r00 * wz, r00 * wy - r01 * wx
    k3_9, k3_10, k3_11 = r11 * wz - r12 * wy, r12 * wx - r10 * wz, r10 * wy - r11 * wx
    k3_12, k3_13, k3_14 = r21 * wz - r22 * wy, r22 * wx - r20 * wz, r20 * wy - r21 * wx
    k3_15, k3_16, k3_17 = iJxx * mx + iJxz * mz, iJyy * my, iJxz * mx + iJzz * mz
    # k4: the slope at x + h k3 (its p-slope is the stage's v)
    s4_0, s4_1, s4_2 = v0 + h * k3_3, v1 + h * k3_4, v2 + h * k3_5
    r00, r01, r02 = a00 + h * k3_6, a01 + h * k3_7, a02 + h * k3_8
    r10, r11, r12 = a10 + h * k3_9, a11 + h * k3_10, a12 + h * k3_11
    r20, r21, r22 = a20 + h * k3_12, a21 + h * k3_13, a22 + h * k3_14
    wx, wy, wz = o0 + h * k3_15, o1 + h * k3_16, o2 + h * k3_17
    Jx, Jy, Jz = Ixx * wx - Ixz * wz, Iyy * wy, Izz * wz - Ixz * wx
    mx, my, mz = tx - (wy * Jz - wz * Jy), ty - (wz * Jx - wx * Jz), tz - (wx * Jy - wy * Jx)
    k4_3 = (r00 * fx + r01 * fy + r02 * fz) * im
    k4_4 = (r10 * fx + r11 * fy + r12 * fz) * im
    k4_5 = (r20 * fx + r21 * fy + r22 * fz) * im + g
    k4_6, k4_7, k4_8 = r01 * wz - r02 * wy, r02 * wx - r00 * wz, r00 * wy - r01 * wx
    k4_9, k4_10, k4_11 = r11 * wz - r12 * wy, r12 * wx - r10 * wz, r10 * wy - r11 * wx
    k4_12, k4_13, k4_14 = r21 * wz - r22 * wy, r22 * wx - r20 * wz, r20 * wy - r21 * wx
    k4_15, k4_16, k4_17 = iJxx * mx + iJxz * mz, iJyy * my, iJxz * mx + iJzz * mz
    return [
        p0 + h6 * (v0 + 2.0 * (s2_0 + s3_0) + s4_0),
        p1 + h6 * (v1 + 2.0 * (s2_1 + s3_1) + s4_1),
        p2 + h6 * (v2 + 2.0 * (s2_2 + s3_2) + s4_2),
        v0 + h6 * (k1_3 + 2.0 * (k2_3 + k3_3) + k4_3),
        v1 + h6 * (k1_4 + 2.0 * (k2_4 + k3_4) + k4_4),
        v2 + h6 * (k1_5 + 2.0 * (k2_5 + k3_5) + k4_5),
        a00 + h6 * (k1_6 + 2.0 * (k2_6 + k3_6) + k4_6),
        a01 + h6 * (k1_7 + 2.0 * (k2_7 + k3_7) + k4_7),
        a02 + h6 * (k1_8 + 2.0 * (k2_8 + k3_8) + k4_8),
        a10 + h6 * (k1_9 + 2.0 * (k2_9 + k3_9) + k4_9),
        a11 + h6 * (k1_10 + 2.0 * (k2_10 + k3_10) + k4_10),
        a12 + h6 * (k1_11 + 2.0 * (k2_11 + k3_11) + k4_11),
        a20 + h6 * (k1_12 + 2.0 * (k2_12 + k3_12) + k4_12),
        a21 + h6 * (k1_13 + 2.0 * (k2_13 + k3_13) + k4_13),
        a22 + h6 * (k1_14 + 2.0 * (k2_14 + k3_14) + k4_14),
        o0 + h6 * (k1_15 + 2.0 * (k2_15 + k3_15) + k4_15),
        o1 + h6 * (k1_16 + 2.0 * (k2_16 + k3_16) + k4_16),
        o2 + h6 * (k1_17 + 2.0 * (k2_17 + k3_17) + k4_17),
    ]
    # fmt: on


def rk4_stepper(
    k: _K,
) -> Callable[[list[float], tuple[float, float, float, float], float], list[float]]:
    """``step(x, cmd, h)`` equal to ``_rk4_vec(x, cmd, h, k)`` bit for bit, for a loop.

    Without actuator lag the rotor wrench depends on the held controls only; the closed loop
    holds ``cmd`` (the same tuple object) for the 10 RK4 steps of a control tick, so the
    stepper computes the wrench once per new ``cmd`` object, and the plant constants once.
    (Ensembles step with the compiled kernel instead, :mod:`vislog.sim._rk4_compiled`.)
    """
    c = _rigid_consts(k)
    last: list[Any] = [None, None]

    def step(x: list[float], cmd: tuple[float, float, float, float], h: float) -> list[float]:
        if k.tau > 0.0 or len(x) != 18:
            return _rk4_vec(x, cmd, h, k)
        if cmd is not last[0]:
            last[0] = cmd  # held here, so its id cannot be reused while it is compared
            last[1] = _wrench(*_saturate4(cmd[0], cmd[1], cmd[2], cmd[3], k), k)
        return _rk4_rigid_c(x, last[1], h, c)

    return step


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False
_EYE3_15 = 1.5 * np.eye(3)
_EYE3_15.flags.writeable = False


def _reorthonormalize_vec(x: list[float]) -> None:
    """Replace the rotation block of the flat state by its closest rotation (in place).

    One Newton-Schulz step of the polar decomposition, ``R <- R (3 I - R^T R) / 2``, squares the
    drift from orthonormality (about 1e-15 per control tick here), so it lands on the closest
    rotation to machine precision at a fraction of an SVD's cost; a larger drift (never seen)
    falls back to the SVD projection.
    """
    R = np.array(x[6:15]).reshape(3, 3)
    E = R.T @ R
    drift = np.maximum.reduce(abs(E - _EYE3), axis=None)  # E.max() without its wrapper
    R = project_to_so3(R) if drift > 1e-6 else R @ (_EYE3_15 - 0.5 * E)
    x[6:15] = R.ravel().tolist()


def _check_lag_state(state: RigidBodyState, params: HelicopterParams) -> None:
    if params.lag_enabled and state.u_applied is None:
        raise ValueError(
            "actuator lag is on (params.actuator_tau_s > 0) but state.u_applied is None; "
            "give the applied controls (4,)"
        )
    if not params.lag_enabled and state.u_applied is not None:
        raise ValueError("state.u_applied is set but the actuator lag is off (actuator_tau_s = 0)")


def saturate(controls: Controls, params: HelicopterParams) -> Controls:
    """Clip ``controls`` to the input limits: ``0 ≤ T_M ≤ T_M_max``, ``T_T`` range, ``|a1s|, |b1s|``."""
    return Controls(*_saturate4(*controls.as_tuple(), _pack(params)))


def rotor_torques(T_M_N: float, T_T_N: float, params: HelicopterParams) -> tuple[float, float]:
    """Rotor reaction torques ``(Q_M, Q_T)``, N m: ``Q = C^Q |T|^1.5 + D^Q``."""
    Q_M = params.C_MQ * max(T_M_N, 0.0) ** 1.5 + params.D_MQ_Nm
    Q_T = params.C_TQ * abs(T_T_N) ** 1.5 + params.D_TQ_Nm
    return float(Q_M), float(Q_T)


def body_wrench(controls: Controls, params: HelicopterParams) -> tuple[FloatArray, FloatArray]:
    """Rotor force ``f_b`` (3,) N and torque ``τ_b`` (3,) N m in ``b`` for ``controls`` (unclipped).

    Implements the force and moment generation of eq. (11) and of ``docs/simulation.md`` §1.
    """
    fx, fy, fz, tx, ty, tz = _wrench(*controls.as_tuple(), _pack(params))
    return np.array([fx, fy, fz]), np.array([tx, ty, tz])


def derivative(
    state: RigidBodyState, controls: Controls, params: HelicopterParams
) -> StateDerivative:
    """Time derivative of the full model, eqs. (11)-(13).

    Parameters
    ----------
    state : RigidBodyState
        Current state (``u_applied`` required iff ``params.actuator_tau_s > 0``).
    controls : Controls
        Commanded inputs; clipped to the limits of ``params`` before they act (or before they
        drive the actuator lag).
    params : HelicopterParams
        Model parameters.

    Returns
    -------
    StateDerivative
        ``ṗ = v``, ``v̇ = R f_b / m + g e3``, ``Ṙ = R hat(ω)``, ``ω̇ = J⁻¹(τ − ω × Jω)`` and, with
        the lag on, ``u̇ = (sat(u_cmd) − u) / τ_act``.
    """
    _check_lag_state(state, params)
    d = _deriv_vec(state.to_vector(), controls.as_tuple(), _pack(params))
    return StateDerivative(
        p_dot=np.array(d[0:3]),
        v_dot=np.array(d[3:6]),
        R_dot=np.array(d[6:15]).reshape(3, 3),
        omega_dot=np.array(d[15:18]),
        u_dot=np.array(d[18:22]) if len(d) == 22 else None,
    )


def rk4_step(
    state: RigidBodyState,
    controls: Controls,
    dt_s: float,
    params: HelicopterParams,
    *,
    reorthonormalize: bool = True,
) -> RigidBodyState:
    """Advance ``state`` by ``dt_s`` seconds with classical RK4, controls held constant.

    The rotation is integrated as the 9 entries of ``R`` (``Ṙ = R hat(ω)``) and, when
    ``reorthonormalize`` is true (default), replaced by its closest rotation afterwards
    (:func:`vislog.geometry.so3.project_to_so3`).
    """
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
    _check_lag_state(state, params)
    x = _rk4_vec(state.to_vector(), controls.as_tuple(), float(dt_s), _pack(params))
    if reorthonormalize:
        _reorthonormalize_vec(x)
    return RigidBodyState.from_vector(x)


def hover_trim(
    params: HelicopterParams, yaw_rad: float = 0.0, *, tol: float = 1e-12, max_iter: int = 50
) -> tuple[FloatArray, Controls]:
    """Attitude and controls of unaccelerated hover (all forces and moments balance).

    Solves the six equations ``R(φ, θ, ψ) f_b + m g e3 = 0`` and ``τ_b = 0`` for the six unknowns
    ``(T_M, T_T, a1s, b1s, φ, θ)`` by Newton's method (numeric Jacobian), for the heading
    ``yaw_rad``. The force balance does not depend on ψ.

    Returns
    -------
    R_w_b : (3, 3) float64
        Trim attitude ``Rz(ψ) Ry(θ) Rx(φ)``.
    controls : Controls
        Trim inputs.
    """
    k = _pack(params)
    q0 = rotor_torques(params.weight_N, 0.0, params)[0]
    z = np.array([params.weight_N, q0 / params.l_T_m, 0.0, 0.0, 0.0, 0.0])

    def residual(zz: FloatArray) -> FloatArray:
        fx, fy, fz, tx, ty, tz = _wrench(zz[0], zz[1], zz[2], zz[3], k)
        R = matrix_from_euler_zyx(zz[4], zz[5], 0.0)
        f = R @ np.array([fx, fy, fz]) + np.array([0.0, 0.0, k.m * k.g])
        return np.array([*f, tx, ty, tz])

    for _ in range(max_iter):
        r = residual(z)
        if float(np.max(np.abs(r))) < tol:
            break
        jac = np.empty((6, 6))
        for i in range(6):
            step = 1e-7 * max(1.0, abs(z[i]))
            dz = np.zeros(6)
            dz[i] = step
            jac[:, i] = (residual(z + dz) - residual(z - dz)) / (2.0 * step)
        z = z - np.linalg.solve(jac, r)
    else:
        raise RuntimeError("hover_trim did not converge; check the parameters")
    R_w_b = np.asarray(matrix_from_euler_zyx(z[4], z[5], float(yaw_rad)))
    return R_w_b, Controls(float(z[0]), float(z[1]), float(z[2]), float(z[3]))


def hover_state(
    p_w_b: FloatArray, yaw_rad: float, params: HelicopterParams
) -> tuple[RigidBodyState, Controls]:
    """State at rest in hover trim at ``p_w_b`` (3,) m with heading ``yaw_rad``, and its controls.

    With the actuator lag on, ``u_applied`` is set to the trim controls.
    """
    R, u = hover_trim(params, yaw_rad)
    state = RigidBodyState(
        p_w_b=np.asarray(p_w_b, dtype=np.float64),
        v_w=np.zeros(3),
        R_w_b=R,
        omega_b=np.zeros(3),
        u_applied=u.as_array() if params.lag_enabled else None,
    )
    return state, u
