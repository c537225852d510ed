"""3×3 linear algebra on Python floats for the one-frame path (:mod:`vislog.estimation.frame`).

On one frame the 3×3 and 3-vector algebra of the estimators costs more in numpy's per-call
overhead (about 1-2 µs a call) than in arithmetic; written on Python floats it costs a fraction
of that. Matrices are lists of three rows (``M[i][j]``), vectors lists of three floats. The
solvers are the closed forms of :mod:`vislog.estimation._linalg` (same algorithms, same branch
choices, so the same eigenvector signs), with ``math``'s ``sqrt``/``cos``/``acos``: they agree
with the batched solvers to rounding, not bit for bit.

Non-finite input can raise ``ValueError`` (``math.sqrt`` of a negative NaN-free value, ``acos``
out of range) or ``ZeroDivisionError`` where numpy would return inf/NaN; the callers catch
:data:`FLOAT_ERRORS` and take their numpy path, which handles those frames.
"""

from __future__ import annotations

import math

Mat = list[list[float]]
Vec = list[float]

#: What the float code may raise where numpy returns inf/NaN instead.
FLOAT_ERRORS = (ValueError, ZeroDivisionError, OverflowError)

_TINY = 2.2250738585072014e-308  # np.finfo(float).tiny
_TWO_PI_3 = 2.0 * math.pi / 3.0


def m3(flat: Vec) -> Mat:
    """Rows of a 3×3 matrix from its 9 entries in row-major order."""
    return [flat[0:3], flat[3:6], flat[6:9]]


def mm(A: Mat, B: Mat) -> Mat:
    """``A @ B`` (each entry ``a_i0 b_0j + a_i1 b_1j + a_i2 b_2j``, left to right)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return [
        [
            a00 * b00 + a01 * b10 + a02 * b20,
            a00 * b01 + a01 * b11 + a02 * b21,
            a00 * b02 + a01 * b12 + a02 * b22,
        ],
        [
            a10 * b00 + a11 * b10 + a12 * b20,
            a10 * b01 + a11 * b11 + a12 * b21,
            a10 * b02 + a11 * b12 + a12 * b22,
        ],
        [
            a20 * b00 + a21 * b10 + a22 * b20,
            a20 * b01 + a21 * b11 + a22 * b21,
            a20 * b02 + a21 * b12 + a22 * b22,
        ],
    ]


def mm9(A: Mat, B: Mat) -> tuple[float, ...]:
    """``A @ B`` as its 9 entries in row-major order (:func:`mm`'s sums, one flat tuple)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return (
        a00 * b00 + a01 * b10 + a02 * b20,
        a00 * b01 + a01 * b11 + a02 * b21,
        a00 * b02 + a01 * b12 + a02 * b22,
        a10 * b00 + a11 * b10 + a12 * b20,
        a10 * b01 + a11 * b11 + a12 * b21,
        a10 * b02 + a11 * b12 + a12 * b22,
        a20 * b00 + a21 * b10 + a22 * b20,
        a20 * b01 + a21 * b11 + a22 * b21,
        a20 * b02 + a21 * b12 + a22 * b22,
    )


def mtm(A: Mat, B: Mat) -> Mat:
    """``A.T @ B``."""
    return mm(transpose(A), B)


def transpose(A: Mat) -> Mat:
    """``A.T``."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    return [[a00, a10, a20], [a01, a11, a21], [a02, a12, a22]]


def mv(A: Mat, v: Vec) -> Vec:
    """``A @ v``."""
    x, y, z = v
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    return [a00 * x + a01 * y + a02 * z, a10 * x + a11 * y + a12 * z, a20 * x + a21 * y + a22 * z]


def mtv(A: Mat, v: Vec) -> Vec:
    """``A.T @ v``."""
    x, y, z = v
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    return [a00 * x + a10 * y + a20 * z, a01 * x + a11 * y + a21 * z, a02 * x + a12 * y + a22 * z]


def sub(A: Mat, B: Mat) -> Mat:
    """``A - B``."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return [
        [a00 - b00, a01 - b01, a02 - b02],
        [a10 - b10, a11 - b11, a12 - b12],
        [a20 - b20, a21 - b21, a22 - b22],
    ]


def scale(A: Mat, s: float) -> Mat:
    """``A * s``."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    return [[a00 * s, a01 * s, a02 * s], [a10 * s, a11 * s, a12 * s], [a20 * s, a21 * s, a22 * s]]


def div(A: Mat, s: float) -> Mat:
    """``A / s``."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    return [[a00 / s, a01 / s, a02 / s], [a10 / s, a11 / s, a12 / s], [a20 / s, a21 / s, a22 / s]]


def trace(A: Mat) -> float:
    """Trace, summed left to right."""
    return A[0][0] + A[1][1] + A[2][2]


def dot(a: Vec, b: Vec) -> float:
    """``a · b``."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    """``a × b``."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def finite(A: Mat) -> bool:
    """Every entry finite."""
    (a, b, c), (d, e, f), (g, h, i) = A
    isf = math.isfinite
    return (
        isf(a) and isf(b) and isf(c) and isf(d) and isf(e) and isf(f) and isf(g) and isf(h)
        and isf(i)
    )  # fmt: skip


def inv3(M: Mat) -> Mat:
    """Inverse by the adjugate (:func:`vislog.estimation._one_pose.inv3`; a zero determinant
    divides by ``tiny``)."""
    (a, b, c), (d, e, f), (g, h, i) = M
    adj = [
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ]
    det = a * adj[0][0] + b * adj[1][0] + c * adj[2][0]
    s = det if det != 0 else _TINY
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = adj
    return [[c00 / s, c01 / s, c02 / s], [c10 / s, c11 / s, c12 / s], [c20 / s, c21 / s, c22 / s]]


def sym3_eigvals(S: Mat) -> Vec:
    """Eigenvalues of a symmetric matrix, ascending (:func:`~vislog.estimation._linalg.
    sym3_eigvals`, Smith 1961)."""
    (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = S
    q = (s00 + s11 + s22) / 3.0
    d0, d1, d2 = s00 - q, s11 - q, s22 - q
    p = math.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (s01 * s01 + s02 * s02 + s12 * s12)) / 6.0)
    ps = p if p > 0 else 1.0
    b00, b01, b02 = d0 / ps, s01 / ps, s02 / ps
    b10, b11, b12 = s10 / ps, d1 / ps, s12 / ps
    b20, b21, b22 = s20 / ps, s21 / ps, d2 / ps
    r = (
        b00 * (b11 * b22 - b12 * b21)
        - b01 * (b10 * b22 - b12 * b20)
        + b02 * (b10 * b21 - b11 * b20)
    ) / 2.0
    r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
    phi = math.acos(r) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + _TWO_PI_3)
    return [e3, 3.0 * q - e1 - e3, e1]


def sym3_null_vector(S: Mat, shift: float = 0.0) -> Vec:
    """Unit null vector of ``S - shift I`` (rank 2, symmetric): :func:`~vislog.estimation.
    _linalg.sym3_null_vector` (largest adjugate column, one power step)."""
    (s00, s01, s02), (_, s11, s12), (_, _, s22) = S
    s00, s11, s22 = s00 - shift, s11 - shift, s22 - shift
    a00, a01, a02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    a11, a12, a22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    n0 = a00 * a00 + a01 * a01 + a02 * a02
    n1 = a01 * a01 + a11 * a11 + a12 * a12
    n2 = a02 * a02 + a12 * a12 + a22 * a22
    v0, v1, v2, nv = (a01, a11, a12, n1) if n1 > n0 else (a00, a01, a02, n0)
    if n2 > nv:
        v0, v1, v2, nv = a02, a12, a22, n2
    inv = 1.0 / max(math.sqrt(nv), 1e-300)
    v0, v1, v2 = v0 * inv, v1 * inv, v2 * inv
    o0 = a00 * v0 + a01 * v1 + a02 * v2
    o1 = a01 * v0 + a11 * v1 + a12 * v2
    o2 = a02 * v0 + a12 * v1 + a22 * v2
    no = max(math.sqrt(o0 * o0 + o1 * o1 + o2 * o2), 1e-300)
    return [o0 / no, o1 / no, o2 / no]


def sym3_eigh(S: Mat) -> tuple[Vec, Mat]:
    """Eigenvalues (ascending) and unit eigenvectors (the columns of ``V``) of a symmetric
    matrix: :func:`~vislog.estimation._linalg.sym3_eigh` (Eberly's scheme, the same branches,
    so the same signs); only the upper triangle is read."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = S
    q = (a00 + a11 + a22) * (1.0 / 3.0)
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    p = math.sqrt(p2 * (1.0 / 6.0))
    if p == 0.0:
        return [q, q, q], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    ip = 1.0 / p
    b00, b11, b22 = b00 * ip, b11 * ip, b22 * ip
    c01, c02, c12 = a01 * ip, a02 * ip, a12 * ip
    det = (
        b00 * (b11 * b22 - c12 * c12)
        - c01 * (c01 * b22 - c12 * c02)
        + c02 * (c01 * c12 - b11 * c02)
    )
    top = det >= 0.0
    if not top:
        b00, b11, b22, c01, c02, c12 = -b00, -b11, -b22, -c01, -c02, -c12
    hd = min(abs(0.5 * det), 1.0)
    beta = 2.0 * math.cos(math.acos(hd) * (1.0 / 3.0))
    r00, r11, r22 = b00 - beta, b11 - beta, b22 - beta
    x0, y0, z0 = c01 * c12 - c02 * r11, c02 * c01 - r00 * c12, r00 * r11 - c01 * c01
    x1, y1, z1 = c01 * r22 - c02 * c12, c02 * c02 - r00 * r22, r00 * c12 - c01 * c02
    x2, y2, z2 = r11 * r22 - c12 * c12, c12 * c02 - c01 * r22, c01 * c12 - r11 * c02
    n0 = x0 * x0 + y0 * y0 + z0 * z0
    n1 = x1 * x1 + y1 * y1 + z1 * z1
    n2 = x2 * x2 + y2 * y2 + z2 * z2
    wx, wy, wz, nw = (x1, y1, z1, n1) if n1 > n0 else (x0, y0, z0, n0)
    if n2 > nw:
        wx, wy, wz, nw = x2, y2, z2, n2
    if nw > 0.0:
        inv = 1.0 / math.sqrt(nw)
        wx, wy, wz = wx * inv, wy * inv, wz * inv
    else:
        wx, wy, wz = 1.0, wy, wz
    if abs(wx) > abs(wy):
        ux, uy, uz = -wz, 0.0, wx
    else:
        ux, uy, uz = 0.0, wz, -wy
    iu = 1.0 / math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux * iu, uy * iu, uz * iu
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
    r = math.sqrt(d * d + m01 * m01)
    half = 0.5 * (m00 + m11)
    ad = abs(d)
    nn = math.sqrt(2.0 * r * (r + ad))
    inn = 1.0 / nn if nn > 0.0 else 1.0
    if not nn > 0.0:
        c, s = 1.0, 0.0
    elif d >= 0.0:
        c, s = (r + ad) * inn, m01 * inn
    else:
        c, s = m01 * inn, (r + ad) * inn
    e_hi = (c * ux + s * vx, c * uy + s * vy, c * uz + s * vz)
    e_lo = (c * vx - s * ux, c * vy - s * uy, c * vz - s * uz)
    w = (wx, wy, wz)
    ps = p if top else -p
    evals = [
        q + ps * (half - r if top else beta),
        q + ps * (half + r),
        q + ps * (beta if top else half - r),
    ]
    lo, hi = (e_lo, w) if top else (w, e_lo)
    return evals, [[lo[i], e_hi[i], hi[i]] for i in range(3)]
