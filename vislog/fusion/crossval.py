"""The angular process noise of the smoother's second attitude pass, chosen by cross-validation.

The maximum-likelihood density of each fit window (:meth:`vislog.fusion.problem._Problem.fit`)
and the Student-t weights on it (:func:`vislog.fusion.weights.process_weights`) are
estimates of the motion's statistics; what a user wants is the smoothed state nearest the
truth. Leave-one-out cross-validation measures that on the log itself: each measurement is
predicted from all the others (:func:`vislog.fusion.gating.loo_errors`, exact for the linear
smoother, from one smoothing), and the squared prediction errors, averaged, estimate the
state's error plus the measurement noise, whatever the true motion (Wahba, *Spline Models for
Observational Data*, SIAM 1990, ch. 4: cross-validation for the smoothing parameter of a
spline, of which the RTS smoother of an integrator chain is the state-space form).

:func:`cross_validated` first keeps the candidate weights of the lowest score (one smoothing
each), then moves the kept density by factors of 2 (:data:`LEVEL_STEP`) up, or else down, as
long as the score falls, at most :data:`LEVEL_STEPS` times: a coordinate search of the
score over the weights and the density's level. The level scales the whole log's density
alike (the windows' ratios and the weights' shape are kept). A long log is scored on windows
spread over it (:data:`CV_FRAMES`), and smoothed whole once, at the density kept.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.gating import loo_terms
from vislog.fusion.problem import Pieces, _Problem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["CV_FRAMES", "CV_MARGIN", "CV_WINDOW", "CV_WINDOWS", "LEVEL_STEP", "LEVEL_STEPS",
           "SE_RULE", "cross_validated"]  # fmt: skip

#: Factor between the density levels tried (:func:`cross_validated`).
LEVEL_STEP = 2.0
#: Most steps of the level in one direction: the level stays within ``LEVEL_STEP ** +-2``.
LEVEL_STEPS = 2
#: Logs of at most this many frames are scored whole; longer ones on :data:`CV_WINDOWS`
#: windows of :data:`CV_WINDOW` frames spread over the log, each smoothed with
#: :data:`CV_MARGIN` more frames on each side (the smoother's memory fades within a few
#: seconds), so that the search costs the same whatever the log's length.
CV_FRAMES = 4096
#: A candidate replaces the one kept only where its score is lower by more than this many
#: standard errors of the paired per-frame difference (the "one-standard-error rule" of
#: cross-validation, Breiman, Friedman, Olshen & Stone, *Classification and Regression
#: Trees*, 1984, sec. 3.4.3): the fitted density and the first candidate stand unless the
#: data clearly say otherwise.
SE_RULE = 1.0
CV_WINDOWS = 12
CV_WINDOW = 256
CV_MARGIN = 64

Chunks = tuple[NDArray[np.intp], BoolArray, BoolArray] | Pieces


def _windows(F: int) -> list[tuple[int, int, int, int]]:
    """``(lo, hi, keep_lo, keep_hi)`` of the scored windows (frames ``lo:hi`` smoothed,
    ``keep_lo:keep_hi`` of them scored); one, the whole log, up to :data:`CV_FRAMES` frames."""
    if F <= CV_FRAMES:
        return [(0, F, 0, F)]
    starts = np.linspace(CV_MARGIN, F - CV_WINDOW - CV_MARGIN, CV_WINDOWS).astype(np.intp)
    return [(int(a) - CV_MARGIN, int(a) + CV_WINDOW + CV_MARGIN, CV_MARGIN, CV_MARGIN + CV_WINDOW)
            for a in starts]  # fmt: skip


def _sub(prob: _Problem, lo: int, hi: int) -> _Problem:
    """Frames ``lo:hi`` of ``prob`` as a problem of their own (its prior at frame ``lo``)."""
    sl = slice(lo, hi)
    return dataclasses.replace(prob, E=prob.E[sl], J=prob.J[sl], dt=prob.dt[sl], c=prob.c[sl],
                               z=prob.z[sl], R=prob.R[sl], valid=prob.valid[sl])  # fmt: skip


class _Scorer:
    """Smooths ``prob`` (or its windows, :func:`_windows`) at a process noise and scores it."""

    def __init__(self, prob: _Problem, chunks: Chunks, exclude: BoolArray,
                 blocks: tuple[int, ...] | None) -> None:  # fmt: skip
        F = prob.dt.shape[0]
        self.wins = _windows(F)
        self.whole = len(self.wins) == 1
        self.prob, self.chunks, self.exclude, self.blocks = prob, chunks, exclude, blocks
        self.subs = [prob] if self.whole else [_sub(prob, lo, hi) for lo, hi, _, _ in self.wins]
        keep = np.concatenate([np.arange(lo + a, lo + b) for lo, _, a, b in self.wins])
        # What the scores read (z, R, valid) of the scored frames, in the order solve gives them
        self.scored = dataclasses.replace(prob, z=prob.z[keep], R=prob.R[keep],
                                          valid=prob.valid[keep])  # fmt: skip
        self.ex_scored = exclude[keep]

    def solve(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The scored frames' ``x, P`` at ``q`` ``(F,)`` (the whole log's when it is scored whole)."""
        if self.whole:
            return self.prob.solve(q, self.chunks, self.exclude)
        xs, Ps = [], []
        for sub, (lo, hi, a, b) in zip(self.subs, self.wins, strict=True):
            x, P = sub.solve(q[lo:hi], self.chunks, self.exclude[lo:hi])
            xs.append(x[a:b])
            Ps.append(P[a:b])
        return np.concatenate(xs), np.concatenate(Ps)

    def better(
        self, sol: tuple[FloatArray, FloatArray], than: tuple[FloatArray, FloatArray]
    ) -> bool:
        """Whether ``sol``'s score (:func:`~vislog.fusion.gating.loo_terms`) is lower than
        ``than``'s by more than :data:`SE_RULE` standard errors of their paired per-frame
        difference."""
        t = loo_terms(self.scored, [than, sol], self.ex_scored, self.blocks)
        d = (t[1] - t[0]) * t.shape[1]  # per frame, in units of the mean term
        return bool(np.mean(d) < -SE_RULE * np.std(d) / np.sqrt(d.size))


def cross_validated(
    prob: _Problem, q: FloatArray, cands: list[FloatArray], chunks: Chunks, exclude: BoolArray,
    blocks: tuple[int, ...] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, int, float]:  # fmt: skip
    """Smooth ``prob`` at the process noise ``q * c * level`` of the lowest leave-one-out score.

    Parameters
    ----------
    prob : _Problem
        The linear problem (``F`` frames).
    q : (F,) float
        Process noise density per step (the fitted one).
    cands : list of (F,) float
        Candidate factors on ``q`` (the process weights), at least one.
    chunks
        As :meth:`_Problem.solve`.
    exclude : (F, B) bool
        Measurements left out (the gate's).
    blocks : tuple of int, optional
        The measurement blocks scored (:func:`~vislog.fusion.gating.loo_score`).

    Returns
    -------
    x, P
        The smoothing kept (as :meth:`_Problem.solve`, the whole log).
    q_used : (F,) float
        Its process noise.
    kept : int
        Index of the candidate kept.
    level : float
        The factor on the density kept (``LEVEL_STEP ** k``, ``|k| <= LEVEL_STEPS``).
    """
    sc = _Scorer(prob, chunks, exclude, blocks)
    sols = [sc.solve(q * c) for c in cands]
    kept = 0
    for i in range(1, len(sols)):  # the first candidate unless another is clearly better
        if sc.better(sols[i], sols[kept]):
            kept = i
    base = q * cands[kept]
    best, level = sols[kept], 1.0
    for step in (LEVEL_STEP, 1.0 / LEVEL_STEP):
        moved = False
        for _ in range(LEVEL_STEPS):
            trial = sc.solve(base * (level * step))
            if not sc.better(trial, best):
                break
            best, level, moved = trial, level * step, True
        if moved:  # the score fell going this way: the other way is not tried
            break
    x, P = best if sc.whole else prob.solve(base * level, chunks, exclude)
    return x, P, base * level, kept, level
