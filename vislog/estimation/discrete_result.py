"""The discrete estimator's result types (paper §3.1, §3.3), below both of its stages.

:class:`HomographyEstimate` is what :func:`~vislog.estimation.discrete.estimate_homography`
returns; :class:`DiscreteEstimate` what :func:`~vislog.estimation.discrete.estimate_pose_linear`
returns and :func:`~vislog.estimation.refine.refine_pose` refines. Both stages import them from
here, so neither needs the other's module for its types.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.estimation.status import StatusResult

__all__ = ["DiscreteEstimate", "HomographyEstimate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class HomographyEstimate(StatusResult):
    """Result of :func:`estimate_homography`; arrays over frames ``F``.

    Unpacks as ``A, status, eig_ratio = estimate_homography(...)``.

    Attributes
    ----------
    A : (F, 3, 3)
        ``A`` of paper eq. (4), up to the normalization: scaled so ``σ2(A) = 1`` and signed so
        ``sum_j x0_j^T A x_j > 0``; NaN where ``status`` is not OK.
    status : (F,) int8
        :class:`~vislog.estimation.status.Status` codes (``OK``, ``TOO_FEW_POINTS``,
        ``NONFINITE``, ``DEGENERATE``).
    eig_ratio : (F,)
        ``λ1 / λ2``, the two smallest eigenvalues of the normalized DLT normal matrix (its
        3×3 Schur complement): 0 for exact data, near 1 when the solution is not distinguished
        from the next direction (degenerate above :data:`~vislog.estimation.discrete.GAP_TOL`); NaN for frames that never
        reached the solver. The output table's ``pose_cond`` column.
    """

    A: FloatArray
    status: NDArray[np.int8]
    eig_ratio: FloatArray

    def __iter__(self) -> Iterator[FloatArray | NDArray[np.int8]]:
        return iter((self.A, self.status, self.eig_ratio))


@dataclass(frozen=True, slots=True, kw_only=True)
class DiscreteEstimate(StatusResult):
    """Batched result of the discrete planar estimator; arrays over frames ``F``.

    Attributes
    ----------
    status : (F,) int8
        :class:`~vislog.estimation.status.Status` codes; ``.ok`` and ``.reason()`` read them.
    A : (F, 3, 3)
        Normalized planar essential matrix of paper eq. (4) (``σ2 = 1``, positive depth).
    R : (F, 3, 3)
        ``R_c0_c``, rotation of the current camera in the reference camera frame.
    p : (F, 3)
        ``p_c0_c``, position of the current camera in ``c0``, m.
    n : (F, 3)
        Unit pad normal in the current camera frame (NaN at the reference pose, linear case).
    d : (F,)
        Distance of the current camera to the pad plane, m (Proposition 5: ``d0 / det A``).
    R_all, p_all, n_all : (F, 2, 3, 3), (F, 2, 3), (F, 2, 3)
        The two positive-depth candidates (``p`` metric, m), before disambiguation.
    choice : (F,) int64
        Index (0 or 1) of the chosen candidate.
    score, runner_up_score : (F,)
        Disambiguation scores ``||n_k - R_k^T n_c0||`` (§3.3) of the chosen and the other
        candidate.
    eig_ratio : (F,)
        ``λ1 / λ2`` of the DLT (see :class:`HomographyEstimate`): 0 is ideal, near 1 is
        degenerate; NaN for frames that never reached the solver.
    iterations : (F,) int64
        Gauss-Newton iterations of the refinement (0 for the linear estimate).
    """

    status: NDArray[np.int8]
    A: FloatArray
    R: FloatArray
    p: FloatArray
    n: FloatArray
    d: FloatArray
    R_all: FloatArray
    p_all: FloatArray
    n_all: FloatArray
    choice: NDArray[np.int64]
    score: FloatArray
    runner_up_score: FloatArray
    eig_ratio: FloatArray
    iterations: NDArray[np.int64]
