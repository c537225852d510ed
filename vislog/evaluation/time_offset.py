"""Detect a time offset between estimate and truth time bases (``vislog report``'s warning).

An estimate table whose stamps are late or early against the truth (another clock, a
processing delay) matches the truth only after a shift. The shift is found as the minimum of
the association residual over candidate offsets: for each candidate ``s`` the median over the
frames of ``||p_est(t) - p_true(t + t_offset + s)||`` (truth positions interpolated linearly),
on a grid over ``±max_shift_s`` (step: one estimate frame period, or ``max_shift_s / 50`` when
coarser), refined around the best candidate on grids ten times finer until the step is under
a twentieth of the frame period. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["OffsetSuggestion", "suggest_time_offset"]

FloatArray = NDArray[np.float64]

#: At most this many estimate frames enter the search (evenly subsampled beyond it).
MAX_FRAMES = 4000
#: Coarse grid: steps over each side of the reach (one frame period when that is coarser).
COARSE_STEPS = 50


@dataclass(frozen=True, slots=True)
class OffsetSuggestion:
    """The best time offset found and the residuals that make it convincing.

    Attributes
    ----------
    t_offset_s : float
        The suggested ``--t-offset`` (s), added to the estimate times before matching.
    residual_m : float
        Median position residual at ``t_offset_s``, m.
    residual_given_m : float
        Median position residual at the offset given, m.
    frame_period_s : float
        Median estimate frame period, s (the search grid).
    """

    t_offset_s: float
    residual_m: float
    residual_given_m: float
    frame_period_s: float

    def is_better(self, t_offset_s: float, *, ratio: float = 0.5) -> bool:
        """Whether the suggestion differs from ``t_offset_s`` by more than one frame period and
        its residual is below ``ratio`` times the residual at ``t_offset_s``."""
        return bool(
            abs(self.t_offset_s - t_offset_s) > self.frame_period_s
            and self.residual_m < ratio * self.residual_given_m
        )


def _residuals(
    t_est: FloatArray, p_est: FloatArray, t_tru: FloatArray, p_tru: FloatArray, shifts: FloatArray
) -> FloatArray:
    """Median position residual (m) for each shift; inf where under half the frames overlap."""
    out = np.full(shifts.shape, np.inf)
    for i, s in enumerate(shifts):
        t = t_est + s
        inside = (t >= t_tru[0]) & (t <= t_tru[-1])
        if inside.sum() < max(8, t_est.size // 2):
            continue
        p = np.stack([np.interp(t[inside], t_tru, p_tru[:, k]) for k in range(3)], axis=1)
        out[i] = float(np.median(np.linalg.norm(p_est[inside] - p, axis=1)))
    return out


def suggest_time_offset(
    t_est_s: FloatArray,
    p_est: FloatArray,
    t_truth_s: FloatArray,
    p_truth: FloatArray,
    *,
    t_offset_s: float = 0.0,
    max_shift_s: float = 5.0,
) -> OffsetSuggestion | None:
    """The time offset that best aligns estimate positions with the truth's.

    Parameters
    ----------
    t_est_s : (F,) float64
        Estimate times, s (the estimate table's ``t_s``).
    p_est : (F, 3) float64
        Estimated body positions in the pad frame (NED), m; NaN rows (failed frames) are skipped.
    t_truth_s : (T,) float64
        Truth times, s, same time base as intended for the estimates.
    p_truth : (T, 3) float64
        True body positions in the pad frame (NED), m.
    t_offset_s : float
        The offset given (``--t-offset``), s; candidates are searched around it.
    max_shift_s : float
        Largest shift searched either side of ``t_offset_s``, s (limited to half the estimate
        span).

    Returns
    -------
    OffsetSuggestion or None
        None when there are too few valid frames (under 16) or truth samples to tell.
    """
    t_e = np.asarray(t_est_s, dtype=np.float64)
    p_e = np.asarray(p_est, dtype=np.float64)
    ok = np.isfinite(t_e) & np.all(np.isfinite(p_e), axis=1)
    t_t = np.asarray(t_truth_s, dtype=np.float64)
    p_t = np.asarray(p_truth, dtype=np.float64)
    ok_t = np.isfinite(t_t) & np.all(np.isfinite(p_t), axis=1)
    if ok.sum() < 16 or ok_t.sum() < 4:
        return None
    order = np.argsort(t_t[ok_t], kind="stable")
    t_t, p_t = t_t[ok_t][order], p_t[ok_t][order]
    t0 = t_t[0]  # a common origin: epoch stamps keep their resolution
    t_e, p_e, t_t = t_e[ok] - t0 + t_offset_s, p_e[ok], t_t - t0
    period = float(np.median(np.diff(np.sort(t_e))))
    step = max(1, t_e.size // MAX_FRAMES)  # a long table: every step-th frame is enough
    t_e, p_e = t_e[::step], p_e[::step]
    if not period > 0:
        return None
    span = float(t_e.max() - t_e.min())
    reach = min(max_shift_s, 0.5 * span)
    h = max(period, reach / COARSE_STEPS)  # the coarse grid's step
    grid = np.arange(-reach, reach + 0.5 * h, h)
    res = _residuals(t_e, p_e, t_t, p_t, grid)
    given = float(_residuals(t_e, p_e, t_t, p_t, np.zeros(1))[0])
    if not np.isfinite(res).any():
        return None
    j = int(np.argmin(res))
    while h > 0.05 * period:  # refine around the best: 21 points over ±h, step h / 10
        grid = grid[j] + np.linspace(-h, h, 21)
        res = _residuals(t_e, p_e, t_t, p_t, grid)
        j, h = int(np.argmin(res)), h / 10
    return OffsetSuggestion(
        t_offset_s=t_offset_s + float(grid[j]),
        residual_m=float(res[j]),
        residual_given_m=given,
        frame_period_s=period,
    )
