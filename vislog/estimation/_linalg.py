"""Small batched linear-algebra kernels shared by the estimators (numpy only).

Everything works on stacks: ``(F, ...)``. The kernels avoid per-matrix LAPACK dispatch where a
closed form or a few stacked matrix products do the job (see ``docs/performance.md``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_F = TypeVar("_F", bound=Callable[..., Any])


def quiet(func: _F) -> _F:
    """Run ``func`` with numpy's floating-point warnings off: NaN frames are data here."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return func(*args, **kwargs)

    return cast(_F, wrapper)


# A fixed start vector for inverse iteration with no zero component (any generic vector works).
_START9 = np.array([0.31, -0.52, 0.27, 0.44, 0.36, -0.21, -0.29, 0.18, 0.25])
_START9_B = np.array([-0.12, 0.33, 0.41, -0.37, 0.22, 0.29, 0.35, -0.27, 0.11])


def hartley_normalization(
    xy: FloatArray, w: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Hartley's similarity that centres masked points and scales their mean distance to sqrt(2).

    Parameters
    ----------
    xy : (F, N, 2)
        Points (normalized image coordinates); masked entries may hold anything finite.
    w : (F, N)
        Weights, 1.0 for valid points and 0.0 for masked ones.

    Returns
    -------
    xy_n : (F, N, 2)
        Normalized points ``k (xy - c)``.
    c : (F, 2)
        Centroids.
    k : (F,)
        Scales.
    """
    n = np.maximum(w.sum(axis=1), 1.0)
    c = np.einsum("fn,fnk->fk", w, xy) / n[:, None]
    dx = xy - c[:, None, :]
    dist = np.hypot(dx[..., 0], dx[..., 1])
    mean = (w * dist).sum(axis=1) / n
    k = np.sqrt(2.0) / np.where(mean > 1e-300, mean, 1.0)
    return dx * k[:, None, None], c, k


def similarity_matrix(c: FloatArray, k: FloatArray) -> FloatArray:
    """``T`` with ``T @ (x, y, 1) = (k (x - cx), k (y - cy), 1)``; ``(F, 3, 3)``."""
    F = c.shape[0]
    T = np.zeros((F, 3, 3))
    T[:, 0, 0] = k
    T[:, 1, 1] = k
    T[:, 0, 2] = -k * c[:, 0]
    T[:, 1, 2] = -k * c[:, 1]
    T[:, 2, 2] = 1.0
    return T


def similarity_inverse(c: FloatArray, k: FloatArray) -> FloatArray:
    """Inverse of :func:`similarity_matrix`; ``(F, 3, 3)``."""
    F = c.shape[0]
    Ti = np.zeros((F, 3, 3))
    Ti[:, 0, 0] = 1.0 / k
    Ti[:, 1, 1] = 1.0 / k
    Ti[:, 0, 2] = c[:, 0]
    Ti[:, 1, 2] = c[:, 1]
    Ti[:, 2, 2] = 1.0
    return Ti


def cross_rows(a: FloatArray, b: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
    """The two independent rows of ``hat((a, b, 1)) M (x, y, 1)`` as coefficients of vec(M).

    ``vec`` is row-major (``M.reshape(9)``). Row 0 is ``-(Mq)_2 + b (Mq)_3`` and row 1 is
    ``(Mq)_1 - a (Mq)_3`` with ``q = (x, y, 1)``. Shapes ``(F, N)`` in, ``(F, N, 2, 9)`` out.
    """
    F, N = x.shape
    C = np.zeros((F, N, 2, 9))
    one = 1.0
    # row 0: [0 0 0 | -q | b q]
    C[..., 0, 3] = -x
    C[..., 0, 4] = -y
    C[..., 0, 5] = -one
    C[..., 0, 6] = b * x
    C[..., 0, 7] = b * y
    C[..., 0, 8] = b
    # row 1: [q | 0 0 0 | -a q]
    C[..., 1, 0] = x
    C[..., 1, 1] = y
    C[..., 1, 2] = one
    C[..., 1, 6] = -a * x
    C[..., 1, 7] = -a * y
    C[..., 1, 8] = -a
    return C


def smallest_eigvecs(
    M: FloatArray, iterations: int = 3
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Smallest and (estimated) second-smallest eigenpairs of symmetric PSD ``(F, 9, 9)`` stacks.

    Inverse iteration on ``M / tr(M) + 1e-12 I`` with one batched inverse and stacked
    mat-vecs; the second eigenvalue is a Rayleigh quotient after deflated inverse iteration
    (an upper bound that converges quickly when the gap to the third eigenvalue is large,
    which is the degenerate case it is used to detect).

    Returns
    -------
    v1 : (F, 9)
        Unit eigenvector of the smallest eigenvalue.
    lam1, lam2 : (F,)
        Smallest and second-smallest eigenvalues of ``M / tr(M)``.
    """
    tr = np.trace(M, axis1=1, axis2=2)
    Mn = M / np.where(tr > 0, tr, 1.0)[:, None, None]
    Minv = np.linalg.inv(Mn + 1e-12 * np.eye(9))
    v = np.broadcast_to(_START9, (M.shape[0], 9))
    for _ in range(iterations):
        v = np.einsum("fij,fj->fi", Minv, v)
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    u = np.broadcast_to(_START9_B, (M.shape[0], 9)).copy()
    for _ in range(iterations + 1):
        u = u - np.sum(u * v, axis=1, keepdims=True) * v
        u = np.einsum("fij,fj->fi", Minv, u)
        u = u - np.sum(u * v, axis=1, keepdims=True) * v
        u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    lam1 = np.einsum("fi,fij,fj->f", v, Mn, v)
    lam2 = np.einsum("fi,fij,fj->f", u, Mn, u)
    return v, lam1, lam2


def sym_eig3(S: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Eigen-decomposition of symmetric ``(F, 3, 3)`` stacks, ascending (wraps ``eigh``)."""
    w, V = np.linalg.eigh(S)
    return w, V


def safe_sqrt(a: FloatArray) -> FloatArray:
    return np.sqrt(np.maximum(a, 0.0))
