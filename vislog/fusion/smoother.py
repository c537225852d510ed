"""Fixed-interval smoothing of a log's per-frame poses and body velocities.

State and motion model (a flying vehicle; ``docs/smoothing.md``): the attitude ``R_w_b`` on
SO(3) with the body angular velocity ``omega_b`` and angular acceleration ``omega_dot_b``
(constant angular acceleration with white angular jerk of spectral density
``q_g = gyro_std^2``; ``gyro_order=2``: ``omega_b`` as a random walk), and the position
``p_w_b`` with the pad-frame velocity ``v_w`` and acceleration ``a_w`` (constant acceleration
with white jerk of spectral density ``q_j = accel_std^2``)::

    R_k = R_k-1 exp(omega_k-1 dt + omega_dot_k-1 dt^2 / 2),
    [omega, omega_dot]_k = F(dt) [omega, omega_dot]_k-1 + w_g
    [p, v_w, a_w]_k = F(dt) [p, v_w, a_w]_k-1 + w_j         (vislog.fusion.motion)

Attitude is an error state (never Euler angles): ``R = R_ref exp(delta)`` around a reference
trajectory ``R_ref`` (first: the measured attitudes, slerped across gaps), linearized as
``delta_k = exp(phi_k)^T delta_k-1 + J_r(phi_k) (omega_k-1 dt - phi_k)`` with
``phi_k = log(R_ref,k-1^T R_ref,k)`` and ``J_r`` the right Jacobian of SO(3) (plus
``J_r omega_dot dt^2 / 2`` with the angular acceleration); the linear RTS
smoother (:mod:`vislog.fusion.rts`) gives ``delta``, the reference moves to
``R_ref exp(delta)`` and the pass repeats (``iterations``: a Gauss-Newton on the whole log).
The translation is then linear: ``p`` and ``v_w = R_smoothed v_b`` are its measurements.
Attitude and translation are smoothed one after the other (their coupling through
``v_b = R^T v_w`` enters only via the smoothed attitude; cross-covariances are not modelled).

Measurement covariances are those given (contract: ``pose_cov`` in ``[dtheta_b, dp_w]``,
``R_true = R exp(dtheta_b)``; ``velocity_cov`` in ``[v_b, omega_b]``), else estimated from the
data (:mod:`vislog.fusion.noise`). Process noise is, unless given, the maximum-likelihood value
of the innovations on up to ``fit_frames`` frames; the angular one is then a Student-t per step
(:func:`~vislog.fusion.weights.process_weights`: weights from the first attitude pass, applied in the next;
two candidate weightings and a common level of the density chosen by leave-one-out
cross-validation of the rates, :func:`~vislog.fusion.crossval.cross_validated`).

Per-frame ``status`` (:data:`SMOOTH_STATUS`): ``measured`` (its pose was used), ``gated`` (its
pose was rejected by the two-sided chi-square test, :func:`~vislog.fusion.gating.loo_outliers`: an outlier), ``bridged`` (no usable per-frame pose;
smoothed from its neighbours), ``unbridged`` (farther than ``max_bridge_s`` in time from any
measured frame: all outputs NaN).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.crossval import cross_validated
from vislog.fusion.gating import loo_outliers
from vislog.fusion.motion import right_jacobian_so3
from vislog.fusion.noise import difference_noise_var
from vislog.fusion.problem import Pieces, _Problem
from vislog.fusion.rts import chunk_index
from vislog.fusion.weights import weight_candidates
from vislog.geometry.so3 import (
    exp_so3,
    log_so3,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    slerp_wxyz,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["PROCESS_WEIGHTS", "SMOOTH_STATUS", "SmoothConfig", "SmoothResult", "smooth_trajectory"]

#: The values of the per-frame ``smooth_status``.
SMOOTH_STATUS = ("measured", "bridged", "gated", "unbridged")

#: The angular process weights' candidates (:func:`_reweighter`), as ``SmoothResult.process_weights``
#: names the one kept (``"none"``: no weights).
PROCESS_WEIGHTS = ("means", "corrected")


@dataclass(frozen=True, slots=True, kw_only=True)
class SmoothConfig:
    """Settings of :func:`smooth_trajectory`.

    Attributes
    ----------
    accel_std_mps2 : float, optional
        ``sigma_a``: std (m/s^2) of the acceleration's random walk over one second, i.e. the
        square root of the white-jerk spectral density ``q_j`` ((m/s^3)^2/Hz). None: fitted.
    gyro_std_radps2 : float, optional
        ``sigma_g``: std (rad/s^2) of the angular acceleration's random walk over one second,
        i.e. the square root of the white angular-jerk spectral density (with ``gyro_order=2``:
        rad/s, the angular velocity's random walk). None: fitted.
    gate : float
        Chi-square gate on the normalized innovation squared (3 dof; 16.27 = 0.1 %).
    max_bridge_s : float
        Frames farther than this (s) from any measured frame are NaN (``unbridged``).
    iterations : int
        Relinearizations of the attitude (Gauss-Newton passes), >= 1.
    fit_frames : int
        Frames used to fit the noise (windows of ``fit_window`` frames spread over the log).
    fit_window : int
        Frames per fit window (128: about 4 s at 30 Hz).
    local_process_noise : bool
        True: the process noise follows the motion along the log (each fit window's own
        maximum-likelihood value, interpolated in ``log q`` between windows); False: one
        value for the whole log.
    process_dof : float or None
        ``nu`` of the heavy-tailed (Student-t) weights of the angular process noise per step
        (:func:`~vislog.fusion.weights.process_weights`), computed from the first attitude pass and applied in the
        passes after it; None: off. Not used with a given ``gyro_std_radps2``.
    noise_window : int
        Samples per rolling median of the data-driven measurement noise.
    gyro_order : int
        3: constant angular acceleration with white angular jerk; 2: angular velocity
        random walk (white angular acceleration: a controller that changes its torque at
        every frame); 0 (default): the one of the higher likelihood (3 when
        ``gyro_std_radps2`` is given: its unit depends on the order).
    engine : str
        ``"compiled"`` (default): each smoothing pass is a compiled recursion
        (:mod:`vislog.fusion._compiled`) over pieces of ``piece_frames`` frames with
        ``chunk_margin`` frames of overlap on each side (a log of at most
        ``piece_frames + 2 chunk_margin`` frames is one piece), smoothed in ``workers`` threads;
        ``"numpy"``: the batched numpy recursion (:func:`~vislog.fusion.rts.rts_smooth`) over
        chunks (next); the same equations (but a singular innovation covariance, from rounding:
        NaN from that step on compiled, ``LinAlgError`` in numpy).
    piece_frames : int
        Frames per piece of the compiled engine. The pieces depend on the log's length only,
        so the result does not depend on ``workers``.
    workers : int, optional
        Threads of the compiled engine; None: the cores this process may use (its affinity).
    chunk_frames, chunk_margin : int
        With ``engine="numpy"``: logs longer than ``chunk_frames + 2 chunk_margin`` are
        smoothed as overlapping chunks
        of ``chunk_frames`` frames plus ``chunk_margin`` on each side, all at once
        (:func:`~vislog.fusion.rts.chunk_index`); the smoother's memory fades within a few
        seconds, so the margin makes the cut invisible (tests compare with one chunk).
    """

    accel_std_mps2: float | None = None
    gyro_std_radps2: float | None = None
    gate: float = 16.27
    max_bridge_s: float = 0.5
    iterations: int = 1
    fit_frames: int = 1536
    fit_window: int = 128
    local_process_noise: bool = True
    process_dof: float | None = 0.3
    noise_window: int = 61
    gyro_order: int = 0
    chunk_frames: int = 2048
    chunk_margin: int = 256
    engine: str = "compiled"
    piece_frames: int = 16384
    workers: int | None = None


@dataclass(frozen=True, slots=True)
class SmoothResult:
    """Smoothed series (``F`` frames); NaN where ``status == "unbridged"``.

    Attributes
    ----------
    R_w_b : (F, 3, 3), q_w_b : (F, 4)
        Attitude (matrix; Hamilton quaternion ``qw >= 0``).
    p_w_b : (F, 3)
        Position in the pad frame ``w``, m.
    v_b, omega_b : (F, 3)
        Body velocity (m/s) and angular velocity (rad/s), body frame.
    pose_cov, velocity_cov : (F, 6, 6)
        Smoothed covariances in the contract's orders ``[dtheta_b, dp_w]``, ``[v_b, omega_b]``
        (attitude/translation cross terms zero: not modelled).
    status : (F,) str
        :data:`SMOOTH_STATUS`.
    accel_std_mps2, gyro_std_radps2 : float
        Process noise used (fitted or given; with a process noise that follows the motion,
        the median over the frames).
    fitted : dict
        ``{"accel_std_mps2": bool, "gyro_std_radps2": bool}``: True where fitted from the data.
    counts : dict
        Frames per status, and ``velocity_gated``.
    accel_std_range, gyro_std_range : tuple of float
        Smallest and largest process noise over the frames (equal when one value is used).
    gyro_order : int
        The angular motion model used (:attr:`SmoothConfig.gyro_order`).
    process_weights : str
        The angular process weights used (:data:`PROCESS_WEIGHTS`, the one of the lower
        leave-one-out cross-validation score; ``"none"``: off or a given ``gyro_std_radps2``).
    gyro_cv_level : float
        The factor on the fitted angular density kept by cross-validation
        (:func:`~vislog.fusion.crossval.cross_validated`; 1: the fitted one, or given).
    """

    R_w_b: FloatArray
    q_w_b: FloatArray
    p_w_b: FloatArray
    v_b: FloatArray
    omega_b: FloatArray
    pose_cov: FloatArray
    velocity_cov: FloatArray
    status: NDArray[np.str_]
    accel_std_mps2: float
    gyro_std_radps2: float
    fitted: dict[str, bool] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    accel_std_range: tuple[float, float] = (np.nan, np.nan)
    gyro_std_range: tuple[float, float] = (np.nan, np.nan)
    gyro_order: int = 3
    process_weights: str = "none"
    gyro_cv_level: float = 1.0

    def summary(self) -> dict[str, object]:
        """Process noise and counts, JSON-ready (``vislog estimate --smooth`` writes it)."""
        return {
            "accel_std_mps2": self.accel_std_mps2,
            "gyro_std_radps2": self.gyro_std_radps2,
            "fitted": dict(self.fitted),
            "accel_std_range_mps2": list(self.accel_std_range),
            "gyro_std_range_radps2": list(self.gyro_std_range),
            "gyro_order": self.gyro_order,
            "process_weights": self.process_weights,
            "gyro_cv_level": self.gyro_cv_level,
            **{k: int(v) for k, v in self.counts.items()},
        }


def _cov_blocks(cov: FloatArray | None, n: int, sl: slice) -> FloatArray:
    if cov is None:
        return np.full((n, 3, 3), np.nan)
    return np.asarray(cov, dtype=np.float64)[:, sl, sl]


def _reference_rotations(t: FloatArray, R: FloatArray, ok: BoolArray) -> FloatArray:
    """Measured attitudes at ``ok`` frames, slerped between them elsewhere (held at the ends);
    all projected on SO(3) through unit quaternions, so that an input a little off a rotation
    does not become the reference."""
    if ok.all():  # nothing to interpolate
        return matrix_from_quat_wxyz(quat_wxyz_from_matrix(R))
    idx = np.flatnonzero(ok)
    q = quat_wxyz_from_matrix(R[idx])
    j = np.clip(np.searchsorted(idx, np.arange(len(t)), side="right"), 1, len(idx))
    i0, i1 = idx[j - 1], idx[np.minimum(j, len(idx) - 1)]
    span = t[i1] - t[i0]
    s = np.clip(np.where(span > 0, (t - t[i0]) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
    qi = slerp_wxyz(q[j - 1], q[np.minimum(j, len(idx) - 1)], s)
    out = matrix_from_quat_wxyz(qi)
    out[idx] = matrix_from_quat_wxyz(q)
    return out


def _diff_var(values: FloatArray, idx: NDArray[np.intp], n: int, window: int) -> FloatArray:
    d3 = np.diff(values, 3, axis=0)
    return difference_noise_var(d3, idx[1:-2] if len(idx) > 3 else idx[:0], n, window=window)


def _measurement_vars(
    R: FloatArray, p: FloatArray, v_b: FloatArray, w_b: FloatArray,
    pose_ok: BoolArray, vel_ok: BoolArray, window: int, need: tuple[bool, bool, bool, bool],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """Data-driven per-frame variances ``(F, 3)`` of attitude, position, v_b, omega_b.

    Only those of ``need`` are computed (the others NaN: given covariances cover every frame).
    """
    n = len(R)
    ip, iv = np.flatnonzero(pose_ok), np.flatnonzero(vel_ok)
    var_th = np.full((n, 3), np.nan)
    if need[0]:
        Rv = R[ip]
        phi = log_so3(np.swapaxes(Rv[:-1], -1, -2) @ Rv[1:]) if len(ip) > 1 else np.zeros((0, 3))
        d2 = np.diff(phi, 2, axis=0)
        var_th = difference_noise_var(d2, ip[1:-2] if len(ip) > 3 else ip[:0], n, window=window)
    series = ((p, ip), (v_b, iv), (w_b, iv))
    var_p, var_v, var_w = (_diff_var(x[i], i, n, window) if nd else np.full((n, 3), np.nan)
                           for (x, i), nd in zip(series, need[1:], strict=True))  # fmt: skip
    return var_th, var_p, var_v, var_w


def _with_fallback(given: FloatArray, var: FloatArray) -> FloatArray:
    """Given ``(F, 3, 3)`` covariances where finite, else ``diag(var)``."""
    diag = var[:, :, None] * np.eye(3)
    ok = np.all(np.isfinite(given), axis=(1, 2))
    return np.where(ok[:, None, None], given, diag)


def _smooth_robust(
    prob: _Problem, q: FloatArray, chunks: tuple[NDArray[np.intp], BoolArray, BoolArray] | Pieces,
    gate: float, relinearize: Callable[[FloatArray], _Problem] | None = None, passes: int = 3,
    reweight: Callable[[FloatArray, BoolArray], list[FloatArray]] | None = None,
    joint: tuple[int, int] | None = None, score_blocks: tuple[int, ...] | None = None,
) -> tuple[FloatArray, FloatArray, BoolArray, _Problem, FloatArray, tuple[int, float]]:  # fmt: skip
    """Smooth with every measurement, reject the two-sided outliers, smooth again.

    Repeats (at most ``passes`` smoothings) until the rejected set no longer changes; with
    ``relinearize`` (the attitude) every pass after the first is linearized at the previous
    solution, and there are at least two. With ``reweight``, the second pass's process noise
    is chosen by cross-validation (:func:`~vislog.fusion.crossval.cross_validated`, scoring
    the measurement blocks ``score_blocks``) among ``q * c * level`` for the candidate
    factors ``c = reweight(x, rejected)`` (``x`` of the first pass; its gate decided at
    ``q``), and the passes after it keep it.
    With ``joint = (b, a)``, block ``b`` is rejected only where block ``a`` of the same frame is
    rejected too (the body rates in the random-walk model: a true jump of the rate fails its own
    test, a faulty frame fails its attitude's too).
    Returns ``x, P`` (of the returned problem), the excluded measurements ``(F, B)``, the
    problem, the process noise of the last pass ``(F,)`` and the candidate and level kept
    (``(0, 1.0)`` without ``reweight``).
    """
    exclude = np.zeros_like(prob.valid)
    cands: list[FloatArray] = []
    kept: tuple[int, float] = (0, 1.0)
    for i in range(passes):
        if cands:  # the second pass
            x, P, q, *chosen = cross_validated(prob, q, cands, chunks, exclude, score_blocks)
            kept, cands = (int(chosen[0]), float(chosen[1])), []
        else:
            x, P = prob.solve(q, chunks, exclude)
        if i + 1 == passes:
            break
        flags = loo_outliers(prob, x, P, exclude, gate, isinstance(chunks, Pieces))
        if joint is not None:
            flags[:, joint[0]] &= flags[:, joint[1]]
        if np.array_equal(flags, exclude) and (relinearize is None or i > 0):
            break
        if reweight is not None and i == 0:
            cands = reweight(x, flags)
        exclude = flags
        prob = prob if relinearize is None else relinearize(x)
    return x, P, exclude, prob, q, kept


def _reweighter(
    t: FloatArray, q: FloatArray, prob: _Problem, cfg: SmoothConfig, order: int = 3
) -> Callable[[FloatArray, BoolArray], list[FloatArray]] | None:
    """:func:`~vislog.fusion.weights.weight_candidates` for :func:`_smooth_robust`: None (no
    weights, no cross-validation) with a given ``gyro_std_radps2`` (one value for the whole
    log, as asked); one flat candidate with ``process_dof`` None."""
    if cfg.gyro_std_radps2 is not None:
        return None
    if cfg.process_dof is None:
        return lambda x, exclude: [np.ones(len(t))]
    return weight_candidates(t, q, prob.z, prob.R, prob.valid, float(cfg.process_dof), order)


def _rotation_geometry(
    t: FloatArray, R_ref: FloatArray, R_meas: FloatArray, pose_ok: BoolArray,
    compiled: bool = True,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """What the attitude problem at ``R_ref`` needs whatever its angular model (``(F, ...)``).

    Returns ``dt``, ``phi_k = log(R_ref,k-1^T R_ref,k)``, ``exp(phi_k)^T``, ``J_r(phi_k)`` and
    the measured attitudes' errors ``log(R_ref^T R_meas)`` (zero where not ``pose_ok``);
    ``compiled``: frame by frame (:func:`vislog.fusion._compiled_frames.rotation_geometry`), else
    batched numpy.
    """
    n = len(t)
    dt = np.diff(t, prepend=t[0])
    if compiled:
        from vislog.fusion._compiled_frames import (
            rotation_geometry,  # numba: loaded when first used
        )

        phi, Et, Jr, dz = rotation_geometry(R_ref, R_meas, pose_ok)
        return dt, phi, Et, Jr, dz
    phi = np.zeros((n, 3))
    phi[1:] = log_so3(np.swapaxes(R_ref[:-1], -1, -2) @ R_ref[1:])
    dz = np.zeros((n, 3))
    dz[pose_ok] = log_so3(np.swapaxes(R_ref[pose_ok], -1, -2) @ R_meas[pose_ok])
    return dt, phi, np.swapaxes(exp_so3(phi), -1, -2), right_jacobian_so3(phi), dz


def _rotation_problem(
    geom: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray], w_meas: FloatArray,
    cov_th: FloatArray, cov_w: FloatArray, pose_ok: BoolArray, vel_ok: BoolArray, order: int,
) -> _Problem:  # fmt: skip
    """The attitude error-state problem linearized at ``R_ref`` (module docstring).

    ``geom``: :func:`_rotation_geometry` at ``R_ref`` (shared by both angular models).
    """
    dt, phi, Et, Jr, dz = geom
    n = len(dt)
    # A's first block row [exp(phi)^T, J_r dt, J_r dt^2/2]: the rotation over the step is
    # omega dt + omega_dot dt^2 / 2 (problem.full_transitions)
    c = np.concatenate([-phi, np.zeros((n, 3 * order - 3))], axis=1)
    z = np.stack([dz, np.where(vel_ok[:, None], w_meas, 0.0)], axis=1)
    P0 = np.diag([1.0] * 3 + [25.0] * (3 * order - 3))
    return _Problem(Et, Jr, dt, order, c, z, np.stack([cov_th, cov_w], 1),
                    np.stack([pose_ok, vel_ok], 1), P0)  # fmt: skip


def _translation_problem(
    t: FloatArray, p: FloatArray, v_w: FloatArray, cov_p: FloatArray, cov_v: FloatArray,
    pos_ok: BoolArray, vel_ok: BoolArray,
) -> _Problem:  # fmt: skip
    """The linear translation problem ``[p, v_w, a_w]`` (constant acceleration, white jerk).

    The prior's mean is zero with a wide covariance; positions are taken relative to the
    first measured one so that the prior does not matter.
    """
    dt = np.diff(t, prepend=t[0])
    eye = np.tile(np.eye(3), (len(t), 1, 1))  # E = J = I: the chain itself (a real array: no
    # copy of a broadcast in every compiled pass)
    z = np.stack([np.where(pos_ok[:, None], p, 0.0), np.where(vel_ok[:, None], v_w, 0.0)], 1)
    P0 = np.diag([100.0] * 3 + [25.0] * 3 + [25.0] * 3)
    return _Problem(eye, eye, dt, 3, np.zeros((len(t), 9)), z, np.stack([cov_p, cov_v], 1),
                    np.stack([pos_ok, vel_ok], 1), P0)  # fmt: skip


def _status(
    t: FloatArray, pose_ok: BoolArray, gated: BoolArray, measured: BoolArray, max_bridge_s: float
) -> NDArray[np.str_]:
    """Per-frame :data:`SMOOTH_STATUS` (module docstring)."""
    status = np.where(pose_ok, np.where(gated, "gated", "measured"), "bridged").astype("<U9")
    tm = t[measured]
    if tm.size == 0:
        status[:] = "unbridged"
        return status
    j = np.clip(np.searchsorted(tm, t), 0, tm.size - 1)
    dist = np.minimum(np.abs(t - tm[j]), np.abs(t - tm[np.maximum(j - 1, 0)]))
    status[(dist > max_bridge_s) & ~measured] = "unbridged"
    return status


def _fit_or_given(
    prob: _Problem, std: float | None, bounds: tuple[float, float], cfg: SmoothConfig,
    scale_blocks: tuple[bool, ...], consistent: int | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Process noise ``q`` per frame ``(F,)`` and the measurement-block factors ``(F, B)``.

    Given ``std``: ``std**2`` everywhere. Fitted: with ``cfg.local_process_noise`` each fit
    window's own maximum-likelihood ``q``, interpolated in ``log q`` between the windows'
    centres (held beyond the first and last), else the whole-log one.
    """
    F = prob.dt.shape[0]
    B = len(scale_blocks)
    if std is not None and not any(scale_blocks):
        return np.full(F, float(std) ** 2), np.ones((F, B))
    local = cfg.local_process_noise
    q, fac, centres, q_local, fac_local = prob.fit(
        bounds[0],
        bounds[1],
        cfg.fit_frames,
        scale_blocks,
        cfg.fit_window,
        local,
        consistent,
        cfg.engine,
    )
    if not local:
        return np.full(F, q if std is None else float(std) ** 2), np.tile(fac, (F, 1))
    ip = lambda v: 10.0 ** np.interp(np.arange(F), centres, np.log10(v))  # noqa: E731
    q_f = np.full(F, float(std) ** 2) if std is not None else ip(q_local)
    return q_f, np.stack([ip(fac_local[:, b]) for b in range(fac_local.shape[1])], 1)


def _measurement_covs(
    R: FloatArray, p: FloatArray, v_b: FloatArray, w_b: FloatArray, pose_ok: BoolArray,
    vel_ok: BoolArray, pose_cov: FloatArray | None, velocity_cov: FloatArray | None, window: int,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """``(F, 3, 3)`` covariances of attitude, position, ``v_b``, ``omega_b``: given, else data."""
    n = len(R)
    given = (_cov_blocks(pose_cov, n, slice(0, 3)), _cov_blocks(pose_cov, n, slice(3, 6)),
             _cov_blocks(velocity_cov, n, slice(0, 3)), _cov_blocks(velocity_cov, n, slice(3, 6)))  # fmt: skip
    # The data-driven variances only where a used measurement lacks its covariance (those of
    # unused measurements are never read).
    used = (pose_ok, pose_ok, vel_ok, vel_ok)
    lacks = [
        bool(np.any(~np.all(np.isfinite(g[u]), axis=(1, 2))))
        for g, u in zip(given, used, strict=True)
    ]
    need = (lacks[0], lacks[1], lacks[2], lacks[3])
    var = _measurement_vars(R, p, v_b, w_b, pose_ok, vel_ok, window, need)
    covs = [_with_fallback(g, v) for g, v in zip(given, var, strict=True)]
    for cov in covs:
        cov[~np.all(np.isfinite(cov), axis=(1, 2))] = np.eye(3)
    return covs[0], covs[1], covs[2], covs[3]


def _checked(
    t_s: FloatArray, R_w_b: FloatArray, p_w_b: FloatArray, v_b: FloatArray,
    omega_b: FloatArray, pose_ok: BoolArray, velocity_ok: BoolArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, BoolArray, BoolArray]:  # fmt: skip
    """:func:`smooth_trajectory`'s inputs as float64, shapes and times checked; ``pose_ok``
    and ``velocity_ok`` also False where the measurements are not finite."""
    t = np.asarray(t_s, dtype=np.float64)
    n = t.shape[0]
    R_w_b, p_w_b = np.asarray(R_w_b, np.float64), np.asarray(p_w_b, np.float64)
    v_b, omega_b = np.asarray(v_b, np.float64), np.asarray(omega_b, np.float64)
    shapes = (R_w_b.shape, p_w_b.shape, v_b.shape, omega_b.shape)
    if shapes != ((n, 3, 3), (n, 3), (n, 3), (n, 3)) or np.shape(pose_ok) != (n,):
        raise ValueError(f"smooth_trajectory: shapes {shapes} do not match {n} frames")
    if n and np.any(np.diff(t) < 0):
        raise ValueError("smooth_trajectory: t_s must be non-decreasing")
    ok = np.asarray(pose_ok, bool) & np.all(np.isfinite(p_w_b), 1)
    ok &= np.all(np.isfinite(R_w_b), axis=(1, 2))
    vel_ok = np.asarray(velocity_ok, bool) & np.all(np.isfinite(v_b) & np.isfinite(omega_b), 1)
    return t, R_w_b, p_w_b, v_b, omega_b, ok, vel_ok


def _usable_cores() -> int:
    """The cores this process may use (its CPU affinity; a container's limit), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def _plan(cfg: SmoothConfig, n: int) -> Pieces | tuple[NDArray[np.intp], BoolArray, BoolArray]:
    """How the passes cut the log: the compiled engine's pieces, or the numpy engine's chunks."""
    if cfg.engine not in ("compiled", "numpy"):
        raise ValueError(f"smooth_trajectory: engine {cfg.engine!r} is not 'compiled' or 'numpy'")
    if cfg.engine == "numpy":
        return chunk_index(n, cfg.chunk_frames, cfg.chunk_margin)
    return Pieces(cfg.piece_frames, cfg.chunk_margin, cfg.workers or _usable_cores())


def smooth_trajectory(
    t_s: FloatArray,
    R_w_b: FloatArray,
    p_w_b: FloatArray,
    v_b: FloatArray,
    omega_b: FloatArray,
    pose_ok: BoolArray,
    velocity_ok: BoolArray,
    *,
    pose_cov: FloatArray | None = None,
    velocity_cov: FloatArray | None = None,
    config: SmoothConfig | None = None,
) -> SmoothResult:
    """Smooth a series of per-frame poses and body velocities over the whole log.

    Parameters
    ----------
    t_s : (F,) float
        Frame times, s, non-decreasing (uneven steps and gaps allowed).
    R_w_b : (F, 3, 3)
        Measured attitudes (body FRD to pad frame ``w``, NED); used where ``pose_ok``.
    p_w_b : (F, 3)
        Measured positions in ``w``, m; used where ``pose_ok``.
    v_b, omega_b : (F, 3)
        Measured body velocity (m/s) and angular velocity (rad/s); used where ``velocity_ok``.
    pose_ok, velocity_ok : (F,) bool
        Which frames' measurements are usable (NaN elsewhere is fine).
    pose_cov : (F, 6, 6), optional
        Pose covariances, order ``[dtheta_b (rad), dp_w (m)]`` with
        ``R_true = R_w_b exp(dtheta_b)``; frames where NaN (or all, when omitted) use the
        data-driven estimate (:mod:`vislog.fusion.noise`).
    velocity_cov : (F, 6, 6), optional
        Velocity covariances, order ``[v_b (m/s), omega_b (rad/s)]``; as ``pose_cov``.
    config : SmoothConfig, optional

    Returns
    -------
    SmoothResult

    Raises
    ------
    ValueError
        Shapes that do not agree, or decreasing times.

    Examples
    --------
    >>> import numpy as np
    >>> from vislog.fusion import smooth_trajectory
    >>> t = np.arange(100) / 30.0
    >>> R = np.repeat(np.eye(3)[None], 100, axis=0)
    >>> p = np.column_stack([t, 0 * t, -2 + 0 * t])
    >>> v = np.tile([1.0, 0.0, 0.0], (100, 1))
    >>> ok = np.ones(100, dtype=bool)
    >>> res = smooth_trajectory(t, R, p, v, 0 * v, ok, ok)
    >>> bool(np.allclose(res.p_w_b, p, atol=1e-6)), res.status[0]
    (True, np.str_('measured'))
    """
    cfg = SmoothConfig() if config is None else config
    t, R_w_b, p_w_b, v_b, omega_b, pose_ok, vel_ok = _checked(
        t_s, R_w_b, p_w_b, v_b, omega_b, pose_ok, velocity_ok
    )
    n = t.shape[0]
    if n == 0 or not pose_ok.any():
        return _empty(n, cfg)
    cov_th, cov_p, cov_vb, cov_w = _measurement_covs(
        R_w_b, p_w_b, v_b, omega_b, pose_ok, vel_ok, pose_cov, velocity_cov, cfg.noise_window
    )
    chunks = _plan(cfg, n)
    # Attitude: error-state RTS passes, each linearized at the previous solution.
    rot_refs = [_reference_rotations(t, R_w_b, pose_ok)]
    rscale = (pose_cov is None, velocity_cov is None)
    auto = (3,) if cfg.gyro_std_radps2 is not None else (3, 2)
    orders = (cfg.gyro_order,) if cfg.gyro_order else auto
    fits = []
    compiled = isinstance(chunks, Pieces)
    geom = _rotation_geometry(t, rot_refs[0], R_w_b, pose_ok, compiled)
    for order in orders:  # auto: the angular motion model of the higher likelihood
        prob = _rotation_problem(geom, omega_b, cov_th, cov_w, pose_ok, vel_ok, order)
        fits.append((prob, *_fit_or_given(prob, cfg.gyro_std_radps2, (-8.0, 4.0), cfg, rscale, 1)))
    best = int(np.argmax([-np.inf if np.isnan(f[0].loglik) else f[0].loglik for f in fits]))
    rprob, q_g, rfac = fits[best]
    order = orders[best]

    def relinearize(x: FloatArray) -> _Problem:
        rot_refs.append(project_rotations(rot_refs[-1] @ exp_so3(x[:, :3])))
        geom = _rotation_geometry(t, rot_refs[-1], R_w_b, pose_ok, compiled)
        return _rotation_problem(geom, omega_b, cov_th, cov_w, pose_ok, vel_ok, order)

    cov_th, cov_w = cov_th * rfac[:, 0, None, None], cov_w * rfac[:, 1, None, None]
    rprob = rprob.scaled(rfac)
    reweight = _reweighter(t, q_g, rprob, cfg, order)
    xr, Pr, rex, rprob, q_used, kept = _smooth_robust(  # order 2: rates gated with their pose
        rprob, q_g, chunks, cfg.gate, relinearize, 1 + cfg.iterations,
        reweight, (1, 0) if order == 2 else None, score_blocks=(1,),  # the weights: by the rates
    )  # fmt: skip
    R_s = project_rotations(rot_refs[-1] @ exp_so3(xr[:, :3]))
    # Translation: linear, with v_w = R_s v_b (covariance rotated alike), positions relative to
    # the first measured one.
    v_w = np.einsum("nij,nj->ni", R_s, np.where(vel_ok[:, None], v_b, 0.0))
    cov_vw = R_s @ cov_vb @ np.swapaxes(R_s, -1, -2)
    pos_ok = pose_ok & ~rex[:, 0]  # a rejected attitude rejects its pose
    p0 = p_w_b[np.argmax(pos_ok)] if pos_ok.any() else np.zeros(3)
    tprob = _translation_problem(t, p_w_b - p0, v_w, cov_p, cov_vw, pos_ok, vel_ok)
    q_j, tfac = _fit_or_given(tprob, cfg.accel_std_mps2, (-8.0, 5.0), cfg, rscale)
    tprob = tprob.scaled(tfac)
    xt, Pt, tex, *_ = _smooth_robust(tprob, q_j, chunks, cfg.gate, passes=2)
    xt[:, :3] += p0
    gated = pose_ok & (rex[:, 0] | tex[:, 0])
    measured = pose_ok & ~gated
    status = _status(t, pose_ok, gated, measured, cfg.max_bridge_s)
    vel_gated = int(np.count_nonzero(rex[:, 1] | tex[:, 1]))
    res = _assemble(R_s, (xr, Pr), (xt, Pt), status, (q_j, q_used), cfg, vel_gated)
    weights = "none" if reweight is None or cfg.process_dof is None else PROCESS_WEIGHTS[kept[0]]
    return dataclasses.replace(
        res, gyro_order=order, process_weights=weights, gyro_cv_level=kept[1]
    )


def project_rotations(R: FloatArray) -> FloatArray:
    """Re-orthonormalized rotation matrices ``(..., 3, 3)`` (products of a few rotations).

    One Newton-Schulz step of the polar decomposition, ``R (3 I - R^T R) / 2``: for ``R``
    within ``eps`` of a rotation, the nearest rotation to ``O(eps^2)`` (the smoother's
    ``R_ref exp(delta)`` are within about 1e-15).
    """
    return 0.5 * R @ (3.0 * np.eye(3) - np.swapaxes(R, -1, -2) @ R)


def _assemble(
    R_s: FloatArray, rot: tuple[FloatArray, FloatArray], tra: tuple[FloatArray, FloatArray],
    status: NDArray[np.str_], qs: tuple[FloatArray, FloatArray], cfg: SmoothConfig, vel_gated: int,
) -> SmoothResult:  # fmt: skip
    (xr, Pr), (xt, Pt), (q_j, q_g) = rot, tra, qs
    n = R_s.shape[0]
    Rt = np.swapaxes(R_s, -1, -2)
    v_b = np.einsum("nij,nj->ni", Rt, xt[:, 3:6])
    pose_cov = np.zeros((n, 6, 6))
    pose_cov[:, :3, :3] = Pr[:, :3, :3]
    pose_cov[:, 3:, 3:] = Pt[:, :3, :3]
    vel_cov = np.zeros((n, 6, 6))
    vel_cov[:, :3, :3] = Rt @ Pt[:, 3:6, 3:6] @ R_s
    vel_cov[:, 3:, 3:] = Pr[:, 3:6, 3:6]
    bad = status == "unbridged"
    out = [R_s.copy(), xt[:, :3].copy(), v_b, xr[:, 3:6].copy(), pose_cov, vel_cov]
    for a in out:
        a[bad] = np.nan
    counts = {s: int(np.count_nonzero(status == s)) for s in SMOOTH_STATUS}
    counts["velocity_gated"] = vel_gated
    q = quat_wxyz_from_matrix(np.where(bad[:, None, None], np.eye(3), R_s))
    q[bad] = np.nan
    return SmoothResult(
        R_w_b=out[0], q_w_b=q, p_w_b=out[1], v_b=out[2], omega_b=out[3],
        pose_cov=out[4], velocity_cov=out[5], status=status,
        accel_std_mps2=float(np.sqrt(np.median(q_j))),
        gyro_std_radps2=float(np.sqrt(np.median(q_g))),
        accel_std_range=(float(np.sqrt(q_j.min())), float(np.sqrt(q_j.max()))),
        gyro_std_range=(float(np.sqrt(q_g.min())), float(np.sqrt(q_g.max()))),
        fitted={"accel_std_mps2": cfg.accel_std_mps2 is None,
                "gyro_std_radps2": cfg.gyro_std_radps2 is None},
        counts=counts,
    )  # fmt: skip


def _empty(n: int, cfg: SmoothConfig) -> SmoothResult:
    nan3 = np.full((n, 3), np.nan)
    return SmoothResult(
        R_w_b=np.full((n, 3, 3), np.nan), q_w_b=np.full((n, 4), np.nan), p_w_b=nan3,
        v_b=nan3.copy(), omega_b=nan3.copy(), pose_cov=np.full((n, 6, 6), np.nan),
        velocity_cov=np.full((n, 6, 6), np.nan), status=np.full(n, "unbridged", dtype="<U9"),
        accel_std_mps2=float(cfg.accel_std_mps2 or np.nan),
        gyro_std_radps2=float(cfg.gyro_std_radps2 or np.nan),
        fitted={"accel_std_mps2": False, "gyro_std_radps2": False},
        counts={**dict.fromkeys(SMOOTH_STATUS, 0), "unbridged": n, "velocity_gated": 0},
    )  # fmt: skip
