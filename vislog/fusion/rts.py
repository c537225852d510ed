"""A linear fixed-interval Rauch-Tung-Striebel smoother, batched over independent sequences.

Model (step ``k`` from ``k-1``; ``x`` of dimension ``n``; one sequence of the batch)::

    x_k = A_k x_{k-1} + c_k + w_k,      w_k ~ N(0, Q_k)
    z_kb = x_k[s_b] + e_kb,             e_kb ~ N(0, R_kb)   (block b selects states 3b..3b+2)

Forward: the Kalman filter, all blocks in one update (a missing block's rows of ``H`` are
zero: no innovation, no coupling).
Backward (Rauch, Tung & Striebel, AIAA J. 3(8), 1965; Saerkkae, *Bayesian Filtering and
Smoothing*, 2013, Thm. 8.2)::

    G_k = P_k|k A_k+1^T P_k+1|k^-1
    x_k|N = x_k|k + G_k (x_k+1|N - x_k+1|k)
    P_k|N = P_k|k + G_k (P_k+1|N - P_k+1|k) G_k^T

Every step works on all sequences of the batch at once (small fixed-size matrices, ``(C, n, n)``,
contiguous: the arrays are time-major, ``(L, C, ...)``),
so a long log cut into overlapping chunks (:func:`chunk_index`) costs a few thousand numpy calls
whatever its length (the backward pass in Bierman's adjoint form, :func:`_mbf_backward`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["RtsResult", "chunk_index", "rts_smooth"]

_NU = 4.0  # degrees of freedom of the Student-t innovation likelihood


@dataclass(frozen=True, slots=True)
class RtsResult:
    """Output of :func:`rts_smooth` (batch ``C`` of sequences of ``L`` steps).

    Attributes
    ----------
    x, P : (L, C, n), (L, C, n, n)
        Smoothed means and covariances (filtered ones when ``smooth=False``).
    loglik : (C,)
        Only with ``smooth=False`` (zeros otherwise). Robust log-likelihood of the innovations (up to a constant): a multivariate Student-t
        with ``nu = 4``, ``-0.5 sum(log det S + (nu + 3) log(1 + NIS / nu))`` over the valid
        measurements (``NIS = y^T S^-1 y``; smooth in the noise parameters, and an outlier
        costs only about ``log NIS``).
    nis : (L, C, B)
        Only with ``smooth=False`` and ``block_nis``: each block's own normalized innovation squared
        ``y_b^T S_bb^-1 y_b`` (chi-square with 3 dof under the model; NaN where missing).
    """

    x: FloatArray
    P: FloatArray
    loglik: FloatArray
    nis: FloatArray | None = None


def rts_smooth(
    A: FloatArray,
    c: FloatArray | None,
    Q: FloatArray,
    x0: FloatArray,
    P0: FloatArray,
    z: FloatArray,
    R: FloatArray,
    valid: BoolArray,
    *,
    smooth: bool = True,
    loglik_from: int = 0,
    block_nis: bool = False,
    needed: BoolArray | None = None,
) -> RtsResult:
    """Filter and smooth a batch of linear Gaussian sequences with three-wide measurements.

    Parameters
    ----------
    A : (L, C, n, n)
        Transitions (``A[0]`` unused: the prior ``x0, P0`` is at step 0). All arrays are
        time-major (step first): each step's matrices of all sequences are contiguous.
    c : (L, C, n) or None
        Known offsets of the transition.
    Q : (L, C, n, n)
        Process noise covariances.
    x0 : (C, n), P0 : (C, n, n)
        Priors at step 0.
    z : (L, C, B, 3), R : (L, C, B, 3, 3), valid : (L, C, B)
        Measurements of block ``b`` (states ``3b .. 3b+2``); ``valid`` False where missing
        (``R`` there may hold anything finite).
    smooth : bool
        False: the forward filter only (used to fit the noise).
    loglik_from : int
        Steps before this one do not count in ``loglik`` (the prior's transient).
    block_nis : bool
        With ``smooth=False``: also each block's NIS (:attr:`RtsResult.nis`).
    needed : (L,) bool, optional
        Steps whose smoothed ``x, P`` are wanted (others NaN, e.g. the margins of chunks that
        overlap: only the recursion runs through them); None: all.

    Returns
    -------
    RtsResult
    """
    L, C, n = A.shape[0], A.shape[1], A.shape[2]
    B = z.shape[2]
    m = 3 * B  # all blocks in one update
    mask = np.repeat(valid, 3, axis=-1).astype(np.float64)  # (L, C, m)
    zz = np.where(mask > 0, z.reshape(L, C, m), 0.0)
    RR = np.zeros((L, C, m, m))
    for b in range(B):
        s = slice(3 * b, 3 * b + 3)
        RR[:, :, s, s] = np.where(valid[:, :, b, None, None], R[:, :, b], np.eye(3))
    n_valid = valid.sum(axis=-1)  # (L, C) blocks present (their log det counts)
    full: BoolArray = np.asarray(valid.all(axis=(1, 2)), dtype=bool)  # (L,)
    if smooth:  # what the backward pass needs
        xp = np.empty((L, C, n))
        Pp = np.empty((L, C, n, n))
        Kk = np.empty((L, C, n, m))  # gains P H^T S^-1 (zero columns for missing blocks)
        Sy = np.empty((L, C, m))  # S^-1 y
        SI = np.empty((L, C, m, m))  # S^-1 (masked: zero rows/columns for missing blocks)
    else:
        xf = np.empty((L, C, n))
        Pf = np.empty((L, C, n, n))
        nis_b = np.full((L, C, B), np.nan)
    x = np.array(x0, dtype=np.float64)
    P = np.array(P0, dtype=np.float64)
    ll = np.zeros(C)
    inv = np.linalg.inv
    for k in range(L):
        if k > 0:
            Ak = A[k]
            x = (Ak @ x[..., None])[..., 0]
            if c is not None:
                x += c[k]
            P = Ak @ P @ np.swapaxes(Ak, -1, -2)
            P += Q[k]
        if smooth:
            xp[k] = x
            Pp[k] = P
        mk = mask[k]
        if full[k]:  # every block of every sequence present: no masking (the same numbers)
            y = zz[k] - x[:, :m]
            PH = P[:, :, :m]
            Si = inv(PH[:, :m] + RR[k])
        else:
            y = (zz[k] - x[:, :m]) * mk
            PH = P[:, :, :m] * mk[:, None, :]  # P H^T, H without the missing rows
            Si = inv(PH[:, :m] * mk[:, :, None] + RR[k])  # missing block: S = I, no coupling
            Si *= mk[:, :, None] * mk[:, None, :]  # and no information from it
        Siy = (Si @ y[..., None])[..., 0]
        if not smooth:
            S = PH[:, :m] * mk[:, :, None] + RR[k]
            nis = np.sum(y * Siy, axis=-1)
            logdet = -np.linalg.slogdet(Si + np.eye(m) * (1.0 - mk)[:, None, :])[1]
            rho = (_NU + 3 * n_valid[k]) * np.log1p(nis / _NU)  # Student-t, nu + dim
            if k >= loglik_from:
                ll -= np.where(n_valid[k] > 0, 0.5 * (logdet + rho), 0.0)
            for b in range(B if block_nis else 0):
                sb = slice(3 * b, 3 * b + 3)
                yb = y[:, sb]
                nb = np.sum(yb * np.linalg.solve(S[:, sb, sb], yb[..., None])[..., 0], -1)
                nis_b[k, :, b] = np.where(valid[k, :, b], nb, np.nan)
        K = PH @ Si
        PHy = np.concatenate([np.swapaxes(PH, -1, -2), y[..., None]], axis=-1)  # (C, m, n+1)
        KPy = K @ PHy  # [K H P | K y]: one matmul for both
        x = x + KPy[..., n]
        P = P - KPy[..., :n]
        P = 0.5 * (P + np.swapaxes(P, -1, -2))
        if smooth:
            Kk[k] = K
            Sy[k] = Siy
            SI[k] = Si
        else:
            xf[k] = x
            Pf[k] = P
    if not smooth:
        return RtsResult(xf, Pf, ll, nis_b)
    return RtsResult(*_mbf_backward(A, xp, Pp, Kk, Sy, SI, needed), ll)


def _mbf_backward(
    A: FloatArray, xp: FloatArray, Pp: FloatArray, K: FloatArray, Sy: FloatArray,
    SI: FloatArray, needed: BoolArray | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """The backward pass in Bierman's adjoint form (modified Bryson-Frazier), no inversions.

    With ``lam_N = 0``, ``Lam_N = 0`` and ``M_k = I - K_k H_k``::

        lam^_k = H^T S_k^-1 y_k + M_k^T lam_k,      Lam^_k = H^T S_k^-1 H + M_k^T Lam_k M_k
        x_k|N = x_k|k-1 + P_k|k-1 lam^_k,          P_k|N = P_k|k-1 - P_k|k-1 Lam^_k P_k|k-1
        lam_k-1 = A_k^T lam^_k,                    Lam_k-1 = A_k^T Lam^_k A_k

    (Bierman, *Factorization Methods for Discrete Sequential Estimation*, 1977, ch. X); the
    same ``x_k|N, P_k|N`` as the RTS form, without the ``P_k+1|k^-1`` of its gains.
    Arrays are time-major (``(L, C, ...)``, as :func:`rts_smooth`'s).
    """
    L, C, n = xp.shape
    m = K.shape[-1]
    xs = np.empty_like(xp)
    Ps = np.empty_like(Pp)
    W = np.zeros((C, n, n + 1))  # [Lam | lam]: one matmul for both
    M = np.broadcast_to(np.eye(n), (C, n, n)).copy()
    eye_m = np.eye(n)[:, :m]
    for k in range(L - 1, -1, -1):
        np.subtract(eye_m, K[k], out=M[:, :, :m])  # I - K H
        Mt = np.swapaxes(M, -1, -2)
        MW = Mt @ W  # [M^T Lam | M^T lam]
        Wh = np.empty_like(W)  # [Lam^ | lam^]
        np.matmul(MW[..., :n], M, out=Wh[..., :n])
        Wh[..., n] = MW[..., n]
        Wh[:, :m, n] += Sy[k]
        Wh[:, :m, :m] += SI[k]
        if needed is None or needed[k]:
            Pk = Pp[k]
            PW = Pk @ Wh  # [P Lam^ | P lam^]
            xs[k] = xp[k] + PW[..., n]
            Pk = Pk - PW[..., :n] @ Pk
            np.add(Pk, np.swapaxes(Pk, -1, -2), out=Ps[k])
            Ps[k] *= 0.5
        else:
            xs[k] = np.nan
            Ps[k] = np.nan
        if k > 0:
            AW = np.swapaxes(A[k], -1, -2) @ Wh  # [A^T Lam^ | A^T lam^]
            W = np.empty_like(W)
            np.matmul(AW[..., :n], A[k], out=W[..., :n])
            W[..., n] = AW[..., n]
    return xs, Ps


def chunk_index(n: int, core: int, margin: int) -> tuple[NDArray[np.intp], BoolArray, BoolArray]:
    """Cut ``n`` steps into chunks of ``core`` steps, each padded by ``margin`` on both sides.

    Returns
    -------
    idx : (C, L) int
        Step of each chunk position, clipped to ``[0, n)`` (``L = core + 2 margin``, or ``n``
        when the whole sequence fits in one chunk).
    real : (C, L) bool
        False at positions outside ``[0, n)`` (padding: identity transition, no measurement).
    keep : (C, L) bool
        The chunk's own ``core`` steps: each step of ``[0, n)`` is kept in exactly one chunk.
    """
    if n <= core + 2 * margin:
        ar = np.arange(n)[None]
        ones = np.ones((1, n), dtype=bool)
        return ar, ones, ones.copy()
    C = -(-n // core)
    start = np.arange(C)[:, None] * core - margin
    pos = start + np.arange(core + 2 * margin)[None]
    real = (pos >= 0) & (pos < n)
    keep = (pos >= start + margin) & (pos < start + margin + core) & real
    return np.clip(pos, 0, n - 1), real, keep
