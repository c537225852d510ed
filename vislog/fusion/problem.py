"""A linear smoothing problem over a whole log, and the fit of its noise (:mod:`vislog.fusion`).

:class:`_Problem` holds the per-frame transitions, process noise (unit density), measurements
and their covariances of one of the smoother's two linear problems (attitude error state,
translation); it cuts them into chunks for :func:`vislog.fusion.rts.rts_smooth` and fits the
process noise and the measurement factors by maximum likelihood (:meth:`_Problem.fit`).
"""

from __future__ import annotations

import dataclasses
import queue
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vislog.fusion.motion import integrator_chain_3d
from vislog.fusion.rts import rts_smooth

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__: list[str] = []

_CHI2_3_MEDIAN = 2.366  # median of chi-square with 3 degrees of freedom


def full_transitions(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int
) -> tuple[FloatArray, FloatArray]:
    """``A (..., n, n)`` and unit-density ``Q0`` of the compact form (``n = 3 order``).

    The integrator chain of :func:`~vislog.fusion.motion.integrator_chain_3d` with its first
    block row ``[E, J dt, J dt^2/2]`` (order 2: ``[E, J dt]``); the same numbers as the
    compiled kernels' (:func:`vislog.fusion._compiled.rts_sequence`).
    """
    A, Q0 = integrator_chain_3d(dt, order)
    A = np.array(A)  # writable (the chain may share its rows between equal steps)
    A[..., :3, :3] = E
    A[..., :3, 3:6] = J * dt[..., None, None]
    if order == 3:
        A[..., :3, 6:9] = J * (0.5 * dt**2)[..., None, None]
    return A, Q0


class Scratch:
    """The compiled passes' work arrays, one set per thread at a time, kept between passes.

    The sets (:func:`vislog.fusion._compiled.rts_sequence`'s ``work``, about 1.4 kB a frame of
    a piece) are handed out and back: a log's passes and pieces fault in at most one set per
    thread, whatever their number.
    """

    def __init__(self) -> None:
        self._free: queue.SimpleQueue[dict[str, FloatArray]] = queue.SimpleQueue()

    def take(self) -> dict[str, FloatArray]:
        """A free set (empty the first time)."""
        try:
            return self._free.get_nowait()
        except queue.Empty:
            return {}

    def give(self, scratch: dict[str, FloatArray]) -> None:
        """Hand a set back."""
        self._free.put(scratch)


@dataclass(frozen=True)
class Pieces:
    """How the compiled engine cuts a log: pieces of ``core`` frames, ``margin`` on each side.

    The pieces depend on the log's length only (never on ``workers``): the result is the same
    bit for bit for any number of threads (and, on another CPU, to rounding: the kernels may
    fuse multiply-adds); ``workers`` threads smooth them at once (the compiled kernels
    release the GIL). A log of at most ``core + 2 margin`` frames is one piece. ``scratch``:
    the passes' work arrays, shared by every pass that uses these pieces.
    """

    core: int
    margin: int
    workers: int = 1
    scratch: Scratch = field(default_factory=Scratch, compare=False, repr=False)

    def ranges(self, F: int) -> list[tuple[int, int, int, int]]:
        """``(lo, hi, keep_lo, keep_hi)`` per piece: frames ``lo:hi`` smoothed, ``keep_lo:keep_hi`` kept."""
        if self.core + 2 * self.margin >= F:
            return [(0, F, 0, F)]
        out = []
        for s in range(0, F, self.core):
            e = min(F, s + self.core)
            out.append((max(0, s - self.margin), min(F, e + self.margin), s, e))
        return out


@dataclass
class _Problem:
    """A linear smoothing problem over the whole log (``F`` frames, blocks of 3 measurements).

    Transitions in compact form (:func:`full_transitions`; :func:`rts_sequence`): the
    integrator chain of ``order`` blocks of 3 with the first block row ``[E, J dt, J dt^2/2]``.
    """

    E: FloatArray  # (F, 3, 3)
    J: FloatArray  # (F, 3, 3)
    dt: FloatArray  # (F,)
    order: int  # 2 or 3 (n = 3 order)
    c: FloatArray  # (F, n)
    z: FloatArray  # (F, B, 3)
    R: FloatArray  # (F, B, 3, 3)
    valid: BoolArray  # (F, B)
    P0: FloatArray  # (n, n)
    loglik: float = np.nan  # of the data at the fitted noise (set by fit)

    def batch(
        self, idx: NDArray[np.intp], real: BoolArray, exclude: BoolArray | None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, BoolArray]:
        """``E, J, dt, c, z, R, valid`` gathered into chunks ``idx`` ``(C, L)``, time-major
        ``(L, C, ...)``.

        Padding (``~real``): identity transition (``E = I``, ``dt = 0``), no process noise,
        no measurement.
        """
        it, rt = idx.T, real.T
        E: FloatArray = self.E[it]
        dt: FloatArray = self.dt[it]
        c: FloatArray = self.c[it]
        if not rt.all():
            E[~rt] = np.eye(3)
            dt[~rt] = 0.0
            c[~rt] = 0.0
        valid = self.valid if exclude is None else self.valid & ~exclude
        use: BoolArray = valid[it] & rt[..., None]
        return E, self.J[it], dt, c, self.z[it], self.R[it], use

    def solve(
        self, q: FloatArray, chunks: tuple[NDArray[np.intp], BoolArray, BoolArray] | Pieces,
        exclude: BoolArray | None,
    ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """Smoothed ``x (F, n)`` and ``P (F, 3B, 3B)`` at process noise ``q`` ``(F,)`` per step.

        ``P``: the covariance of the measured states (the first ``3 B``). ``chunks``
        :class:`Pieces`: compiled recursions (:func:`vislog.fusion._compiled.rts_sequence`),
        one per piece, in threads; else the batched numpy recursion over those chunks
        (:func:`chunk_index`).
        """
        valid = self.valid if exclude is None else self.valid & ~exclude
        if isinstance(chunks, Pieces):
            return self._solve_pieces(q, chunks, valid, chunks.scratch)
        idx, real, keep = chunks
        E, J, dt, c, z, R, valid = self.batch(idx, real, exclude)
        A, Q = full_transitions(E, J, dt, self.order)
        Q = Q * q[idx.T][..., None, None]
        C, n, F = idx.shape[0], 3 * self.order, self.dt.shape[0]
        res = rts_smooth(A, c if c.any() else None, Q, np.zeros((C, n)), np.broadcast_to(self.P0, (C, n, n)),
                         z, R, valid, needed=np.asarray(keep.any(axis=0), dtype=bool))  # fmt: skip
        x = np.empty((F, n))
        P = np.empty((F, n, n))
        kt = keep.T
        x[idx.T[kt]] = res.x[kt]
        P[idx.T[kt]] = res.P[kt]
        m = 3 * self.valid.shape[1]
        return x, np.ascontiguousarray(P[:, :m, :m])

    def _solve_pieces(
        self, q: FloatArray, pieces: Pieces, valid: BoolArray, work: Scratch
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`solve` by compiled recursions over ``pieces`` (threads), each writing its
        kept rows into the whole log's arrays (disjoint rows: no copies, no races)."""
        from vislog.fusion._compiled import rts_sequence  # numba: loaded when first used

        F = self.dt.shape[0]
        ranges = pieces.ranges(F)
        x = np.empty((F, 9))
        P = np.empty((F, 6, 6))

        def one(i: int) -> None:
            lo, hi, k0, k1 = ranges[i]
            sl = slice(lo, hi)
            scratch = work.take()
            try:
                rts_sequence(self.E[sl], self.J[sl], self.dt[sl], self.order, self.c[sl], q[sl],
                             self.P0, self.z[sl], self.R[sl], valid[sl], scratch,
                             out=(x[k0:k1], P[k0:k1]), keep=(k0 - lo, k1 - lo))  # fmt: skip
            finally:
                work.give(scratch)

        if len(ranges) == 1:
            one(0)
        else:
            with ThreadPoolExecutor(max_workers=max(1, min(pieces.workers, len(ranges)))) as ex:
                list(ex.map(one, range(len(ranges))))
        return x[:, : 3 * self.order], P

    def fit(
        self, lo: float, hi: float, fit_frames: int, scale_blocks: tuple[bool, ...],
        window: int = 128, local: bool = True, consistent: int | None = None,
        engine: str = "compiled",
    ) -> tuple[float, list[float], FloatArray, FloatArray, FloatArray]:  # fmt: skip
        """Maximum-likelihood ``q`` and variance factors of the data-driven measurement blocks.

        Robust innovation likelihood of the forward filter (:mod:`vislog.fusion.rts`) on
        windows of ``window`` frames spread over the log (at most ``fit_frames`` frames in
        all); coordinate ascent on log grids: ``q`` in ``[10^lo, 10^hi]``, then each block of
        ``scale_blocks`` in ``[0.01, 10]`` (a white component of the motion itself inflates
        the difference-based noise estimate; the likelihood tells it apart from measurement
        noise). With ``local``, the same again per window (each window's own likelihood):
        the motion of a landing is not stationary (a controller's transient, then a calm
        descent), and the difference-based noise estimate takes a violent motion for noise
        where it happens (third differences of jumpy body rates); one density and one
        factor for the whole log would smooth the violent part away. Last, per window, the
        innovations of block ``consistent`` (if given: the body rates) must be consistent with their
        predicted covariances: where the median of their NIS exceeds the median of
        chi-square with 3 dof (2.366), the model cannot follow the motion (a robust
        likelihood takes true jumps of the body rates for outliers), and ``q`` is raised by
        half decades until it is (Bar-Shalom et al., sec. 5.4: the NIS test). ``engine``:
        the windows' filters compiled (:func:`~vislog.fusion._compiled.filter_loglik`) or in
        batched numpy (:func:`~vislog.fusion.rts.rts_smooth`); the same numbers.

        Returns
        -------
        q : float
            The whole-log maximum-likelihood density (with ``local``: the windows' median).
        factors : list of float
            Per measurement block (alike).
        centres : (W,) float
            Frame index of each window's centre.
        q_local : (W,) float
            Each window's maximum-likelihood density (``self.loglik``: the data's
            log-likelihood at these, before the consistency step).
        factors_local : (W, B) float
            Each window's measurement-block factors (ones where not fitted).
        """
        F, B = self.dt.shape[0], self.valid.shape[1]
        w = min(window, F)
        nw = max(1, min(fit_frames // w, F // w))
        starts = np.linspace(0, F - w, nw).astype(np.intp)
        idx = starts[:, None] + np.arange(w)[None]
        arrays = self.batch(idx, np.ones_like(idx, dtype=bool), None)
        wm = lambda a: np.ascontiguousarray(np.swapaxes(a, 0, 1))  # noqa: E731 (window-major)
        E, J, dt, c, z, R, valid = (wm(a) for a in arrays)
        burn = min(16, w // 4)  # the diffuse prior's transient: not in the likelihood
        if engine == "compiled":
            from vislog.fusion._compiled import filter_loglik as windows
        else:
            windows = _filter_loglik_numpy

        def run(
            lq: FloatArray, ls: list[FloatArray], with_nis: bool = False
        ) -> tuple[FloatArray, FloatArray]:
            """Log-likelihood ``(W, G)`` and NIS ``(W, G, w, B)``; arguments (G,) or (W, G)."""
            G = max(np.shape(x)[-1] for x in [lq, *ls])
            grid = lambda x: 10.0 ** np.broadcast_to(x, (nw, G))  # noqa: E731
            fac = np.stack([grid(x) for x in ls], -1)
            ll, nis = windows(E, J, dt, self.order, c, self.P0, z, R, valid, grid(lq), fac,
                              loglik_from=burn, block_nis=with_nis)  # fmt: skip
            return ll, (nis if nis is not None else np.empty((nw, G, 0, B)))

        def loglik(lq: FloatArray, ls: list[FloatArray]) -> FloatArray:
            return run(lq, ls)[0]

        def search(f: Callable[[FloatArray], FloatArray], a: float, b: float) -> FloatArray:
            """Per window: the best of a coarse grid on [a, b], then of a fine one around it."""
            grid = np.linspace(a, b, 8)
            best = grid[np.argmax(f(np.broadcast_to(grid, (nw, 8))), axis=1)]
            step = grid[1] - grid[0]
            fine = best[:, None] + np.linspace(-step, step, 5)[None]
            return np.clip(fine[np.arange(nw), np.argmax(f(fine), axis=1)], a, b)

        def ascent(whole: bool) -> tuple[FloatArray, list[FloatArray]]:
            """Coordinate ascent, for the whole log (summed windows) or per window."""
            lq, ls = np.full(nw, 0.5 * (lo + hi)), [np.zeros(nw) for _ in range(B)]
            col = lambda x: x[:, None]  # noqa: E731

            def agg(ll: FloatArray) -> FloatArray:
                return np.broadcast_to(ll.sum(0), ll.shape) if whole else ll

            lq = search(lambda g: agg(loglik(g, [col(x) for x in ls])), lo, hi)
            for b in range(B):
                if scale_blocks[b]:

                    def with_b(g: FloatArray, b: int = b) -> FloatArray:
                        lsb = [col(x) for x in ls]
                        lsb[b] = g
                        return agg(loglik(col(lq), lsb))

                    ls[b] = search(with_b, -2.0, 1.0)
            if not whole and any(scale_blocks):  # q again at the window's own factors
                lq = search(lambda g: loglik(g, [col(x) for x in ls]), lo, hi)
            return lq, ls

        if local:
            llq, lls = ascent(False)
            glq, gls = np.full(1, np.median(llq)), [np.full(1, np.median(x)) for x in lls]
        else:
            glq, gls = ascent(True)
            llq, lls = glq, gls
        self.loglik = float(loglik(llq[:, None], [x[:, None] for x in lls]).sum())
        if (
            local and consistent is not None
        ):  # the innovations' consistency: raise q where the model cannot follow
            cand = np.minimum(llq[:, None] + np.arange(0.0, 4.01, 0.5)[None], hi)
            nis = run(cand, [x[:, None] for x in lls], True)[1][..., burn:, consistent]
            med = np.nanmedian(nis, axis=-1)  # (W, G)
            good = ~(med > _CHI2_3_MEDIAN)  # NaN (no measurement): nothing to raise for
            first = np.where(good.any(axis=1), np.argmax(good, axis=1), cand.shape[1] - 1)
            llq = cand[np.arange(nw), first]
        centres = starts + 0.5 * (w - 1)
        centres_f: FloatArray = np.asarray(centres, dtype=np.float64)
        return (float(10.0 ** glq[0]), [float(10.0 ** x[0]) for x in gls], centres_f,
                10.0**llq, np.stack([10.0**x for x in lls], 1))  # fmt: skip

    def scaled(self, factors: FloatArray) -> _Problem:
        """The problem with block ``b``'s measurement covariances times ``factors[:, b]``."""
        f = np.broadcast_to(np.asarray(factors, dtype=np.float64), self.valid.shape)
        return dataclasses.replace(self, R=self.R * f[:, :, None, None])


def _filter_loglik_numpy(
    E: FloatArray, J: FloatArray, dt: FloatArray, order: int, c: FloatArray, P0: FloatArray,
    z: FloatArray, R: FloatArray, valid: BoolArray, q: FloatArray, fac: FloatArray, *,
    loglik_from: int = 0, block_nis: bool = False,
) -> tuple[FloatArray, FloatArray | None]:  # fmt: skip
    """:func:`vislog.fusion._compiled.filter_loglik` by the batched numpy filter (same
    arguments, window-major), all ``C x G`` sequences in one :func:`rts_smooth` call."""
    C, L = dt.shape
    n = 3 * order
    G, B = q.shape[1], valid.shape[-1]
    A, Q0 = full_transitions(E, J, dt, order)
    rep = lambda a: np.repeat(np.swapaxes(a, 0, 1), G, axis=1)  # noqa: E731 (time-major, C*G)
    Qg = rep(Q0) * q.reshape(-1)[:, None, None]
    Rg = rep(R) * fac.reshape(C * G, B)[:, :, None, None]
    res = rts_smooth(rep(A), rep(c) if c.any() else None, Qg, np.zeros((C * G, n)),
                     np.broadcast_to(P0, (C * G, n, n)), rep(z), Rg, rep(valid), smooth=False,
                     loglik_from=loglik_from, block_nis=block_nis)  # fmt: skip
    nis = None
    if block_nis:
        assert res.nis is not None
        nis = res.nis.reshape(L, C, G, B).transpose(1, 2, 0, 3)
    return res.loglik.reshape(C, G), nis
