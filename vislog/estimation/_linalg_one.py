"""One-matrix paths of the closed-form 3×3 solvers of :mod:`vislog.estimation._linalg`.

The closed loop estimates one frame at a time (``F = 1``), where numpy's per-call cost on
one-element arrays dominates the closed-form solvers. These functions run the batched code line
by line on Python floats: every ``+ - * /`` and ``sqrt`` rounds as numpy's (IEEE 754, correctly
rounded), ``np.where`` becomes a conditional and ``np.maximum`` :func:`_max_nan`, while
``cos``/``arccos`` stay numpy's ufuncs (libm's may round differently from numpy's SIMD loops).
So one matrix gives the batched numbers bit for bit: a frame's batched estimate does not depend
on how many frames share its batch (``tests/estimation/test_linalg.py``). The one-frame path
(:mod:`vislog.estimation.frame`) uses the float versions of :mod:`vislog.estimation._floats`,
which agree to rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _max_nan(a: float, b: float) -> float:
    """``np.maximum`` of two floats (NaN propagates)."""
    return a if (a >= b or a != a) else b


def sym3_eigh_one(S: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`~vislog.estimation._linalg.sym3_eigh` of one ``(1, 3, 3)`` matrix, same numbers.

    Raises ``ZeroDivisionError`` where the batched code divides by zero (overflowed entries);
    the caller then takes the batched path.
    """
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = S[0].tolist()
    q = (a00 + a11 + a22) * (1.0 / 3.0)
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    p = float(np.sqrt(p2 * (1.0 / 6.0)))
    flat = p == 0.0
    ip = 1.0 / (1.0 if flat else p)
    b00 *= ip
    b11 *= ip
    b22 *= ip
    c01, c02, c12 = a01 * ip, a02 * ip, a12 * ip
    det = (
        b00 * (b11 * b22 - c12 * c12)
        - c01 * (c01 * b22 - c12 * c02)
        + c02 * (c01 * c12 - b11 * c02)
    )
    top = det >= 0.0
    sg = 1.0 if top else -1.0
    b00 *= sg
    b11 *= sg
    b22 *= sg
    c01 *= sg
    c02 *= sg
    c12 *= sg
    hd = abs(0.5 * det)
    hd = hd if (hd <= 1.0 or hd != hd) else 1.0  # np.minimum(., 1.0)
    beta = 2.0 * float(np.cos(float(np.arccos(hd)) * (1.0 / 3.0)))
    r00, r11, r22 = b00 - beta, b11 - beta, b22 - beta
    x0, y0, z0 = c01 * c12 - c02 * r11, c02 * c01 - r00 * c12, r00 * r11 - c01 * c01
    x1, y1, z1 = c01 * r22 - c02 * c12, c02 * c02 - r00 * r22, r00 * c12 - c01 * c02
    x2, y2, z2 = r11 * r22 - c12 * c12, c12 * c02 - c01 * r22, c01 * c12 - r11 * c02
    n0 = x0 * x0 + y0 * y0 + z0 * z0
    n1 = x1 * x1 + y1 * y1 + z1 * z1
    n2 = x2 * x2 + y2 * y2 + z2 * z2
    wx, wy, wz = (x1, y1, z1) if n1 > n0 else (x0, y0, z0)
    nw = _max_nan(n0, n1)
    if n2 > nw:
        wx, wy, wz = x2, y2, z2
    nw = _max_nan(nw, n2)
    ok = nw > 0.0
    inv = 1.0 / float(np.sqrt(nw if ok else 1.0))
    wx = wx * inv if ok else 1.0
    wy *= inv
    wz *= inv
    if abs(wx) > abs(wy):
        ux, uy, uz = -wz, 0.0, wx
    else:
        ux, uy, uz = 0.0, wz, -wy
    iu = 1.0 / float(np.sqrt(ux * ux + uy * uy + uz * uz))
    ux *= iu
    uy *= iu
    uz *= iu
    vx, vy, vz = wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux
    bu0 = b00 * ux + c01 * uy + c02 * uz
    bu1 = c01 * ux + b11 * uy + c12 * uz
    bu2 = c02 * ux + c12 * uy + b22 * uz
    m00 = ux * bu0 + uy * bu1 + uz * bu2
    m01 = vx * bu0 + vy * bu1 + vz * bu2
    m11 = (
        vx * (b00 * vx + c01 * vy + c02 * vz)
        + vy * (c01 * vx + b11 * vy + c12 * vz)
        + vz * (c02 * vx + c12 * vy + b22 * vz)
    )
    d = 0.5 * (m00 - m11)
    r = float(np.sqrt(d * d + m01 * m01))
    half = 0.5 * (m00 + m11)
    ad = abs(d)
    nn = float(np.sqrt(2.0 * r * (r + ad)))
    rep = not nn > 0.0
    inn = 1.0 / (1.0 if rep else nn)
    if rep:
        c, s = 1.0, 0.0
    elif d >= 0.0:
        c, s = (r + ad) * inn, m01 * inn
    else:
        c, s = m01 * inn, (r + ad) * inn
    e_hi = (c * ux + s * vx, c * uy + s * vy, c * uz + s * vz)
    e_lo = (c * vx - s * ux, c * vy - s * uy, c * vz - s * uz)
    w = (wx, wy, wz)
    ps = p * sg
    if flat:
        return np.full((1, 3), q), np.eye(3)[None].copy()
    evals = np.array(
        [
            [
                q + ps * (half - r if top else beta),
                q + ps * (half + r),
                q + ps * (beta if top else half - r),
            ]
        ]
    )
    lo, hi = (e_lo, w) if top else (w, e_lo)
    V = np.array([[[lo[i], e_hi[i], hi[i]] for i in range(3)]])
    return evals, V


def sym3_eigvals_one(S: FloatArray) -> FloatArray:
    """:func:`~vislog.estimation._linalg.sym3_eigvals` of one ``(1, 3, 3)`` matrix, same numbers.

    As :func:`sym3_eigh_one`: the batched arithmetic in the same order (``x**2`` as ``x*x``,
    numpy's ``square``; ``trace`` summed left to right), ``cos``/``arccos`` numpy's ufuncs.
    """
    (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = S[0].tolist()
    q = (s00 + s11 + s22) / 3.0
    p1 = s01 * s01 + s02 * s02 + s12 * s12
    d0, d1, d2 = s00 - q, s11 - q, s22 - q
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    p = float(np.sqrt(p2 / 6.0))
    ps = p if p > 0 else 1.0
    b00, b01, b02 = (s00 - q) / ps, (s01 - q * 0.0) / ps, (s02 - q * 0.0) / ps
    b10, b11, b12 = (s10 - q * 0.0) / ps, (s11 - q) / ps, (s12 - q * 0.0) / ps
    b20, b21, b22 = (s20 - q * 0.0) / ps, (s21 - q * 0.0) / ps, (s22 - q) / ps
    r = (
        b00 * (b11 * b22 - b12 * b21)
        - b01 * (b10 * b22 - b12 * b20)
        + b02 * (b10 * b21 - b11 * b20)
    ) / 2.0
    r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)  # np.clip (NaN stays NaN)
    phi = float(np.arccos(r)) / 3.0
    e1 = q + 2.0 * p * float(np.cos(phi))
    e3 = q + 2.0 * p * float(np.cos(phi + 2.0 * np.pi / 3.0))
    e2 = 3.0 * q - e1 - e3
    return np.array([[e3, e2, e1]])


def sym3_null_vector_one(S: FloatArray, shift: FloatArray | None) -> FloatArray:
    """:func:`~vislog.estimation._linalg.sym3_null_vector` of one ``(1, 3, 3)`` matrix, same numbers."""
    (s00, s01, s02), (_, s11, s12), (_, _, s22) = S[0].tolist()
    if shift is not None:
        sh = float(np.asarray(shift).reshape(-1)[0])
        s00, s11, s22 = s00 - sh, s11 - sh, s22 - sh
    a00, a01, a02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    a11, a12, a22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    n0 = a00 * a00 + a01 * a01 + a02 * a02
    n1 = a01 * a01 + a11 * a11 + a12 * a12
    n2 = a02 * a02 + a12 * a12 + a22 * a22
    v0, v1, v2 = (a01, a11, a12) if n1 > n0 else (a00, a01, a02)
    nv = _max_nan(n0, n1)
    if n2 > nv:
        v0, v1, v2 = a02, a12, a22
    nv = _max_nan(nv, n2)
    sq = float(np.sqrt(nv))
    inv = 1.0 / _max_nan(sq, 1e-300)
    v0, v1, v2 = v0 * inv, v1 * inv, v2 * inv
    out = np.array(
        [
            [
                a00 * v0 + a01 * v1 + a02 * v2,
                a01 * v0 + a11 * v1 + a12 * v2,
                a02 * v0 + a12 * v1 + a22 * v2,
            ]
        ]
    )
    return out / np.maximum(np.sqrt(np.einsum("...i,...i->...", out, out)), 1e-300)[:, None]
