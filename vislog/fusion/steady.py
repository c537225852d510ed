"""Steady-state smoothing of one axis of the angular model: how much of the driven state's
change the smoothed means keep (:func:`~vislog.fusion.weights.process_weights`).

One axis of the smoother's angular model (:mod:`vislog.fusion.motion`): the integrator chain
of ``order`` states (3: ``[theta, omega, omega_dot]``, white jerk; 2: ``[theta, omega]``,
white angular acceleration) driven by white noise of density ``q`` on its last state, with
the first two states measured at every step with variances ``r_theta``, ``r_omega``. Over a
long stationary stretch the filter and the smoother reach a steady state. There the change
over one step of the driven state ``x_d`` (``omega_dot``, or ``omega`` with ``order=2``) has
variance ``q dt`` (the model), split between the smoothed means and their error::

    q dt = E[(x^_d,k - x^_d,k-1)^2] + Var(x_d,k - x_d,k-1 | all data)

:func:`mean_change_fraction` returns the first part over ``q dt``: the fraction of the
driven state's change the smoothed means keep. With ``dt`` as the unit of time (state ``i``
scaled by ``sqrt(q dt^(2 order - 1 - 2 i))``) it depends only on the two dimensionless
measurement variances ``a = r_theta / (q dt^(2 order - 1))`` and
``b = r_omega / (q dt^(2 order - 3))``.

The filter's steady state (the discrete algebraic Riccati equation of the predicted
covariance) is solved by the structure-preserving doubling algorithm (Chu, Fan, Lin & Wang,
"Structure-preserving algorithms for periodic discrete-time algebraic Riccati equations",
Int. J. Control 77(8), 2004; at most 40 doublings, 2^40 steps of the recursion, until the
solution no longer changes), the smoother's
(the RTS recursion's fixed point ``P_s = P_f + G (P_s - P_p) G^T``) as a Stein equation by
Kronecker vectorization, and the lag-one smoothed covariance is ``G P_s`` (Saerkkae,
*Bayesian Filtering and Smoothing*, 2013, eq. 12.5 and sec. 8.2). The values are
tabulated on a grid of ``log10 a, log10 b`` (:func:`mean_change_table`) and read by
bilinear interpolation (clamped at the grid's edges, where the fraction no longer changes);
only the nodes a log's values fall between are computed, once per process.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.motion import integrator_chain

FloatArray = NDArray[np.float64]

__all__ = ["mean_change_fraction", "mean_change_table"]

#: Grid of the table: ``log10 a`` and ``log10 b`` (:func:`mean_change_table`).
LOG_A = np.arange(-4.0, 14.01, 0.25)
LOG_B = np.arange(-6.0, 10.01, 0.25)


def steady_mean_change(a: FloatArray, b: FloatArray, order: int) -> FloatArray:
    """The steady-state fraction (module docstring) for each pair ``a, b`` ``(N,)``, exactly.

    Parameters
    ----------
    a, b : (N,) float
        Dimensionless variances of the measured angle and rate (> 0).
    order : int
        3 (constant angular acceleration) or 2 (rates as a random walk).

    Returns
    -------
    (N,) ndarray
        ``E[(x^_d,k - x^_d,k-1)^2] / (q dt)``, in ``(0, 1)``.
    """
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    N, n = a.size, int(order)
    F, Q = integrator_chain(1.0, n)
    H = np.zeros((2, n))
    H[0, 0] = H[1, 1] = 1.0
    R_inv = np.zeros((N, 2, 2))
    R_inv[:, 0, 0], R_inv[:, 1, 1] = 1.0 / a, 1.0 / b
    # Doubling for X = F X F^T - F X H^T (H X H^T + R)^-1 H X F^T + Q (the predicted P):
    # the control-form DARE with A = F^T, B = H^T.
    Ak = np.tile(F.T, (N, 1, 1))
    Gk = H.T @ R_inv @ H
    Hk = np.tile(Q, (N, 1, 1))
    eye = np.eye(n)
    for _ in range(40):
        W = np.linalg.inv(eye + Gk @ Hk)
        AW = Ak @ W
        AkT = np.swapaxes(Ak, -1, -2)
        Gk, Hn = Gk + AW @ Gk @ AkT, Hk + AkT @ Hk @ W @ Ak
        Hn = 0.5 * (Hn + np.swapaxes(Hn, -1, -2))
        Ak = AW @ Ak
        done = np.max(np.abs(Hn - Hk) / np.abs(Hn).max(axis=(1, 2))[:, None, None]) < 1e-14
        Hk = Hn
        if done:  # converged (quadratically): every system's change below rounding
            break
    Pp = Hk
    S = Pp[:, :2, :2] + np.linalg.inv(R_inv)
    Pf = Pp - Pp[:, :, :2] @ np.linalg.inv(S) @ Pp[:, :2, :]
    G = Pf @ F.T @ np.linalg.inv(Pp)
    C = Pf - G @ Pp @ np.swapaxes(G, -1, -2)
    M = np.eye(n * n) - np.einsum("nij,nkl->nikjl", G, G).reshape(N, n * n, n * n)
    Ps = np.linalg.solve(M, C.reshape(N, n * n, 1)).reshape(N, n, n)
    var = 2.0 * Ps[:, -1, -1] - 2.0 * (G @ Ps)[:, -1, -1]
    out: FloatArray = np.clip(1.0 - var, 1e-6, 1.0)
    return out


_TABLES: dict[int, FloatArray] = {}


def mean_change_table(order: int, nodes: NDArray[np.intp] | None = None) -> FloatArray:
    """:func:`steady_mean_change` on the grid ``LOG_A x LOG_B`` ``(len(LOG_A), len(LOG_B))``
    of ``order``, computed where first needed and kept (NaN where not yet): at the flat
    indices ``nodes``, or everywhere when None (about 0.2 s)."""
    table = _TABLES.setdefault(int(order), np.full((len(LOG_A), len(LOG_B)), np.nan))
    flat = table.reshape(-1)
    want = np.arange(flat.size) if nodes is None else np.unique(nodes)
    todo = want[np.isnan(flat[want])]
    if todo.size:
        ia, ib = np.divmod(todo, len(LOG_B))
        flat[todo] = steady_mean_change(10.0 ** LOG_A[ia], 10.0 ** LOG_B[ib], int(order))
    return table


def mean_change_fraction(a: FloatArray, b: FloatArray, order: int) -> FloatArray:
    """:func:`steady_mean_change` of ``a, b`` (any equal shapes) from the table, by bilinear
    interpolation in ``log10 a, log10 b`` (clamped to the grid; NaN or infinite values, a
    measurement that is missing, count as the grid's largest). Only the grid nodes around
    the values asked are computed (:func:`mean_change_table`)."""
    big_a, big_b = 10.0 ** LOG_A[-1], 10.0 ** LOG_B[-1]
    a = np.where(np.isfinite(a) & (a > 0), a, big_a)
    b = np.where(np.isfinite(b) & (b > 0), b, big_b)
    ua = (np.clip(np.log10(a), LOG_A[0], LOG_A[-1]) - LOG_A[0]) / (LOG_A[1] - LOG_A[0])
    ub = (np.clip(np.log10(b), LOG_B[0], LOG_B[-1]) - LOG_B[0]) / (LOG_B[1] - LOG_B[0])
    i = np.minimum(ua.astype(np.intp), len(LOG_A) - 2)
    j = np.minimum(ub.astype(np.intp), len(LOG_B) - 2)
    nb = len(LOG_B)
    corners = (i * nb + j).ravel()
    table = mean_change_table(int(order), np.concatenate([corners, corners + 1, corners + nb,
                                                          corners + nb + 1]))  # fmt: skip
    fa, fb = ua - i, ub - j
    out: FloatArray = (
        table[i, j] * (1 - fa) * (1 - fb)
        + table[i + 1, j] * fa * (1 - fb)
        + table[i, j + 1] * (1 - fa) * fb
        + table[i + 1, j + 1] * fa * fb
    )
    return out
