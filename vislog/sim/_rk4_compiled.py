"""The fused rigid-body RK4 step compiled with numba: the lockstep ensemble's physics kernel.

:func:`rk4_rigid` is :func:`vislog.sim.dynamics._rk4_rigid_c` (and so ``_rk4_vec`` without
actuator lag) on float64 arrays: the same sums and products in the same order, as IEEE double
operations. numba compiles without ``fastmath``, so LLVM neither reassociates nor contracts a
product and a sum into an FMA, and every step equals the Python step bit for bit
(``tests/sim/test_sim_dynamics.py`` and, for bursts of steps to the contact,
``tests/sim/test_sim_closed_loop.py`` compare them on random states and step sizes; the lockstep
ensemble, which uses this kernel, is compared with single runs, which do not, in
``tests/sim/test_ensemble.py``). The rotor wrench (``sin``/``cos``) stays in Python
(:func:`vislog.sim.dynamics._wrench`), so no transcendental function moves from libm to
compiled code. :func:`free_steps` runs the steps between two events of the closed loop with
its gear-contact check (:func:`gear_height`) in one call, from a control tick on with the
loop's divergence test of the tick's step (:func:`_beyond`).

A step costs about 1.8 us from Python (list in, list out) against about 5.5 us for the Python
step, less inside a burst; importing numba and loading the cached machine code costs about
0.5-0.7 s CPU per process (the first call of a fresh installation compiles, a few seconds, and
caches the code in ``__pycache__`` beside this file or numba's user-wide cache), so single runs
keep the Python step and only ensembles (many flights per process) use this one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog._jit import njit

FloatArray = NDArray[np.float64]

__all__ = ["free_steps", "gear_height", "rk4_rigid"]


@njit(nogil=True)
def _slope(s, w, c, out):  # type: ignore[no-untyped-def]
    """One stage slope of :func:`vislog.sim.dynamics._rk4_rigid_c`, at ``s = (v, R, ω)`` (15),
    into ``out`` (18: ``ṗ = v``, ``v̇``, ``Ṙ``, ``ω̇``); ``w`` the wrench (6), ``c`` the plant
    constants (10)."""
    vx, vy, vz = s[0], s[1], s[2]
    r00, r01, r02 = s[3], s[4], s[5]
    r10, r11, r12 = s[6], s[7], s[8]
    r20, r21, r22 = s[9], s[10], s[11]
    wx, wy, wz = s[12], s[13], s[14]
    fx, fy, fz, tx, ty, tz = w[0], w[1], w[2], w[3], w[4], w[5]
    im, g, Ixx, Iyy, Izz, Ixz = c[0], c[1], c[2], c[3], c[4], c[5]
    iJxx, iJyy, iJzz, iJxz = c[6], c[7], c[8], c[9]
    Jx = Ixx * wx - Ixz * wz
    Jy = Iyy * wy
    Jz = Izz * wz - Ixz * wx
    mx = tx - (wy * Jz - wz * Jy)
    my = ty - (wz * Jx - wx * Jz)
    mz = tz - (wx * Jy - wy * Jx)
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = (r00 * fx + r01 * fy + r02 * fz) * im
    out[4] = (r10 * fx + r11 * fy + r12 * fz) * im
    out[5] = (r20 * fx + r21 * fy + r22 * fz) * im + g
    out[6] = r01 * wz - r02 * wy
    out[7] = r02 * wx - r00 * wz
    out[8] = r00 * wy - r01 * wx
    out[9] = r11 * wz - r12 * wy
    out[10] = r12 * wx - r10 * wz
    out[11] = r10 * wy - r11 * wx
    out[12] = r21 * wz - r22 * wy
    out[13] = r22 * wx - r20 * wz
    out[14] = r20 * wy - r21 * wx
    out[15] = iJxx * mx + iJxz * mz
    out[16] = iJyy * my
    out[17] = iJxz * mx + iJzz * mz


@njit(nogil=True)
def rk4_rigid(x, w, h, c):  # type: ignore[no-untyped-def]
    """One RK4 step of the 18-entry state ``x`` (p, v, R row-major, ω; float64 array).

    ``w`` (6,) is the rotor wrench of the held controls, ``h`` the step (s), ``c`` (10,) the
    constants of :func:`vislog.sim.dynamics._rigid_consts`. Returns the new state (18,),
    bit-identical to :func:`vislog.sim.dynamics._rk4_rigid_c`.
    """
    h2 = 0.5 * h
    k1 = np.empty(18)
    k2 = np.empty(18)
    k3 = np.empty(18)
    k4 = np.empty(18)
    s = np.empty(15)
    for i in range(15):
        s[i] = x[3 + i]
    _slope(s, w, c, k1)
    for i in range(15):
        s[i] = x[3 + i] + h2 * k1[3 + i]
    _slope(s, w, c, k2)
    for i in range(15):
        s[i] = x[3 + i] + h2 * k2[3 + i]
    _slope(s, w, c, k3)
    for i in range(15):
        s[i] = x[3 + i] + h * k3[3 + i]
    _slope(s, w, c, k4)
    h6 = h / 6.0
    out = np.empty(18)
    for i in range(18):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return out


@njit(nogil=True)
def gear_height(x, gear):  # type: ignore[no-untyped-def]
    """:func:`vislog.sim.closed_loop._gear_height_static` of the state ``x`` (18,) and the gear
    points ``gear`` (G, 3): the largest ``z`` (down) of the points in ``w``, the same sums."""
    pz, r20, r21, r22 = x[2], x[12], x[13], x[14]
    best = -np.inf
    for j in range(gear.shape[0]):
        z = pz + r20 * gear[j, 0] + r21 * gear[j, 1] + r22 * gear[j, 2]
        if j == 0 or z > best:
            best = z
    return best


@njit(nogil=True)
def _beyond(x, limit):  # type: ignore[no-untyped-def]
    """Whether an entry of ``x[:18]`` is not ``abs(v) < limit`` (beyond it, or NaN): the closed
    loop's divergence test (``vislog.sim.closed_loop._diverged``)."""
    for i in range(18):  # noqa: SIM110 (a loop numba compiles; no generator)
        if not abs(x[i]) < limit:
            return True
    return False


@njit(nogil=True)
def free_steps(x, w, h, c, gear, n_steps, first_limit):  # type: ignore[no-untyped-def]
    """Up to ``n_steps`` (>= 1) steps of :func:`rk4_rigid` over the level pad, stopping at the
    first whose gear height (:func:`gear_height`) is ``>= 0`` and, where ``first_limit > 0``,
    after the first step if its state has an entry beyond ``first_limit`` (:func:`_beyond`).

    Returns ``(x_prev, x_new, i, height)``: the last step taken (0-based ``i``) went from
    ``x_prev`` to ``x_new``, whose gear height is ``height``.
    """
    x_prev = x
    x_new = rk4_rigid(x_prev, w, h, c)
    height = gear_height(x_new, gear)
    if first_limit > 0.0 and _beyond(x_new, first_limit):
        return x_prev, x_new, 0, height
    i = 0
    while height < 0.0 and i + 1 < n_steps:
        x_prev = x_new
        x_new = rk4_rigid(x_prev, w, h, c)
        height = gear_height(x_new, gear)
        i += 1
    return x_prev, x_new, i, height
