"""The differential estimators for one frame: the paper's planar one (§3.2) and the pose-aided one.

The batched steps of :mod:`vislog.estimation.differential` (eq. (7) by block elimination,
Theorem 1's ``γ2`` fix, the corrected eq. (10), the disambiguation by the pose's normal) and of
:mod:`vislog.estimation.pose_aided` (eq. (6) linear in ``(v, ω)`` at the pose's plane, with its
covariance), on one frame's points: ``x, xdot`` ``(n, 2)`` normalized points and velocities
(1/s), finite, the ones used. Velocities in the camera frame, paper convention
``Ẋ = -(ω̂ X + v)``: ``ω`` rad/s, ``v`` m/s, ``v/d`` 1/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.estimation import _floats as fl
from vislog.estimation._linalg import COLLINEAR_TOL, RANK_TOL, SCHUR_MIN_EIG, sym3_eigh
from vislog.estimation._one_pose import (
    Current,
    cross,
    finite,
    inv3,
    moments,
    monomials,
    safe_inv,
    trace,
)
from vislog.estimation.differential import NO_TRANSLATION_TOL, _solve_full
from vislog.estimation.pose_aided import COND_TOL, _pose_share
from vislog.estimation.status import Status

FloatArray = NDArray[np.float64]

_TINY = float(np.finfo(float).tiny)
_EYE3 = np.eye(3)
_NAN3 = np.full(3, np.nan)


@dataclass(slots=True)
class OneVelocity:
    """One frame's velocity: status, ``ω`` and ``v`` (camera frame), ``cond`` (the
    ``velocity_cond`` column), the planar choice and scores, ``cov`` ``(6, 6)`` of ``[v, ω]``."""

    status: int
    omega: FloatArray
    v: FloatArray
    cond: float
    choice: int = 0
    score: float = math.nan
    runner_up: float = math.nan
    cov: FloatArray | None = None


def _vee(B: FloatArray) -> FloatArray:
    return 0.5 * np.array([B[2, 1] - B[1, 2], B[0, 2] - B[2, 0], B[1, 0] - B[0, 1]])


def planar(
    cur: Current, xdot: FloatArray, n_prior: FloatArray, d: float
) -> tuple[OneVelocity, FloatArray, FloatArray]:
    """The paper's planar estimate (:func:`estimate_velocity_planar`) scaled by ``d`` (m).

    ``cur`` holds the points (at least 4); ``n_prior`` ``(3,)`` the pose's normal in ``c``
    (non-finite: ``NO_POSE``). Returns the estimate (``v = d (v/d)``), ``v/d`` and the chosen
    candidate's normal (NaN when ``v ≈ 0``). The frame's sums in one product, the 3×3 algebra
    on floats (:mod:`vislog.estimation._floats`); sums that overflow take the numpy steps.
    """
    try:
        return _planar_floats(cur, xdot, n_prior, d)
    except fl.FLOAT_ERRORS:
        return _planar_arrays(cur, xdot, n_prior, d)


def _schur_entries(
    Qr: fl.Mat, Qa: fl.Mat, Qb: fl.Mat, Ga: fl.Mat, Gb: fl.Mat
) -> tuple[float, float, float]:
    """The entries (0, 0), (0, 1), (1, 1) of the Schur complement ``S = (Qr - Qa Ga) - Qb Gb``,
    the only ones :func:`planar` reads: each as ``fl.sub(fl.sub(Qr, fl.mm(Qa, Ga)),
    fl.mm(Qb, Gb))`` computes it."""
    (a00, a01, a02), (a10, a11, a12), _ = Qa
    (b00, b01, b02), (b10, b11, b12), _ = Qb
    (g00, g01, _), (g10, g11, _), (g20, g21, _) = Ga
    (h00, h01, _), (h10, h11, _), (h20, h21, _) = Gb
    s11 = (Qr[0][0] - (a00 * g00 + a01 * g10 + a02 * g20)) - (b00 * h00 + b01 * h10 + b02 * h20)
    s12 = (Qr[0][1] - (a00 * g01 + a01 * g11 + a02 * g21)) - (b00 * h01 + b01 * h11 + b02 * h21)
    s22 = (Qr[1][1] - (a10 * g01 + a11 * g11 + a12 * g21)) - (b10 * h01 + b11 * h11 + b12 * h21)
    return s11, s12, s22


def _planar_floats(
    cur: Current, xdot: FloatArray, n_prior: FloatArray, d: float
) -> tuple[OneVelocity, FloatArray, FloatArray]:
    k = cur.k
    a, b = cur.u, cur.v
    # The weights of eq. (7)'s moments (a, b, a² + b², ad, bd, a ad + b bd) in the rows of
    # cur.W (a, b already there), both rows of a pair at once; -ad and -bd are negated after
    # the sums (exact).
    W = cur.W
    sq = W[:2] * W[:2]
    np.add(sq[0], sq[1], out=W[2])
    np.multiply(xdot.T, k, out=W[3:5])
    pr = W[:2] * W[3:5]
    np.add(pr[0], pr[1], out=W[5])
    ad, bd = W[3], W[4]
    s0, s1, s2, s3, s4, s5 = (W @ cur.P9).tolist()
    Q1, Qa, Qb, Qr = cur.Q1, fl.m3(s0), fl.m3(s1), fl.m3(s2)
    G = [[-s3[6], -s3[7], -s3[8]], [-s4[6], -s4[7], -s4[8]], s5[6:9]]
    tr = 2.0 * fl.trace(Q1) + fl.trace(Qr)
    sc = tr if tr > 0 else 1.0
    Q1, Qa, Qb, Qr, G = (
        fl.div(Q1, sc),
        fl.div(Qa, sc),
        fl.div(Qb, sc),
        fl.div(Qr, sc),
        fl.div(G, sc),
    )
    Q1i = fl.inv3(Q1)
    Ga = fl.mm(Q1i, Qa)
    Gb = fl.mm(Q1i, Qb)
    s11, s12, s22 = _schur_entries(Qr, Qa, Qb, Ga, Gb)
    y1 = fl.mv(Q1i, G[0])
    y2 = fl.mv(Q1i, G[1])
    qa1, qb2 = fl.mv(Qa, y1), fl.mv(Qb, y2)
    r3 = [G[2][0] + qa1[0] + qb2[0], G[2][1] + qa1[1] + qb2[1], G[2][2] + qa1[2] + qb2[2]]
    det2 = s11 * s22 - s12 * s12
    half = 0.5 * (s11 + s22)
    sme = half - math.sqrt(max(half * half - det2, 0.0))
    safe = det2 if abs(det2) > 0 else _TINY
    b3 = [(s22 * r3[0] - s12 * r3[1]) / safe, (s11 * r3[1] - s12 * r3[0]) / safe, 0.0]
    if sme < SCHUR_MIN_EIG:
        Bn = _solve_full(a[None], b[None], ad[None], bd[None], np.ones((1, a.shape[0])))[0]
        Bn = Bn.tolist()
    else:
        ga, gb = fl.mv(Ga, b3), fl.mv(Gb, b3)
        Bn = [
            [y1[0] + ga[0], y1[1] + ga[1], y1[2] + ga[2]],
            [y2[0] + gb[0], y2[1] + gb[1], y2[2] + gb[2]],
            b3,
        ]
    if cur.spread < COLLINEAR_TOL:
        sme = 0.0
    if sme < RANK_TOL:
        return OneVelocity(Status.DEGENERATE, _NAN3, _NAN3, sme), _NAN3, _NAN3
    cu, cv = cur.cu, cur.cv
    Ti = [[1.0 / k, 0.0, cu], [0.0, 1.0 / k, cv], [0.0, 0.0, 1.0]]
    T = [[k, 0.0, -k * cu], [0.0, k, -k * cv], [0.0, 0.0, 1.0]]
    BL = fl.mm(fl.mm(Ti, Bn), T)
    t3 = fl.trace(BL) / 3.0
    # BL - t3 I (x - 0.0 is x, bit for bit), then BL + BL^T and B = BL - (γ2/2) I.
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = BL
    m00, m11, m22 = m00 - t3, m11 - t3, m22 - t3
    BL = [[m00, m01, m02], [m10, m11, m12], [m20, m21, m22]]
    if not fl.finite(BL):
        BL = [[e if math.isfinite(e) else 0.0 for e in r] for r in BL]
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = BL
    gam, U = fl.sym3_eigh(
        [
            [m00 + m00, m01 + m10, m02 + m20],
            [m10 + m01, m11 + m11, m12 + m21],
            [m20 + m02, m21 + m12, m22 + m22],
        ]
    )
    g0, g1, g2 = gam
    l1, l3 = g2 - g1, g0 - g1
    u1, u3 = [U[0][2], U[1][2], U[2][2]], [U[0][0], U[1][0], U[2][0]]
    omega_B = [0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)]
    if (l1 - l3) < NO_TRANSLATION_TOL:
        v_zero = np.zeros(3) * d
        return (
            OneVelocity(Status.NO_TRANSLATION, np.array(omega_B), v_zero, sme),
            np.zeros(3),
            _NAN3,
        )
    sa = math.sqrt(max(l1 / 2.0, 0.0))
    sb = math.sqrt(max(-l3 / 2.0, 0.0))
    vt = [sa * u1[0] + sb * u3[0], sa * u1[1] + sb * u3[1], sa * u1[2] + sb * u3[2]]
    nt = [sa * u1[0] - sb * u3[0], sa * u1[1] - sb * u3[1], sa * u1[2] - sb * u3[2]]
    w0, w1, w2 = omega_B
    omegas, vds, ns = [], [], []
    for vv, nn in ((vt, nt), (nt, vt)):
        v0, v1, v2 = vv
        e0, e1, e2 = nn
        norm_n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        sn = norm_n if norm_n > 0 else 1.0
        f0, f1, f2 = e0 / sn, e1 / sn, e2 / sn
        side = -1.0 if f0 * cu + f1 * cv + f2 < 0 else 1.0
        # omega_B + (v × n) / 2
        omegas.append(
            [
                w0 + 0.5 * (v1 * e2 - v2 * e1),
                w1 + 0.5 * (v2 * e0 - v0 * e2),
                w2 + 0.5 * (v0 * e1 - v1 * e0),
            ]
        )
        ns.append([f0 * side, f1 * side, f2 * side])
        vds.append([v0 * sn * side, v1 * sn * side, v2 * sn * side])
    p0, p1, p2 = n_prior.tolist()
    if not (math.isfinite(p0) and math.isfinite(p1) and math.isfinite(p2)):
        return OneVelocity(Status.NO_POSE, _NAN3, _NAN3, sme), _NAN3, _NAN3
    scores = []
    for q0, q1, q2 in ns:  # |n_k - n_prior|, summed as sum() did (0 + x is x for x >= 0)
        sc_k = math.sqrt((q0 - p0) ** 2 + (q1 - p1) ** 2 + (q2 - p2) ** 2)
        scores.append(sc_k if math.isfinite(sc_k) else math.inf)
    c = 0 if scores[0] <= scores[1] else 1
    vd = np.array(vds[c])
    out = OneVelocity(Status.OK, np.array(omegas[c]), vd * d, sme, c, scores[c], scores[1 - c])
    return out, vd, np.array(ns[c])


def _planar_arrays(
    cur: Current, xdot: FloatArray, n_prior: FloatArray, d: float
) -> tuple[OneVelocity, FloatArray, FloatArray]:
    """:func:`planar` in numpy (the frames whose sums overflow or are NaN)."""
    k = cur.k
    a, b, P = cur.u, cur.v, monomials(cur.u, cur.v)
    ad = xdot[:, 0] * k
    bd = xdot[:, 1] * k
    Wt = np.stack([a, b, a * a + b * b, -ad, -bd, a * ad + b * bd])
    sums = Wt @ P
    Qw = moments(sums[:3])
    G = sums[3:][:, [2, 4, 5]]
    Q1, Qa, Qb, Qr = np.array(cur.Q1), Qw[0], Qw[1], Qw[2]
    tr = 2.0 * trace(Q1) + trace(Qr)
    sc = tr if tr > 0 else 1.0
    Q1, Qa, Qb, Qr, G = Q1 / sc, Qa / sc, Qb / sc, Qr / sc, G / sc
    Q1i = inv3(Q1)
    Ga = Q1i @ Qa
    Gb = Q1i @ Qb
    S = Qr - Qa @ Ga - Qb @ Gb
    y1 = Q1i @ G[0]
    y2 = Q1i @ G[1]
    r3 = (G[2] + Qa @ y1 + Qb @ y2).tolist()
    s11, s12, s22 = float(S[0, 0]), float(S[0, 1]), float(S[1, 1])
    det2 = s11 * s22 - s12 * s12
    half = 0.5 * (s11 + s22)
    sme = half - math.sqrt(max(half * half - det2, 0.0))
    safe = det2 if abs(det2) > 0 else _TINY
    b3 = np.array([(s22 * r3[0] - s12 * r3[1]) / safe, (s11 * r3[1] - s12 * r3[0]) / safe, 0.0])
    if sme < SCHUR_MIN_EIG:
        Bn = _solve_full(a[None], b[None], ad[None], bd[None], np.ones((1, a.shape[0])))[0]
    else:
        Bn = np.stack([y1 + Ga @ b3, y2 + Gb @ b3, b3])
    if cur.spread < COLLINEAR_TOL:
        sme = 0.0
    if sme < RANK_TOL:
        return OneVelocity(Status.DEGENERATE, _NAN3, _NAN3, sme), _NAN3, _NAN3
    cu, cv = cur.cu, cur.cv
    Ti = np.array([[1.0 / k, 0.0, cu], [0.0, 1.0 / k, cv], [0.0, 0.0, 1.0]])
    T = np.array([[k, 0.0, -k * cu], [0.0, k, -k * cv], [0.0, 0.0, 1.0]])
    BL = Ti @ Bn @ T
    BL = BL - (trace(BL) / 3.0) * _EYE3
    if not finite(BL):
        BL = np.where(np.isfinite(BL), BL, 0.0)
    gam, U = sym3_eigh((BL + BL.T)[None])
    g0, g1, g2 = gam[0].tolist()
    B = BL - (g1 / 2.0) * _EYE3
    l1, l3 = g2 - g1, g0 - g1
    u1, u3 = U[0, :, 2], U[0, :, 0]
    xm = np.array([cu, cv, 1.0])
    omega_B = _vee(B)
    if (l1 - l3) < NO_TRANSLATION_TOL:
        return OneVelocity(Status.NO_TRANSLATION, omega_B, np.zeros(3) * d, sme), np.zeros(3), _NAN3
    sa = math.sqrt(max(l1 / 2.0, 0.0))
    sb = math.sqrt(max(-l3 / 2.0, 0.0))
    vt = sa * u1 + sb * u3
    nt = sa * u1 - sb * u3
    omegas, vds, ns = [], [], []
    for vv, nn in ((vt, nt), (nt, vt)):
        norm_n = math.sqrt(float(nn @ nn))
        sn = norm_n if norm_n > 0 else 1.0
        n = nn / sn
        side = -1.0 if float(n @ xm) < 0 else 1.0
        omegas.append(omega_B + 0.5 * cross(vv, nn))
        ns.append(n * side)
        vds.append(vv * sn * side)
    if not finite(n_prior):
        return OneVelocity(Status.NO_POSE, _NAN3, _NAN3, sme), _NAN3, _NAN3
    scores = [math.sqrt(float((nk - n_prior) @ (nk - n_prior))) for nk in ns]
    scores = [s if math.isfinite(s) else math.inf for s in scores]
    c = 0 if scores[0] <= scores[1] else 1
    out = OneVelocity(Status.OK, omegas[c], vds[c] * d, sme, c, scores[c], scores[1 - c])
    return out, vds[c], ns[c]


def pose_aided(
    x: FloatArray,
    xdot: FloatArray,
    n: FloatArray,
    d: float,
    focal: tuple[float, float],
    flow_noise_pxps: float | None,
    pose_cov: FloatArray | None,
    covariances: bool,
) -> OneVelocity:
    """Least squares for ``(v, ω)`` from eq. (6) at the plane ``(n, d)``
    (:func:`~vislog.estimation.pose_aided.estimate_velocity_pose_aided`); at least 4 points, a
    usable pose. ``pose_cov`` ``(6, 6)`` adds the pose's first-order share to ``cov``."""
    count = x.shape[0]
    fx, fy = float(focal[0]), float(focal[1])
    a = x[:, 0]
    b = x[:, 1]
    n0, n1, n2 = n.tolist()
    rho = (a * n0 + b * n1 + n2) / d
    D = np.zeros((6, 2 * count))
    D[0, :count] = -fx * rho
    D[2, :count] = fx * rho * a
    D[3, :count] = fx * a * b
    D[4, :count] = -fx * (1.0 + a * a)
    D[5, :count] = fx * b
    D[1, count:] = -fy * rho
    D[2, count:] = fy * rho * b
    D[3, count:] = fy * (1.0 + b * b)
    D[4, count:] = -fy * a * b
    D[5, count:] = -fy * a
    y = np.concatenate([xdot[:, 0] * fx, xdot[:, 1] * fy])
    H = D @ D.T
    g = D @ y
    Hinv = safe_inv(H)
    cond = 1.0 / (trace(H) * trace(Hinv)) if Hinv is not None else 0.0
    if not cond > COND_TOL or Hinv is None:
        return OneVelocity(Status.DEGENERATE, _NAN3, _NAN3, cond)
    theta = Hinv @ g
    cov = None
    if covariances:
        r = y - theta @ D
        sigma2 = float(r @ r) / max(2 * count - 6, 1)
        if flow_noise_pxps is not None:
            sigma2 = float(flow_noise_pxps) ** 2
        cov = sigma2 * Hinv
        if pose_cov is not None:
            pc = np.where(np.isfinite(pose_cov), pose_cov, 0.0)
            cov = cov + _pose_share(
                D[None], x[None], np.ones((1, count)), rho[None], theta[None], n[None],
                np.array([d]), Hinv[None], pc[None], focal,
            )[0]  # fmt: skip
    return OneVelocity(Status.OK, theta[3:], theta[:3], cond, cov=cov)
