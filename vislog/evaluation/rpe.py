"""Relative pose error (RPE) over a frame or time delta, with evo's definitions (``evo_rpe``).

For estimated poses ``P_k = (R̂_k, p̂_k)`` and true poses ``Q_k = (R_k, p_k)`` (body in the pad
frame ``w``, NED, m) paired by index and sorted by time, and index pairs ``(i, j)``:

- relative motions ``Q_ij = Q_i⁻¹ Q_j`` and ``P_ij = P_i⁻¹ P_j``, i.e.
  ``R_ij = R_iᵀ R_j``, ``t_ij = R_iᵀ (p_j − p_i)`` (body frame ``b_i``);
- error ``E_ij = Q_ij⁻¹ P_ij``: translation part ``‖R_ijᵀ (t̂_ij − t_ij)‖`` (m) and rotation
  part ``∠(R_ijᵀ R̂_ij)`` (deg), evo's ``translation_part`` and ``rotation_angle_deg``.

Pairs (evo's ``filter_pairs_by_index``): with a frame delta ``Δ`` the poses ``0, Δ, 2Δ, …`` are
paired consecutively, ``(0, Δ), (Δ, 2Δ), …``; with ``all_pairs`` every ``(i, i + Δ)``. With a
time delta ``Δt`` (s; evo has no time unit) the chain starts at pose 0 and each pair ends at the
first pose at least ``Δt`` after its start (``t_j − t_i ≥ Δt``, to 1 ns); with ``all_pairs``
every pose starts a pair. The RPE is invariant to an ``se3`` or ``origin`` alignment of the
estimate, so it is computed without one. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.geometry.so3 import rotation_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Units of ``vislog report --rpe-unit``.
RPE_UNITS: tuple[str, ...] = ("frames", "s")


@dataclass(frozen=True, slots=True)
class RelativeErrors:
    """Per-pair relative pose errors.

    Attributes
    ----------
    i, j : (K,) int64
        Indices of the pair's first and last pose.
    trans_m : (K,) float64
        Translation part ``‖t(E_ij)‖``, m.
    rot_deg : (K,) float64
        Rotation part ``∠ R(E_ij)``, deg.
    """

    i: IntArray
    j: IntArray
    trans_m: FloatArray
    rot_deg: FloatArray


def rpe_pairs(t_s: ArrayLike, delta: float, unit: str, *, all_pairs: bool = False) -> IntArray:
    """Index pairs ``(K, 2)`` for a delta in ``frames`` (integer ≥ 1) or ``s`` (> 0).

    ``t_s`` is the ``(N,)`` sorted time of the poses, s (only used for ``unit="s"``).
    """
    t = np.asarray(t_s, dtype=np.float64)
    n = t.shape[0]
    if unit == "frames":
        d = int(delta)
        if d < 1 or d != delta:
            raise ValueError(f"a frame delta must be an integer >= 1, got {delta}")
        if all_pairs:
            i = np.arange(max(n - d, 0), dtype=np.int64)
            return np.column_stack([i, i + d])
        ids = np.arange(0, n, d, dtype=np.int64)
        return np.column_stack([ids[:-1], ids[1:]]) if ids.size > 1 else np.empty((0, 2), np.int64)
    if unit != "s":
        raise ValueError(f"unknown RPE unit {unit!r}; expected one of {RPE_UNITS}")
    if not delta > 0:
        raise ValueError(f"a time delta must be > 0 s, got {delta}")
    # First pose at least delta after each start (1 ns slack for float times).
    end = np.searchsorted(t, t + delta - 1e-9, side="left")
    if all_pairs:
        i = np.flatnonzero(end < n)
        return np.column_stack([i, end[i]]).astype(np.int64)
    pairs: list[tuple[int, int]] = []
    k = 0
    while n and end[k] < n:
        pairs.append((k, int(end[k])))
        k = int(end[k])
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def relative_pose_errors(
    p_est: ArrayLike,
    R_est: ArrayLike,
    p_true: ArrayLike,
    R_true: ArrayLike,
    pairs: ArrayLike,
) -> RelativeErrors:
    """Relative pose errors of index ``pairs`` (module docstring).

    Parameters
    ----------
    p_est, p_true : (N, 3) float
        Paired positions of the body in ``w``, m.
    R_est, R_true : (N, 3, 3) float
        Paired rotations ``R_w_b``.
    pairs : (K, 2) int
        From :func:`rpe_pairs`.
    """
    pe = np.asarray(p_est, dtype=np.float64)
    pt = np.asarray(p_true, dtype=np.float64)
    Re = np.asarray(R_est, dtype=np.float64)
    Rt = np.asarray(R_true, dtype=np.float64)
    ij = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    i, j = ij[:, 0], ij[:, 1]

    def rel(p: FloatArray, R: FloatArray) -> tuple[FloatArray, FloatArray]:
        Ri_T = np.swapaxes(R[i], -1, -2)
        return Ri_T @ R[j], np.einsum("kab,kb->ka", Ri_T, p[j] - p[i])

    Rq, tq = rel(pt, Rt)
    Rp, tp = rel(pe, Re)
    Rq_T = np.swapaxes(Rq, -1, -2)
    t_err = np.einsum("kab,kb->ka", Rq_T, tp - tq)
    R_err = Rq_T @ Rp
    rot = np.degrees(rotation_angle(R_err)) if ij.shape[0] else np.empty(0)
    return RelativeErrors(
        i=i.copy(), j=j.copy(), trans_m=np.linalg.norm(t_err, axis=-1), rot_deg=rot
    )
