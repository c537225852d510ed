"""Motion models of a flying vehicle, discretised exactly; shared by the smoother and the simulator.

A chain of ``n`` integrators driven by white noise of power spectral density ``q`` on its last
state (``n = 2``: constant velocity with white acceleration; ``n = 3``: constant acceleration with
white jerk) has, over a step ``dt``, the exact discrete transition and process noise
(Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking*, sec. 6.2-6.3)::

    F[i, j] = dt^(j-i) / (j-i)!                       (j >= i, else 0)
    Q[i, j] = q dt^(2n-1-i-j) / ((n-1-i)! (n-1-j)! (2n-1-i-j))

e.g. ``n = 2``: ``F = [[1, dt], [0, 1]]``, ``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``.
Three independent axes use ``kron(F, I3)`` and ``kron(Q, I3)`` (state ordered by derivative:
``[x (3), x' (3), ...]``).
"""

from __future__ import annotations

from math import factorial

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import hat

FloatArray = NDArray[np.float64]

__all__ = ["integrator_chain", "integrator_chain_3d", "right_jacobian_so3"]


def integrator_chain(dt: FloatArray | float, order: int) -> tuple[FloatArray, FloatArray]:
    """Exact discretisation of a white-noise-driven integrator chain (module docstring).

    Parameters
    ----------
    dt : float or (N,) array
        Time steps, s.
    order : int
        Number of integrators ``n`` (2: white acceleration, 3: white jerk).

    Returns
    -------
    F : (..., n, n) ndarray
        Transition matrix.
    Q0 : (..., n, n) ndarray
        Process noise for unit spectral density (multiply by ``q``, e.g. ``(m/s^3)^2/Hz``).
    """
    dt = np.asarray(dt, dtype=np.float64)
    n = int(order)
    F = np.zeros((*dt.shape, n, n))
    Q0 = np.empty((*dt.shape, n, n))
    for i in range(n):
        for j in range(n):
            if j >= i:
                F[..., i, j] = dt ** (j - i) / factorial(j - i) if j > i else 1.0
            e = 2 * n - 1 - i - j
            Q0[..., i, j] = dt**e / (factorial(n - 1 - i) * factorial(n - 1 - j) * e)
    return F, Q0


def integrator_chain_3d(dt: FloatArray | float, order: int) -> tuple[FloatArray, FloatArray]:
    """:func:`integrator_chain` for three independent axes: ``(..., 3n, 3n)`` ``F`` and ``Q0``."""
    dt = np.asarray(dt, dtype=np.float64)
    if dt.ndim == 1 and dt.size > 64:  # a log's steps: few distinct values (a constant rate)
        u, inv = np.unique(dt, return_inverse=True)
        if 4 * u.size < dt.size:
            kF, kQ = integrator_chain_3d(u[None], order)
            return kF[0, inv], kQ[0, inv]
    F, Q0 = integrator_chain(dt, order)
    lead, n = F.shape[:-2], order
    kF = np.zeros((*lead, n, 3, n, 3))
    kQ = np.zeros((*lead, n, 3, n, 3))
    for k in range(3):  # kron(F, I3): element (3i + k, 3j + k) is F[i, j]
        kF[..., :, k, :, k] = F
        kQ[..., :, k, :, k] = Q0
    return kF.reshape(*lead, 3 * n, 3 * n), kQ.reshape(*lead, 3 * n, 3 * n)


def right_jacobian_so3(phi: FloatArray) -> FloatArray:
    """Right Jacobian of SO(3): ``exp(phi + d) ~= exp(phi) exp(J_r(phi) d)``; ``(..., 3)``.

    ``J_r(phi) = I - (1 - cos t)/t^2 hat(phi) + (t - sin t)/t^3 hat(phi)^2`` with ``t = |phi|``
    (Chirikjian, *Stochastic Models, Information Theory, and Lie Groups* II, eq. 10.86).
    """
    phi = np.asarray(phi, dtype=np.float64)
    t2 = np.sum(phi * phi, axis=-1)[..., None, None]
    t = np.sqrt(t2)
    small = t2 < 1e-10
    safe = np.where(small, 1.0, t)
    a = np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    b = np.where(small, 1.0 / 6.0 - t2 / 120.0, (safe - np.sin(safe)) / (safe**3))
    W = hat(phi)
    return np.eye(3) - a * W + b * (W @ W)
