"""Time association of estimates with ground truth: nearest sample or interpolation.

Both methods mirror evo's ``--sync_method`` options (``nearest_time`` and ``interpolation``) and
its option names: the time offset is added to the *estimate* stamps,
``t = t_est + t_offset_s``, before matching.

- ``nearest``: each estimate frame is paired with the truth sample nearest in time, if it is at
  most ``t_max_diff_s`` away (evo's ``matching_time_indices``; several estimate frames may share
  one truth sample; ties go to the earlier sample).
- ``interp``: the truth is interpolated at each estimate time inside the truth's time span:
  linearly for positions and velocities, by SLERP for attitudes. Frames outside the span are
  left unmatched; ``t_max_diff_s`` is not used.

Stamps: when both sides carry integer ns (``t_est_ns``/``t_truth_ns``: a log's, a recording's
``header.stamp``, an estimate table's ``t_ns``), matching works on them relative to a common
origin, ``(t_ns - t0) * 1e-9``: exact at any magnitude. float64 seconds of an epoch stamp
(~1.7e9 s) resolve only ~0.2 us, so two conversions of one stamp (``t_ns / 1e9`` and
``t_ns * 1e-9``) may differ in the last bit and interpolation weights would carry that error.

numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.evaluation.series import PoseSeries
from vislog.geometry.so3 import slerp_wxyz

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
SyncMethod = Literal["nearest", "interp"]
SYNC_METHODS: tuple[str, ...] = ("nearest", "interp")

#: Slack (s) on time comparisons, for float round-off of stamps written as text.
_EPS_S = 1e-9


@dataclass(frozen=True, slots=True, kw_only=True)
class Association:
    """Which truth samples each matched estimate frame is compared with.

    The truth at matched frame ``k`` is ``(1 - frac[k]) * truth[idx_lo[k]] + frac[k] *
    truth[idx_hi[k]]`` (SLERP for attitudes); for ``nearest`` ``idx_lo == idx_hi`` and
    ``frac == 0``. Truth indices refer to the truth series as passed (not sorted).

    Attributes
    ----------
    method : {"nearest", "interp"}
    t_offset_s : float
        Offset added to the estimate stamps before matching, s.
    t_max_diff_s : float
        Tolerance of ``nearest``, s.
    idx_est : (M,) int64
        Matched estimate frames, ascending.
    idx_lo, idx_hi : (M,) int64
        Truth samples bracketing (or equal to) each matched frame.
    frac : (M,) float64
        Interpolation weight of ``idx_hi``, in ``[0, 1]``.
    t_match_s : (M,) float64
        Time at which the truth is taken: the estimate time plus the offset (``interp``) or the
        nearest truth stamp (``nearest``), s.
    dt_s : (M,) float64
        ``|t_est + t_offset - t_truth|`` to the nearest truth stamp, s.
    n_est, n_truth : int
        Sizes of the two inputs.
    """

    method: str
    t_offset_s: float
    t_max_diff_s: float
    idx_est: IntArray
    idx_lo: IntArray
    idx_hi: IntArray
    frac: FloatArray
    t_match_s: FloatArray
    dt_s: FloatArray
    n_est: int
    n_truth: int

    @property
    def n_matched(self) -> int:
        return int(self.idx_est.shape[0])


def associate(
    t_est_s: ArrayLike,
    t_truth_s: ArrayLike,
    *,
    method: str = "nearest",
    t_max_diff_s: float = 0.01,
    t_offset_s: float = 0.0,
    t_est_ns: ArrayLike | None = None,
    t_truth_ns: ArrayLike | None = None,
) -> Association:
    """Match estimate stamps with truth stamps.

    Parameters
    ----------
    t_est_s : (F,) float
        Estimate stamps, s (any order).
    t_truth_s : (T,) float
        Truth stamps, s (any order; NaN stamps never match).
    method : {"nearest", "interp"}
        See the module docstring.
    t_max_diff_s : float
        Largest ``|t_est + t_offset - t_truth|`` accepted by ``nearest``, s.
    t_offset_s : float
        Added to the estimate stamps, s.
    t_est_ns, t_truth_ns : (F,) and (T,) int64, optional
        The same stamps in integer ns; when both are given, matching uses them relative to
        their common origin (module docstring). ``t_match_s`` stays in the ``t_s`` time base.

    Returns
    -------
    Association
        Possibly empty (``n_matched == 0``); the caller decides whether that is an error.
    """
    if method not in SYNC_METHODS:
        raise ValueError(f"method must be one of {SYNC_METHODS}, got {method!r}")
    if not np.isfinite(t_max_diff_s) or t_max_diff_s < 0:
        raise ValueError(f"t_max_diff_s must be a finite number >= 0, got {t_max_diff_s}")
    te_abs = np.asarray(t_est_s, dtype=np.float64).ravel() + float(t_offset_s)
    tt_in = np.asarray(t_truth_s, dtype=np.float64).ravel()
    te, tt_key = _match_keys(te_abs, tt_in, t_est_ns, t_truth_ns, float(t_offset_s))
    finite = np.flatnonzero(np.isfinite(tt_in))
    order = finite[np.argsort(tt_key[finite], kind="stable")]
    tt = tt_key[order]
    n_t = tt.shape[0]
    empty_i = np.zeros(0, dtype=np.int64)
    if n_t == 0 or te.shape[0] == 0:
        return Association(
            method=method,
            t_offset_s=float(t_offset_s),
            t_max_diff_s=float(t_max_diff_s),
            idx_est=empty_i,
            idx_lo=empty_i,
            idx_hi=empty_i,
            frac=np.zeros(0),
            t_match_s=np.zeros(0),
            dt_s=np.zeros(0),
            n_est=int(te.shape[0]),
            n_truth=int(tt_in.shape[0]),
        )

    # Nearest truth stamp of every estimate stamp (ties -> earlier sample).
    j = np.searchsorted(tt, te, side="left")
    left = np.clip(j - 1, 0, n_t - 1)
    right = np.clip(j, 0, n_t - 1)
    d_left = np.abs(te - tt[left])
    d_right = np.abs(tt[right] - te)
    nearest = np.where(d_right < d_left, right, left)
    dt = np.abs(te - tt[nearest])

    if method == "nearest":
        ok = np.isfinite(te) & (dt <= t_max_diff_s + _EPS_S)
        idx_est = np.flatnonzero(ok)
        lo = hi = nearest[idx_est]
        frac = np.zeros(idx_est.shape[0])
        t_match = tt_in[order][lo]
    else:
        ok = np.isfinite(te) & (te >= tt[0] - _EPS_S) & (te <= tt[-1] + _EPS_S)
        idx_est = np.flatnonzero(ok)
        tq = te[idx_est]
        if n_t == 1:
            lo = hi = np.zeros(idx_est.shape[0], dtype=np.int64)
            frac = np.zeros(idx_est.shape[0])
        else:
            k = np.clip(np.searchsorted(tt, tq, side="right") - 1, 0, n_t - 2)
            lo, hi = k, k + 1
            span = tt[hi] - tt[lo]
            safe = np.where(span > 0, span, 1.0)
            frac = np.where(span > 0, np.clip((tq - tt[lo]) / safe, 0.0, 1.0), 0.0)
        t_match = te_abs[idx_est]
    return Association(
        method=method,
        t_offset_s=float(t_offset_s),
        t_max_diff_s=float(t_max_diff_s),
        idx_est=idx_est.astype(np.int64),
        idx_lo=order[lo].astype(np.int64),
        idx_hi=order[hi].astype(np.int64),
        frac=np.asarray(frac, dtype=np.float64),
        t_match_s=np.asarray(t_match, dtype=np.float64),
        dt_s=dt[idx_est],
        n_est=int(te.shape[0]),
        n_truth=int(tt_in.shape[0]),
    )


def _match_keys(
    te_abs: FloatArray,
    tt_abs: FloatArray,
    t_est_ns: ArrayLike | None,
    t_truth_ns: ArrayLike | None,
    t_offset_s: float,
) -> tuple[FloatArray, FloatArray]:
    """The stamps matching compares: ``(t_est + offset, t_truth)`` in s, relative to the
    smallest integer stamp of either side when both have ns (module docstring), else as given."""
    if t_est_ns is None or t_truth_ns is None:
        return te_abs, tt_abs
    e = np.asarray(t_est_ns, dtype=np.int64).ravel()
    t = np.asarray(t_truth_ns, dtype=np.int64).ravel()
    if e.shape != te_abs.shape or t.shape != tt_abs.shape:
        raise ValueError("t_est_ns/t_truth_ns must match t_est_s/t_truth_s in length")
    if e.size == 0 or t.size == 0:
        return te_abs, tt_abs
    t0 = min(int(e.min()), int(t.min()))
    te = (e - t0).astype(np.float64) * 1e-9 + t_offset_s
    tt = (t - t0).astype(np.float64) * 1e-9
    # NaN stamps stay NaN (never matched), as in the float time base.
    return np.where(np.isfinite(te_abs), te, np.nan), np.where(np.isfinite(tt_abs), tt, np.nan)


def _lerp(a: FloatArray | None, assoc: Association) -> FloatArray | None:
    if a is None:
        return None
    f = assoc.frac.reshape((-1,) + (1,) * (a.ndim - 1))
    out: FloatArray = (1.0 - f) * a[assoc.idx_lo] + f * a[assoc.idx_hi]
    return out


def truth_at(truth: PoseSeries, assoc: Association) -> PoseSeries:
    """The truth at the matched estimate frames, ``(M,)`` rows in the order of ``assoc.idx_est``.

    Positions and velocities are interpolated linearly, attitudes by SLERP
    (``slerp(q_lo, q_hi, frac)``, shortest arc); for ``nearest`` this is the nearest sample.
    ``t_s`` of the result is ``assoc.t_match_s``.
    """
    q_lo = truth.q_w_b[assoc.idx_lo]
    q_hi = truth.q_w_b[assoc.idx_hi]
    q_lo = q_lo / np.linalg.norm(q_lo, axis=-1, keepdims=True)
    q_hi = q_hi / np.linalg.norm(q_hi, axis=-1, keepdims=True)
    q = slerp_wxyz(q_lo, q_hi, assoc.frac) if q_lo.shape[0] else q_lo
    p = _lerp(truth.p_w_b, assoc)
    assert p is not None
    return PoseSeries(
        t_s=assoc.t_match_s,
        p_w_b=p,
        q_w_b=q,
        v_b=_lerp(truth.v_b, assoc),
        omega_b=_lerp(truth.omega_b, assoc),
        frame=None if truth.frame is None else truth.frame[assoc.idx_lo],
    )
