"""Student-t process weights of the smoother's second attitude pass (:mod:`vislog.fusion.smoother`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.steady import mean_change_fraction

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["MIN_FRACTION", "RANDOM_WALK_CAP", "process_weights", "weight_candidates"]

#: Smallest steady-state fraction of the driven state's change (summed over the axes, over 3)
#: below which :func:`process_weights` with ``meas_var`` leaves the weight at 1.
MIN_FRACTION = 0.02

#: Largest process weight (:func:`process_weights`) with the body rates as a random walk (the
#: simulator's landings, seeds 0-3: rates 0.90/0.95/0.85/0.88x; cap 3: 0.91/1.02/0.87/0.88x).
RANDOM_WALK_CAP = 10.0


def process_weights(
    t: FloatArray, q: FloatArray, valid: BoolArray, nu: float, x: FloatArray, exclude: BoolArray,
    half: int = 2, cap: float = 1.0, rates: tuple[FloatArray, FloatArray] | None = None,
    meas_var: FloatArray | None = None, order: int = 3,
) -> FloatArray:  # fmt: skip
    """Per-step factors ``(F,)`` in ``(0, cap]`` on the process noise ``q``: Student-t weights.

    A heavy-tailed (Student-t, ``nu`` dof) process noise, by one reweighting step of its
    variational-Bayes / IRLS scheme (Agamennoni, Nieto & Nebot, IEEE TSP 60(4), 2012; Piche,
    Saerkkae & Hartikainen, MLSP 2012): the noise of step ``k`` has covariance
    ``Q_k / lambda_k`` with ``1 / lambda_k = (nu + e_k) / (nu + d)``, ``e_k`` its normalized
    squared residual. Here ``e_k`` comes from the smoothed means ``x (F, n)`` of the first
    pass (IRLS: the posterior-covariance term of the variational expectation is left out): the
    change over the step of the driven state (the last three: angular acceleration, or the
    rate with ``gyro_order=2``), ``e_k = |x_k - x_k-1|^2 / (q_k dt_k)`` (the white noise
    enters it with covariance ``q dt I``, ``d = 3``), averaged over ``2 half + 1`` steps (one
    step's three numbers are too few for a variance). The factor is capped at ``cap``: 1 (the
    constant angular acceleration) lowers a fit window's density where the motion is calmer
    than the window's compromise and never raises it, so that a jump the gate rejects (decided
    on the first pass, at ``q``) cannot be absorbed by the process noise; the random-walk
    model (:data:`RANDOM_WALK_CAP`) may raise it too, where the rates truly jump (the gate
    has decided on the first pass all the same, and a rejected pose stays rejected). There the
    first pass, at a density too low for a violent second, smooths the jumps away and its
    means understate them; ``rates`` (the measured rates ``(F, 3)`` and their covariances
    ``(F, 3, 3)``, both used at both ends of a step) give the method-of-moments value
    ``(|z_k - z_k-1|^2 - tr(R_k + R_k-1)) / (q_k dt_k)`` too, and the larger of the two is
    used. Steps that touch a frame without any used measurement (``valid & ~exclude``,
    ``(F, B)``) keep 1: the means say nothing about the noise there.

    ``meas_var`` ``(F, 2, 3)``: the per-axis variances of the measured attitude and rates
    (rad^2, (rad/s)^2), for the angular model of ``order`` (3 or 2). The smoothed means
    keep only a fraction of the driven state's true change (the rest is their posterior
    error, the term IRLS leaves out): at the window's density, where the motion is as the
    model says, ``E[e_k] = sum_j f_j`` with ``f_j`` the steady-state fraction of axis ``j``
    (:func:`~vislog.fusion.steady.mean_change_fraction`: 0.2-0.4 on a landing at 2 px), not
    3, and the weights would lower the window's density by a factor of about 4 even there.
    With ``meas_var`` the averaged ``e`` is divided by the averaged ``sum_j f_j / 3`` (a
    ratio of sums over the ``2 half + 1`` steps): an estimate of the local density over the
    window's, so that the weight is about 1 where the motion is as violent as the window's
    density says, and lower where it is calmer. Where the means keep less than
    :data:`MIN_FRACTION` of the change they cannot tell, and the weight stays 1.
    """
    F = len(q)
    if F < 2:
        return np.ones(F)
    dt = np.diff(t)
    step = np.sum(np.diff(x[:, -3:], axis=0) ** 2, axis=1)
    e = np.zeros(F)
    e[1:] = np.where(dt > 0, step / (q[1:] * np.where(dt > 0, dt, 1.0)), 0.0)
    e[0] = e[1]
    box = np.ones(2 * half + 1)

    def boxsum(a: FloatArray) -> FloatArray:
        """Sums over the ``2 half + 1`` steps centred on each (numpy's "same", but of length
        ``F`` also when ``F`` is shorter than the box)."""
        return np.convolve(a, box, "full")[half : half + F]

    use = valid & ~exclude
    e_avg = boxsum(e) / boxsum(np.ones(F))
    if meas_var is not None:
        f = boxsum(_expected_fraction(t, q, meas_var, use, order))
        informed = f >= 3.0 * MIN_FRACTION * boxsum(np.ones(F))
        e_avg = np.where(informed, 3.0 * boxsum(e) / np.where(informed, f, 1.0), 3.0)
    if rates is not None:
        z, R = rates
        dz = np.sum(np.diff(z, axis=0) ** 2, 1) - np.trace(R[1:] + R[:-1], axis1=1, axis2=2)
        ok = np.zeros(F)
        ok[1:] = use[1:, 1] & use[:-1, 1] & (dt > 0)
        em = np.zeros(F)
        em[1:] = np.where(ok[1:] > 0, dz / (q[1:] * np.where(dt > 0, dt, 1.0)), 0.0)
        n_ok = np.maximum(boxsum(ok), 1.0)
        e_avg = np.maximum(e_avg, boxsum(em) / n_ok)
    w = np.minimum((nu + e_avg) / (nu + 3.0), cap)
    used = np.any(use, axis=1)
    w[1:][~(used[1:] & used[:-1])] = 1.0
    if not used[0]:
        w[0] = 1.0
    return w


def _expected_fraction(
    t: FloatArray, q: FloatArray, meas_var: FloatArray, use: BoolArray, order: int
) -> FloatArray:
    """``sum_j f_j`` per step ``(F,)`` (:func:`process_weights`): the steady-state fractions at
    step ``k``'s density and ``dt``, with each axis's measurement variances averaged over the
    step's two frames (a measurement not used: infinite); 0 where ``dt`` is 0 (no change)."""
    F = len(q)
    out = np.zeros(F)
    dt = np.diff(t)
    var = np.where(use[:, :2, None], meas_var, np.inf)
    v = 0.5 * (var[1:] + var[:-1])  # (F-1, 2, 3)
    pos = dt > 0
    d = np.where(pos, dt, 1.0)[:, None]
    qd = q[1:, None]
    a = v[:, 0] / (qd * d ** (2 * order - 1))
    b = v[:, 1] / (qd * d ** (2 * order - 3))
    out[1:] = np.where(pos, mean_change_fraction(a, b, order).sum(axis=1), 0.0)
    out[0] = out[1] if F > 1 else 0.0
    return out


def weight_candidates(
    t: FloatArray, q: FloatArray, z: FloatArray, R: FloatArray, valid: BoolArray, nu: float,
    order: int = 3,
) -> Callable[[FloatArray, BoolArray], list[FloatArray]]:  # fmt: skip
    """The attitude problem's two candidate weightings at ``q`` (``(F,)``), as a function of
    the first pass's means ``x`` and the gate's ``exclude`` (:mod:`vislog.fusion.crossval`
    keeps one).

    ``z (F, 2, 3)``, ``R (F, 2, 3, 3)``, ``valid (F, 2)``: the problem's attitude and rate
    measurements. The candidates: :func:`process_weights` from the smoothed means alone
    (``"means"``) and with the means' expected share of the change divided out
    (``"corrected"``: ``meas_var``, the diagonals of ``R``). With the random-walk model
    (``order`` 2) the measured rates and their covariances enter both (up to
    :data:`RANDOM_WALK_CAP`).
    """
    cap = RANDOM_WALK_CAP if order == 2 else 1.0
    rates = (z[:, 1], R[:, 1]) if order == 2 else None
    meas_var = np.diagonal(R, axis1=-2, axis2=-1)  # (F, 2, 3): attitude, rates

    def candidates(x: FloatArray, exclude: BoolArray) -> list[FloatArray]:
        return [process_weights(t, q, valid, nu, x, exclude, cap=cap, rates=rates,
                                meas_var=mv, order=order) for mv in (None, meas_var)]  # fmt: skip

    return candidates
