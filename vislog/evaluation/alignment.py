"""Trajectory alignment for absolute pose errors: origin, SE(3) and Sim(3) (Umeyama).

``vislog report`` judges a landing estimator relative to the pad, *without* alignment (see
:mod:`vislog.evaluation.metrics`); these alignments are for comparisons with odometry tools
(evo's ``evo_ape -a`` / ``-as`` / ``--align_origin``). They use the same definitions as evo
(``evo.core.geometry.umeyama_alignment``, ``PoseTrajectory3D.align`` and ``align_origin``):

- ``se3`` / ``sim3``: the transform ``(s, R, t)`` minimising ``Σ‖p_i − (s R p̂_i + t)‖²`` over
  the positions only (Umeyama 1991, eqs. 40–42; ``s = 1`` for ``se3``), applied to the whole
  estimated pose: ``p̂' = s R p̂ + t``, ``R̂' = R R̂``;
- ``origin``: the rigid transform that puts the first estimated pose on the first true pose,
  ``T = T_0 T̂_0⁻¹``, applied as ``T̂' = T T̂``.

Frames: positions and rotations are of the body in the pad frame ``w`` (NED, m); the alignment
transform maps the estimate's ``w`` onto the truth's. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.errors import InputError

FloatArray = NDArray[np.float64]

#: Below this ratio of the centred positions' singular values an alignment is ill-posed.
COLLINEAR_RATIO = 1e-3

#: Choices of ``vislog report --align``.
ALIGN_CHOICES: tuple[str, ...] = ("none", "origin", "se3", "sim3")


@dataclass(frozen=True, slots=True)
class Alignment:
    """A similarity transform ``x ↦ s R x + t`` from the estimate's ``w`` to the truth's.

    Attributes
    ----------
    method : str
        One of :data:`ALIGN_CHOICES`.
    R : (3, 3) float64
        Rotation.
    t : (3,) float64
        Translation, m.
    s : float
        Scale (1 except for ``sim3``).
    n : int
        Number of pose pairs used.
    well_posed : bool
        False for ``se3``/``sim3`` when the true positions are (nearly) collinear (second
        singular value of the centred positions below :data:`COLLINEAR_RATIO` of the first):
        the rotation about that line is then not determined by the positions.
    """

    method: str
    R: FloatArray
    t: FloatArray
    s: float
    n: int
    well_posed: bool = True

    def apply(self, p_w_b: ArrayLike, R_w_b: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Aligned ``(N, 3)`` positions ``s R p + t`` and ``(N, 3, 3)`` rotations ``R R_w_b``."""
        p = np.asarray(p_w_b, dtype=np.float64)
        Rw = np.asarray(R_w_b, dtype=np.float64)
        p_out: FloatArray = self.s * (p @ self.R.T) + self.t
        R_out: FloatArray = np.einsum("ij,njk->nik", self.R, Rw)
        return p_out, R_out

    def summary(self) -> dict[str, object]:
        """JSON-ready: ``method, n, scale, rotation_deg, translation_m, R, t``."""
        c = float(np.clip((np.trace(self.R) - 1.0) / 2.0, -1.0, 1.0))
        return {
            "method": self.method,
            "n": self.n,
            "scale": self.s,
            "rotation_deg": float(np.degrees(np.arccos(c))),
            "translation_m": float(np.linalg.norm(self.t)),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "well_posed": self.well_posed,
        }


def umeyama(
    x: ArrayLike, y: ArrayLike, *, with_scale: bool
) -> tuple[FloatArray, FloatArray, float]:
    """Least-squares similarity ``y ≈ s R x + t`` (Umeyama 1991, eqs. 40–42).

    Parameters
    ----------
    x, y : (N, 3) float
        Corresponding points (estimate, truth), N ≥ 3 not all collinear for a unique rotation.
    with_scale : bool
        Estimate ``s`` (Sim(3)); else ``s = 1`` (SE(3)).

    Returns
    -------
    R : (3, 3), t : (3,), s : float
        With ``det R = +1`` (the reflection case is corrected as in eq. 43).

    Raises
    ------
    InputError
        With fewer than 2 points, or all estimate points equal when ``with_scale``.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = x.shape[0]
    if n < 2 or y.shape != x.shape:
        raise InputError(f"alignment needs at least 2 matched poses with a valid pose, got {n}")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mx, y - my
    sigma_x = float(np.sum(xc * xc)) / n
    cov = (yc.T @ xc) / n
    U, d, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    if with_scale:
        if sigma_x <= 0.0:
            raise InputError("sim3 alignment: every estimated position is the same point")
        s = float(np.trace(np.diag(d) @ S) / sigma_x)
    else:
        s = 1.0
    t = my - s * (R @ mx)
    return R, t, s


def align(
    method: str,
    p_est: ArrayLike,
    R_est: ArrayLike,
    p_true: ArrayLike,
    R_true: ArrayLike,
) -> Alignment:
    """The alignment ``method`` of the estimate onto the truth (module docstring).

    Parameters
    ----------
    method : str
        ``none`` (identity), ``origin``, ``se3`` or ``sim3``.
    p_est, p_true : (N, 3) float
        Paired positions of the body in ``w``, m, in time order (``origin`` uses row 0).
    R_est, R_true : (N, 3, 3) float
        Paired rotations ``R_w_b``.
    """
    p_e = np.asarray(p_est, dtype=np.float64)
    p_t = np.asarray(p_true, dtype=np.float64)
    n = int(p_e.shape[0])
    if method == "none":
        return Alignment(method, np.eye(3), np.zeros(3), 1.0, n)
    if method == "origin":
        if n < 1:
            raise InputError("origin alignment needs at least 1 matched pose with a valid pose")
        R0 = np.asarray(R_true, dtype=np.float64)[0]
        Re0 = np.asarray(R_est, dtype=np.float64)[0]
        R = R0 @ Re0.T
        return Alignment(method, R, p_t[0] - R @ p_e[0], 1.0, n)
    if method in ("se3", "sim3"):
        R, t, s = umeyama(p_e, p_t, with_scale=method == "sim3")
        sv = np.linalg.svd(p_t - p_t.mean(axis=0), compute_uv=False)
        well_posed = bool(sv[0] > 0 and sv[1] > COLLINEAR_RATIO * sv[0])
        return Alignment(method, R, t, s, n, well_posed)
    raise ValueError(f"unknown alignment {method!r}; expected one of {ALIGN_CHOICES}")
