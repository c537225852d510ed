"""The RTS recursion of one long sequence, compiled (numba): the smoother's sequential core.

:func:`rts_sequence` runs the same filter and backward pass as :func:`vislog.fusion.rts.rts_smooth`
(the Kalman filter with all measurement blocks in one update, then Bierman's adjoint form of
the backward pass, the modified Bryson-Frazier smoother) on one sequence of any length. A
recursion cannot be batched over its own steps: the batched numpy version pays numpy's
per-call cost at every step (about 1 us per small inverse and a few us per step and
operation, whatever the batch), so it cuts a long log into overlapping chunks to share the
calls. Compiled, a step costs about 3 us in all (filter and backward pass), and a log is
smoothed in long pieces (:class:`vislog.fusion.problem.Pieces`: 16,384 frames, in threads).

The kernels are compiled for ``n = 9`` states and ``B = 2`` measurement blocks (the
smoother's attitude and translation problems; the 6-state attitude model is padded with 3
states that stay exactly zero), so that numba can unroll the small loops; the per-step helpers
are inlined into them. Structure used: the
transitions are sparse (the integrator chains of :mod:`vislog.fusion.motion`: 18, 24 (the padded
6-state model) or 36 of 81 entries nonzero), so products with ``A`` skip its zeros; only the covariances of the measured
states (the first ``3 B``) are formed. ``fastmath`` allows reassociation and fused
multiply-adds only (no finite-math assumptions: NaN propagates). The first call in a new
environment compiles (about 15 s for the smoother's kernels; numba caches the machine code in
``__pycache__`` beside this file, or in its user-wide cache where that is not writable, or in
``NUMBA_CACHE_DIR``); later processes load it (about 0.5 s with numba's import).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog._jit import njit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = ["filter_loglik", "rts_sequence"]

_N = 9  # states the kernels are compiled for
_B = 2  # measurement blocks of 3
_M = 3 * _B
_FM = {"reassoc", "contract"}
_NU = 4.0  # degrees of freedom of the Student-t innovation likelihood (as vislog.fusion.rts)


@njit(fastmath=_FM, nogil=True, inline="always")
def _nonzeros(Ak: FloatArray, idx: IntArray, cnt: IntArray) -> None:
    """Column indices ``idx[i, :cnt[i]]`` of the nonzeros of each row of ``Ak`` ``(n, n)``."""
    n = _N
    for i in range(n):
        c = 0
        for j in range(n):
            if Ak[i, j] != 0.0:
                idx[i, c] = j
                c += 1
        cnt[i] = c


@njit(fastmath=_FM, nogil=True, inline="always")
def _transition(
    Ek: FloatArray,
    Jk: FloatArray,
    dt: float,
    order: int,
    Ak: FloatArray,
    Qk: FloatArray,
    last_dt: FloatArray,
) -> None:
    """One step's ``A (9, 9)`` and unit-density ``Q0 (9, 9)`` from the compact form.

    ``A`` is the integrator chain ``kron(F(dt), I3)`` of ``order`` (2 or 3) blocks of 3 with
    its first block row replaced by ``[E, J dt, J dt^2/2]`` (the translation: ``E = J = I``,
    the chain itself); ``Q0 = kron(Q(dt), I3)`` (:func:`vislog.fusion.motion.integrator_chain`).
    States beyond ``3 order`` (padding) have an identity transition and no noise. The chain
    and ``Q0`` are rebuilt only when ``dt`` differs from ``last_dt[0]`` (a log's steps are
    mostly equal); the first block row always.
    """
    if dt != last_dt[0]:
        last_dt[0] = dt
        for i in range(_N):
            for j in range(_N):
                Ak[i, j] = 0.0
                Qk[i, j] = 0.0
        fact = (1.0, 1.0, 2.0, 6.0, 24.0, 120.0)
        for bi in range(order):
            for bj in range(order):
                e = 2 * order - 1 - bi - bj
                qv = dt**e / (fact[order - 1 - bi] * fact[order - 1 - bj] * e)
                f = dt ** (bj - bi) / fact[bj - bi] if bj > bi else 1.0
                for a in range(3):
                    Qk[3 * bi + a, 3 * bj + a] = qv
                    if bj >= bi:
                        Ak[3 * bi + a, 3 * bj + a] = f
        for i in range(3 * order, _N):
            Ak[i, i] = 1.0
    h = 0.5 * dt * dt
    for i in range(3):
        for j in range(3):
            Ak[i, j] = Ek[i, j]
            Ak[i, 3 + j] = Jk[i, j] * dt
            if order == 3:
                Ak[i, 6 + j] = Jk[i, j] * h


@njit(fastmath=_FM, nogil=True, inline="always")
def _inverse(S: FloatArray, mv: int, W: FloatArray, Si: FloatArray) -> float:
    """``Si[:mv, :mv] = S[:mv, :mv]^-1`` by Gauss-Jordan elimination with partial pivoting.

    Symmetrized (``S`` is a covariance). Like LAPACK's LU inverse of the numpy version, it
    does not need ``S`` positive definite (a covariance that rounding made slightly
    indefinite still inverts); a singular ``S`` gives NaN. ``W (m, m)``: workspace.
    Returns ``log |det S|`` (the sum of the pivots' logs).
    """
    for i in range(mv):
        for j in range(mv):
            W[i, j] = S[i, j]
            Si[i, j] = 1.0 if i == j else 0.0
    logdet = 0.0
    for col in range(mv):
        piv = col
        best = abs(W[col, col])
        for r in range(col + 1, mv):
            if abs(W[r, col]) > best:
                best = abs(W[r, col])
                piv = r
        if best == 0.0:
            for i in range(mv):
                for j in range(mv):
                    Si[i, j] = np.nan
            return np.nan
        logdet += np.log(best)
        if piv != col:
            for j in range(mv):
                W[col, j], W[piv, j] = W[piv, j], W[col, j]
                Si[col, j], Si[piv, j] = Si[piv, j], Si[col, j]
        d = 1.0 / W[col, col]
        for j in range(mv):
            W[col, j] *= d
            Si[col, j] *= d
        for r in range(mv):
            if r != col:
                f = W[r, col]
                if f != 0.0:
                    for j in range(mv):
                        W[r, j] -= f * W[col, j]
                        Si[r, j] -= f * Si[col, j]
    for i in range(mv):
        for j in range(i + 1, mv):
            v = 0.5 * (Si[i, j] + Si[j, i])
            Si[i, j] = v
            Si[j, i] = v
    return logdet


@njit(fastmath=_FM, nogil=True, inline="always")
def _predict(
    Ak: FloatArray, ck: FloatArray, Qk: FloatArray, qk: float, x: FloatArray, P: FloatArray,
    AP: FloatArray, xn: FloatArray, idx: IntArray, cnt: IntArray,
) -> None:  # fmt: skip
    """In place: ``x = A x + c``, ``P = A P A^T + q Q0`` (``A``'s zeros skipped)."""
    n = _N
    _nonzeros(Ak, idx, cnt)
    for i in range(n):  # x = A x + c, AP = A P
        s = ck[i]
        for l in range(n):
            AP[i, l] = 0.0
        for t in range(cnt[i]):
            j = idx[i, t]
            a = Ak[i, j]
            s += a * x[j]
            for l in range(n):
                AP[i, l] += a * P[j, l]
        xn[i] = s
    for i in range(n):
        x[i] = xn[i]
    for i in range(n):  # P = AP A^T + q Q0 (symmetric: upper triangle, mirrored)
        for j in range(i, n):
            s = qk * Qk[i, j]
            for t in range(cnt[j]):
                l = idx[j, t]
                s += AP[i, l] * Ak[j, l]
            P[i, j] = s
            P[j, i] = s


@njit(fastmath=_FM, nogil=True, inline="always")
def _innovation(
    x: FloatArray, P: FloatArray, zk: FloatArray, Rk: FloatArray, valid_k: BoolArray,
    fac: FloatArray, rows: IntArray, S: FloatArray, y: FloatArray,
) -> int:  # fmt: skip
    """Rows of the valid blocks, ``y = z - H x`` and ``S = H P H^T + R`` (block ``b``'s
    ``R`` times ``fac[b]``); returns their number ``mv``."""
    mv = 0
    for b in range(_B):
        if valid_k[b]:
            for r in range(3):
                rows[mv] = 3 * b + r
                mv += 1
    for i in range(mv):
        ri = rows[i]
        y[i] = zk[ri // 3, ri % 3] - x[ri]
        for j in range(mv):
            rj = rows[j]
            S[i, j] = P[ri, rj]
            if ri // 3 == rj // 3:
                S[i, j] += fac[ri // 3] * Rk[ri // 3, ri % 3, rj % 3]
    return mv


@njit(fastmath=_FM, nogil=True, inline="always")
def _update(
    x: FloatArray, P: FloatArray, rows: IntArray, mv: int, Si: FloatArray, y: FloatArray,
    Kv: FloatArray, KHP: FloatArray,
) -> None:  # fmt: skip
    """In place: ``K = P H^T S^-1`` (into ``Kv``), ``x += K y``, ``P -= K H P`` (symmetrized)."""
    n = _N
    for i in range(n):
        for j in range(mv):
            s = 0.0
            for u in range(mv):
                s += P[i, rows[u]] * Si[u, j]
            Kv[i, j] = s
    for i in range(n):
        s = 0.0
        for u in range(mv):
            s += Kv[i, u] * y[u]
        x[i] += s
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for u in range(mv):
                s += Kv[i, u] * P[rows[u], j]
            KHP[i, j] = s
    for i in range(n):
        for j in range(i, n):
            v = P[i, j] - KHP[i, j]
            P[i, j] = v
            P[j, i] = v


@njit(fastmath=_FM, nogil=True, inline="always")
def _scratch() -> tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray,
    IntArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
]:  # fmt: skip
    """The filters' work arrays: ``x, xn, AP, Ak, Qk, last_dt, idx, cnt, rows, S, W, Si, y, Kv``."""
    n, m = _N, _M
    return (np.zeros(n), np.zeros(n), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)),
            np.full(1, np.nan), np.empty((n, n), dtype=np.int64), np.empty(n, dtype=np.int64),
            np.empty(m, dtype=np.int64), np.empty((m, m)), np.empty((m, m)), np.empty((m, m)),
            np.empty(m), np.empty((n, m)))  # fmt: skip


@njit(fastmath=_FM, nogil=True)
def _forward(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, c: FloatArray, q: FloatArray,
    P0: FloatArray, z: FloatArray, R: FloatArray, valid: BoolArray, xp: FloatArray,
    Pp: FloatArray, K: FloatArray, Sy: FloatArray, SI: FloatArray,
) -> None:  # fmt: skip
    """Kalman filter (transitions by :func:`_transition`, process noise ``q_k Q0_k``), all
    valid blocks in one update.

    Writes the predictions ``xp (F, n)``, ``Pp (F, n, n)``, the gains ``K = P H^T S^-1``
    ``(F, n, m)``, ``Sy = S^-1 y`` ``(F, m)`` and ``SI = S^-1`` ``(F, m, m)`` (zero rows and
    columns for missing blocks); ``S^-1`` by :func:`_inverse`.
    """
    F = dt.shape[0]
    n = _N
    x, xn, AP, Ak, Qk, last_dt, idx, cnt, rows, S, W, Si, y, Kv = _scratch()
    P = P0.copy()
    ones = np.ones(_B)
    for k in range(F):
        if k > 0:
            _transition(E[k], J[k], dt[k], order, Ak, Qk, last_dt)
            _predict(Ak, c[k], Qk, q[k], x, P, AP, xn, idx, cnt)
        xp[k] = x
        Pp[k] = P
        Kk, Syk, SIk = K[k], Sy[k], SI[k]
        Kk[:, :] = 0.0
        Syk[:] = 0.0
        SIk[:, :] = 0.0
        mv = _innovation(x, P, z[k], R[k], valid[k], ones, rows, S, y)
        if mv == 0:
            continue
        _inverse(S, mv, W, Si)
        _update(x, P, rows, mv, Si, y, Kv, AP)
        for i in range(mv):
            s = 0.0
            for u in range(mv):
                s += Si[i, u] * y[u]
            Syk[rows[i]] = s
            for j in range(mv):
                SIk[rows[i], rows[j]] = Si[i, j]
            for j in range(n):
                Kk[j, rows[i]] = Kv[j, i]


@njit(fastmath=_FM, nogil=True)
def _filter_loglik(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, c: FloatArray, q: FloatArray,
    fac: FloatArray, P0: FloatArray, z: FloatArray, R: FloatArray, valid: BoolArray,
    loglik_from: int, ll: FloatArray, nis: FloatArray,
) -> None:  # fmt: skip
    """The forward filter's robust log-likelihood for every window and noise setting.

    Windows ``C`` of ``L`` steps (``E (C, L, 3, 3)`` ...), settings ``G`` per window: process
    noise ``q (C, G)`` and block factors ``fac (C, G, B)`` on ``R``. Writes ``ll (C, G)``
    (the Student-t innovation likelihood of :func:`vislog.fusion.rts.rts_smooth`, steps from
    ``loglik_from``) and, when ``nis`` has ``L`` steps (``(C, G, L, B)``), each block's own
    NIS ``y_b^T S_bb^-1 y_b`` (NaN where missing).
    """
    C, L = dt.shape[0], dt.shape[1]
    G = q.shape[1]
    x, xn, AP, Ak, Qk, last_dt, idx, cnt, rows, S, W, Si, y, Kv = _scratch()
    P = np.empty((_N, _N))
    Sb = np.empty((3, 3))
    Sbi = np.empty((3, 3))
    with_nis = nis.shape[2] == L
    for ci in range(C):
        for g in range(G):
            x[:] = 0.0
            P[:, :] = P0
            total = 0.0
            for k in range(L):
                if k > 0:
                    _transition(E[ci, k], J[ci, k], dt[ci, k], order, Ak, Qk, last_dt)
                    _predict(Ak, c[ci, k], Qk, q[ci, g], x, P, AP, xn, idx, cnt)
                mv = _innovation(x, P, z[ci, k], R[ci, k], valid[ci, k], fac[ci, g], rows, S, y)
                if with_nis:
                    for b in range(_B):
                        nis[ci, g, k, b] = np.nan
                if mv == 0:
                    continue
                logdet = _inverse(S, mv, W, Si)
                quad = 0.0
                for i in range(mv):
                    for j in range(mv):
                        quad += y[i] * Si[i, j] * y[j]
                if k >= loglik_from:
                    total -= 0.5 * (logdet + (_NU + mv) * np.log1p(quad / _NU))
                if with_nis:
                    for bi in range(mv // 3):
                        for i in range(3):
                            for j in range(3):
                                Sb[i, j] = S[3 * bi + i, 3 * bi + j]
                        _inverse(Sb, 3, W, Sbi)
                        s = 0.0
                        for i in range(3):
                            for j in range(3):
                                s += y[3 * bi + i] * Sbi[i, j] * y[3 * bi + j]
                        nis[ci, g, k, rows[3 * bi] // 3] = s
                _update(x, P, rows, mv, Si, y, Kv, AP)
            ll[ci, g] = total


@njit(fastmath=_FM, nogil=True)
def _backward(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, xp: FloatArray, Pp: FloatArray,
    K: FloatArray, Sy: FloatArray, SI: FloatArray, xs: FloatArray, Ps: FloatArray,
    keep_lo: int,
) -> None:  # fmt: skip
    """Bierman's adjoint backward pass (:func:`vislog.fusion.rts._mbf_backward`'s equations).

    With ``M_k = I - K_k H``: ``Lam^ = M^T Lam M + H^T S^-1 H``, ``lam^ = M^T lam + H^T S^-1 y``,
    ``x_k|N = x_k|k-1 + P lam^``, ``P_k|N = P - P Lam^ P`` (only its first ``m`` rows and
    columns), then ``lam = A^T lam^``, ``Lam = A^T Lam^ A``. Only steps ``keep_lo ..
    keep_lo + len(xs) - 1`` are written, to ``xs[k - keep_lo]`` and ``Ps[k - keep_lo]``.
    """
    F = dt.shape[0]
    n = _N
    m = _M
    Ak = np.empty((n, n))
    Qk = np.empty((n, n))
    last_dt = np.full(1, np.nan)  # no step built yet
    Lam = np.zeros((n, n))
    lam = np.zeros(n)
    LK = np.empty((n, m))
    Wh = np.empty((n, n))
    wh = np.empty(n)
    PW = np.empty((m, n))
    AW = np.empty((n, n))
    KtT = np.empty((m, n))
    idx = np.empty((n, n), dtype=np.int64)
    cnt = np.empty(n, dtype=np.int64)
    for k in range(F - 1, -1, -1):
        Kk = K[k]
        Ppk = Pp[k]
        for i in range(n):  # LK = Lam K
            for j in range(m):
                s = 0.0
                for u in range(n):
                    s += Lam[i, u] * Kk[u, j]
                LK[i, j] = s
        for i in range(n):  # Wh = T = Lam M = Lam - LK H
            for j in range(n):
                Wh[i, j] = Lam[i, j]
            for j in range(m):
                Wh[i, j] -= LK[i, j]
        for i in range(m):  # KtT = K^T T
            for j in range(n):
                KtT[i, j] = 0.0
            for u in range(n):
                a = Kk[u, i]
                for j in range(n):
                    KtT[i, j] += a * Wh[u, j]
        for i in range(m):  # Wh = M^T T = T - H^T K^T T, then + H^T S^-1 H
            for j in range(n):
                Wh[i, j] -= KtT[i, j]
            for j in range(m):
                Wh[i, j] += SI[k, i, j]
        for i in range(n):  # lam^ = M^T lam + H^T S^-1 y
            wh[i] = lam[i]
        for i in range(m):
            s = 0.0
            for u in range(n):
                s += Kk[u, i] * lam[u]
            wh[i] += Sy[k, i] - s
        kept = keep_lo <= k < keep_lo + xs.shape[0]
        xsk = xs[k - keep_lo] if kept else wh  # wh: a placeholder, not written when not kept
        for i in range(n if kept else 0):  # x_k|N = x_k|k-1 + P lam^
            s = xp[k, i]
            for u in range(n):
                s += Ppk[i, u] * wh[u]
            xsk[i] = s
        for i in range(m if kept else 0):  # PW = P[:m] Lam^
            for j in range(n):
                PW[i, j] = 0.0
            for u in range(n):
                a = Ppk[i, u]
                for j in range(n):
                    PW[i, j] += a * Wh[u, j]
        Psk = Ps[k - keep_lo] if kept else PW
        for i in range(m if kept else 0):  # P_k|N (first m states) = P - P Lam^ P
            for j in range(i, m):
                s = 0.0
                for u in range(n):
                    s += PW[i, u] * Ppk[j, u]
                v = Ppk[i, j] - s
                Psk[i, j] = v
                Psk[j, i] = v
        if k > 0:  # lam = A^T lam^, Lam = A^T Lam^ A (A's zeros skipped)
            _transition(E[k], J[k], dt[k], order, Ak, Qk, last_dt)
            _nonzeros(Ak, idx, cnt)
            for i in range(n):
                lam[i] = 0.0
                for j in range(n):
                    AW[i, j] = 0.0
            for u in range(n):  # AW = A^T Wh: row i of A^T is column i of A
                for t in range(cnt[u]):
                    i = idx[u, t]
                    a = Ak[u, i]
                    lam[i] += a * wh[u]
                    for j in range(n):
                        AW[i, j] += a * Wh[u, j]
            for i in range(n):  # Lam = AW A (symmetric: upper triangle, mirrored)
                for j in range(n):
                    Lam[i, j] = 0.0
            for i in range(n):
                for u in range(n):
                    a = AW[i, u]
                    for t in range(cnt[u]):
                        j = idx[u, t]
                        Lam[i, j] += a * Ak[u, j]
            for i in range(n):
                for j in range(i + 1, n):
                    v = 0.5 * (Lam[i, j] + Lam[j, i])
                    Lam[i, j] = v
                    Lam[j, i] = v


def _arr(a: NDArray[Any], dtype: type) -> NDArray[Any]:
    """``a`` as a C-contiguous, writable array of ``dtype`` (copied only where needed).

    Writable also for inputs the kernels only read: numba compiles a second version of a kernel
    for read-only arrays (a broadcast identity, say), another first-call compile.
    """
    return np.require(a, dtype=dtype, requirements=["C", "W"])


def _check_shapes(who: str, **arrays: tuple[tuple[int, ...], tuple[int, ...]]) -> None:
    """Raise unless each array's shape (first) equals the expected one (second): the kernels
    check no bounds."""
    for name, (got, want) in arrays.items():
        if got != want:
            raise ValueError(f"{who}: {name} has shape {got}, expected {want}")


def _compact(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, c: FloatArray, P0: FloatArray,
    z: FloatArray, who: str, lead: tuple[int, ...],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """``E, J, dt`` as the kernels take them, ``c`` and ``P0`` padded to their ``_N`` states.

    ``lead``: the leading shape every per-step input must have (``(F,)`` or ``(C, L)``); the
    kernels check no bounds, so a wrong length is an error here.
    """
    n = 3 * int(order)
    if order not in (2, 3) or np.shape(z)[-2:] != (_B, 3) or np.shape(c)[-1] != n:
        raise ValueError(
            f"{who}: order {order}, {np.shape(z)[-2]} blocks, {np.shape(c)[-1]} states"
        )
    shapes = {"E": (np.shape(E), (*lead, 3, 3)), "J": (np.shape(J), (*lead, 3, 3)),
              "dt": (np.shape(dt), lead), "c": (np.shape(c)[:-1], lead),
              "z": (np.shape(z), (*lead, _B, 3)), "P0": (np.shape(P0), (n, n))}  # fmt: skip
    _check_shapes(who, **shapes)
    cc = np.zeros((*lead, _N))
    cc[..., :n] = c
    P0p = np.zeros((_N, _N))
    P0p[:n, :n] = P0
    return _arr(E, np.float64), _arr(J, np.float64), _arr(dt, np.float64), cc, P0p


def filter_loglik(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, c: FloatArray, P0: FloatArray,
    z: FloatArray, R: FloatArray, valid: BoolArray, q: FloatArray, fac: FloatArray, *,
    loglik_from: int = 0, block_nis: bool = False,
) -> tuple[FloatArray, FloatArray | None]:  # fmt: skip
    """The forward filter's robust innovation log-likelihood over a grid of noise settings.

    :func:`vislog.fusion.rts.rts_smooth` with ``smooth=False`` (its ``loglik`` and ``nis``),
    for ``C`` windows of ``L`` steps, each under ``G`` settings.

    Parameters
    ----------
    E, J : (C, L, 3, 3); dt : (C, L); order : int
        The windows' transitions in compact form (:func:`rts_sequence`).
    c : (C, L, 3 order); P0 : (3 order, 3 order)
        Offsets; the prior (mean 0).
    z : (C, L, 2, 3), R : (C, L, 2, 3, 3), valid : (C, L, 2)
        Measurement blocks.
    q : (C, G)
        Process noise density of each setting.
    fac : (C, G, 2)
        Factors on each block's ``R`` of each setting.
    loglik_from : int
        Steps before this one do not count (the prior's transient).
    block_nis : bool
        Also each block's NIS.

    Returns
    -------
    loglik : (C, G)
    nis : (C, G, L, 2) or None
    """
    C, L = np.shape(dt)
    G = np.shape(q)[1]
    E, J, dt, cc, P0p = _compact(E, J, dt, order, c, P0, z, "filter_loglik", (C, L))
    _check_shapes("filter_loglik", R=(np.shape(R), (C, L, _B, 3, 3)),
                valid=(np.shape(valid), (C, L, _B)), q=(np.shape(q), (C, G)),
                fac=(np.shape(fac), (C, G, _B)))  # fmt: skip
    ll = np.empty((C, G))
    nis = np.empty((C, G, L if block_nis else 0, _B))
    _filter_loglik(E, J, dt, int(order), cc, _arr(q, np.float64), _arr(fac, np.float64), P0p,
                   _arr(z, np.float64), _arr(R, np.float64), _arr(valid, np.bool_),
                   int(loglik_from), ll, nis)  # fmt: skip
    return ll, (nis if block_nis else None)


def rts_sequence(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, c: FloatArray, q: FloatArray,
    P0: FloatArray, z: FloatArray, R: FloatArray, valid: BoolArray,
    work: dict[str, FloatArray] | None = None, out: tuple[FloatArray, FloatArray] | None = None,
    keep: tuple[int, int] | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Smooth one linear Gaussian sequence with three-wide measurement blocks (prior mean 0).

    The model of :func:`vislog.fusion.rts.rts_smooth`, one sequence:
    ``x_k = A_k x_k-1 + c_k + w_k``, ``w_k ~ N(0, q_k Q0_k)``, ``z_kb = x_k[3b:3b+3] + e_kb``,
    ``e_kb ~ N(0, R_kb)``, prior ``x_0 ~ N(0, P0)``, with the transitions in compact form:
    ``A_k`` the integrator chain of ``order`` blocks of 3 (:mod:`vislog.fusion.motion`) whose
    first block row is ``[E_k, J_k dt_k, J_k dt_k^2 / 2]`` (order 3; ``[E_k, J_k dt_k]`` for
    order 2), ``Q0_k`` the chain's unit-density process noise.

    Parameters
    ----------
    E, J : (F, 3, 3)
        First block row's blocks (the attitude error state: ``exp(phi_k)^T`` and the right
        Jacobian ``J_r(phi_k)``; the translation: identities).
    dt : (F,)
        Time steps, s (``dt[0]`` unused: the prior is at step 0).
    order : int
        2 or 3 blocks of 3 states (``n = 3 order``).
    c : (F, n)
        Known offsets.
    q : (F,)
        Process noise density of each step.
    P0 : (n, n)
        Prior covariance at step 0 (mean zero).
    z : (F, 2, 3), R : (F, 2, 3, 3), valid : (F, 2)
        The two measurement blocks (states 0-2 and 3-5), their covariances, and False where
        missing.
    work : dict, optional
        Scratch arrays kept between calls (the filter's stored predictions and gains, about
        1.4 kB a step; grown when a longer sequence comes): a smoother that runs several
        passes and pieces passes the same dict (one per thread) and does not fault in fresh
        memory each time.
    out : tuple of arrays, optional
        ``(x (K, 9), P (K, 6, 6))`` to write the smoothed steps ``keep[0] .. keep[1] - 1``
        into (e.g. views of a whole log's arrays, one piece's rows each); then returns them.
    keep : tuple of int, optional
        With ``out``: the steps written; default all.

    Returns
    -------
    x : (F, n)
        Smoothed means.
    P : (F, 6, 6)
        Smoothed covariances of the measured states (the first 6).

    Examples
    --------
    >>> import numpy as np
    >>> F = 50  # constant velocity (order 2), position measured at 1 m, velocity at 0
    >>> I = np.broadcast_to(np.eye(3), (F, 3, 3))
    >>> z = np.zeros((F, 2, 3)); z[:, 0] = 1.0
    >>> R = np.broadcast_to(np.eye(3), (F, 2, 3, 3))
    >>> x, P = rts_sequence(I, I, np.full(F, 0.1), 2, np.zeros((F, 6)), np.full(F, 1e-6),
    ...                     1e4 * np.eye(6), z, R, np.ones((F, 2), bool))
    >>> bool(np.allclose(x[:, :3], 1.0, atol=1e-3)), P.shape
    (True, (50, 6, 6))
    """
    F, n = np.shape(dt)[0], 3 * int(order)
    E, J, dt, cc, P0p = _compact(E, J, dt, order, c, P0, z, "rts_sequence", (F,))
    _check_shapes("rts_sequence", q=(np.shape(q), (F,)), R=(np.shape(R), (F, _B, 3, 3)),
                valid=(np.shape(valid), (F, _B)))  # fmt: skip
    lo, hi = (0, F) if keep is None else keep
    if not 0 <= lo <= hi <= F:
        raise ValueError(f"rts_sequence: keep ({lo}, {hi}) is not within the {F} steps")
    work = {} if work is None else work
    shapes = {"xp": (_N,), "Pp": (_N, _N), "K": (_N, _M), "Sy": (_M,), "SI": (_M, _M)}
    for key, shape in shapes.items():
        if key not in work or work[key].shape[0] < F:
            work[key] = np.empty((F, *shape))
    xp, Pp, K, Sy, SI = (work[key][:F] for key in shapes)
    _forward(E, J, dt, int(order), cc, _arr(q, np.float64), P0p, _arr(z, np.float64),
             _arr(R, np.float64), _arr(valid, np.bool_), xp, Pp, K, Sy, SI)  # fmt: skip
    xs, Ps = (np.empty((hi - lo, _N)), np.empty((hi - lo, _M, _M))) if out is None else out
    if xs.shape != (hi - lo, _N) or Ps.shape != (hi - lo, _M, _M):
        raise ValueError(f"rts_sequence: out {xs.shape}, {Ps.shape} for {hi - lo} steps")
    _backward(E, J, dt, int(order), xp, Pp, K, Sy, SI, xs, Ps, lo)
    return (xs[:, :n], Ps) if out is None else (xs, Ps)
