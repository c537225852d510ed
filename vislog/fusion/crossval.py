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
alike (the windows' ratios and the weights' shape are kept).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.gating import loo_score
from vislog.fusion.problem import Pieces, _Problem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["LEVEL_STEP", "LEVEL_STEPS", "cross_validated"]

#: Factor between the density levels tried (:func:`cross_validated`).
LEVEL_STEP = 2.0
#: Most steps of the level in one direction: the level stays within ``LEVEL_STEP ** +-2``.
LEVEL_STEPS = 2


def cross_validated(
    prob: _Problem, q: FloatArray, cands: list[FloatArray],
    chunks: tuple[NDArray[np.intp], BoolArray, BoolArray] | Pieces, exclude: BoolArray,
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
        The smoothing kept (as :meth:`_Problem.solve`).
    q_used : (F,) float
        Its process noise.
    kept : int
        Index of the candidate kept.
    level : float
        The factor on the density kept (``LEVEL_STEP ** k``, ``|k| <= LEVEL_STEPS``).
    """
    sols = [prob.solve(q * c, chunks, exclude) for c in cands]
    kept = 0
    if len(sols) > 1:
        kept = int(np.argmin(loo_score(prob, sols, exclude, blocks)))
    base = q * cands[kept]
    best, level = sols[kept], 1.0
    for step in (LEVEL_STEP, 1.0 / LEVEL_STEP):
        moved = False
        for _ in range(LEVEL_STEPS):
            trial = prob.solve(base * (level * step), chunks, exclude)
            score = loo_score(prob, [best, trial], exclude, blocks)
            if not score[1] < score[0]:
                break
            best, level, moved = trial, level * step, True
        if moved:  # the score fell going this way: the other way is not tried
            break
    x, P = best
    return x, P, base * level, kept, level
