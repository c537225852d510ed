"""Per-frame stacking of a long-format track log, matched to the reference image by feature id.

The estimators work on arrays over frames: ``(F, N, 2)`` image points with a ``(F, N)`` mask.
:func:`stack_tracks` turns a :class:`~vislog.data.TrackLog` (one row per observation) into such
a :class:`FrameStack`; the other functions sort, slice and join track logs for the chunked
pipeline (:mod:`vislog.estimation.pipeline`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog, in_frame_order
from vislog.estimation.flow import velocities_from_tracks

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "FrameStack",
    "concat_tracks",
    "frame_starts",
    "reference_rows",
    "slice_tracks",
    "sort_tracks",
    "stack_frame",
    "stack_tracks",
    "with_velocities",
]


@dataclass(frozen=True, slots=True)
class FrameStack:
    """Observations stacked per frame and matched to the reference; arrays ``(F, N)``.

    Attributes
    ----------
    frame, t_ns : (F,) int64
    uv_px : (F, N, 2)
        Observed pixels (NaN padding).
    ref_index : (F, N) int64
        Row of each observed feature in the reference's ``feature_ids`` (-1 where it has none,
        and in the padding): its reference pixel is ``reference.uv_px[ref_index]``.
    duv_pxps : (F, N, 2)
        Image velocities, px/s (NaN where unknown).
    mask : (F, N) bool
        True for an observation of a reference feature.
    duplicate : (F,) bool
        A feature id appears twice in the frame.
    sigma_px : (F, N) or None
        Pixel standard deviation of each observation, px (NaN where unknown and in the
        padding); None when the log has none (:attr:`~vislog.data.TrackLog.sigma_px`).
    """

    frame: IntArray
    t_ns: IntArray
    uv_px: FloatArray
    ref_index: IntArray
    duv_pxps: FloatArray
    mask: BoolArray
    duplicate: BoolArray
    sigma_px: FloatArray | None = None

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    def slice(self, start: int, stop: int) -> FrameStack:
        s = slice(start, stop)
        return FrameStack(
            frame=self.frame[s],
            t_ns=self.t_ns[s],
            uv_px=self.uv_px[s],
            ref_index=self.ref_index[s],
            duv_pxps=self.duv_pxps[s],
            mask=self.mask[s],
            duplicate=self.duplicate[s],
            sigma_px=None if self.sigma_px is None else self.sigma_px[s],
        )


def with_velocities(tracks: TrackLog) -> TrackLog:
    """``tracks`` with image velocities: its own, or computed from the tracks
    (:func:`vislog.estimation.flow.velocities_from_tracks`, over the whole log)."""
    if tracks.has_velocities:
        return tracks
    du, dv = velocities_from_tracks(
        tracks.t_ns, tracks.frame, tracks.feature_id, tracks.u_px, tracks.v_px
    )
    return replace(tracks, du_pxps=du, dv_pxps=dv)


def sort_tracks(tracks: TrackLog) -> TrackLog:
    """``tracks`` sorted by ``(frame, feature_id)`` (itself when already in that order)."""
    if in_frame_order(tracks.frame, tracks.feature_id):
        return tracks
    order = np.lexsort((tracks.feature_id, tracks.frame))

    def take(a: FloatArray | None) -> FloatArray | None:
        return None if a is None else a[order]

    return TrackLog(
        t_ns=tracks.t_ns[order],
        frame=tracks.frame[order],
        feature_id=tracks.feature_id[order],
        u_px=tracks.u_px[order],
        v_px=tracks.v_px[order],
        du_pxps=take(tracks.du_pxps),
        dv_pxps=take(tracks.dv_pxps),
        sigma_px=take(tracks.sigma_px),
    )


def frame_starts(frame: IntArray) -> IntArray:
    """Index of each frame's first observation in frame-sorted ``frame``, then ``K``; ``(F + 1,)``."""
    K = frame.shape[0]
    if K == 0:
        return np.zeros(1, dtype=np.int64)
    return np.concatenate([[0], np.flatnonzero(frame[1:] != frame[:-1]) + 1, [K]])


def slice_tracks(tracks: TrackLog, start: int, stop: int) -> TrackLog:
    """Observations ``start:stop`` of ``tracks`` (views, no copies)."""
    s = slice(start, stop)
    return TrackLog(
        t_ns=tracks.t_ns[s],
        frame=tracks.frame[s],
        feature_id=tracks.feature_id[s],
        u_px=tracks.u_px[s],
        v_px=tracks.v_px[s],
        du_pxps=None if tracks.du_pxps is None else tracks.du_pxps[s],
        dv_pxps=None if tracks.dv_pxps is None else tracks.dv_pxps[s],
        sigma_px=None if tracks.sigma_px is None else tracks.sigma_px[s],
    )


def reference_rows(reference_ids: IntArray, ids: IntArray) -> IntArray:
    """Row of each id of ``ids`` in ``reference_ids`` (its first occurrence), -1 if absent; ``(K,)``.

    Small non-negative ids (the usual numbering) go through a lookup table, others through a
    binary search.
    """
    ids = np.asarray(ids, dtype=np.int64)
    ref = np.asarray(reference_ids, dtype=np.int64)
    M = ref.size
    if M == 0 or ids.size == 0:
        return np.full(ids.size, -1, dtype=np.int64)
    lo, hi = int(ref.min()), int(ref.max())
    if lo >= 0 and hi < 4 * M + 4096 and np.unique(ref).size == M:
        table = np.full(hi + 2, -1, dtype=np.int64)
        table[ref] = np.arange(M)
        return table[np.where((ids >= 0) & (ids <= hi), ids, hi + 1)]
    order = np.argsort(ref, kind="stable")
    ref_sorted = ref[order]
    pos = np.minimum(np.searchsorted(ref_sorted, ids), M - 1)
    return np.where(ref_sorted[pos] == ids, order[pos], -1).astype(np.int64)


def stack_tracks(tracks: TrackLog, reference: Reference, *, width: int = 0) -> FrameStack:
    """Stack a long-format track log into per-frame arrays matched to the reference by id.

    Observations of ids that are not in the reference are dropped; when the log has no image
    velocities they are computed from the tracks (:mod:`vislog.estimation.flow`). ``width``
    pads the feature axis to at least that many columns (:func:`estimate_tracks` passes the
    whole log's, so that its chunks are slices of the whole log's stack).
    """
    K = tracks.n_observations
    tracks = with_velocities(tracks)
    assert tracks.du_pxps is not None and tracks.dv_pxps is not None
    du, dv = tracks.du_pxps, tracks.dv_pxps
    rows = reference_rows(reference.feature_ids, tracks.feature_id)
    fr_in, id_in = tracks.frame, tracks.feature_id
    d_fr = np.diff(fr_in)
    in_order = bool(np.all((d_fr > 0) | ((d_fr == 0) & (np.diff(id_in) >= 0))))
    # Readers return (frame, id) order already; sort only when needed.
    if in_order:
        order = None
        fr, ids_o = fr_in, id_in
        start = np.concatenate([[0], np.flatnonzero(d_fr != 0) + 1]) if K else np.zeros(0, np.int64)
        frames = fr[start]
        counts = np.diff(np.append(start, K))
    else:
        order = np.lexsort((id_in, fr_in))
        fr, ids_o = fr_in[order], id_in[order]
        frames, start, counts = np.unique(fr, return_index=True, return_counts=True)

    def take(a: NDArray[np.generic]) -> NDArray[np.generic]:
        return a if order is None else a[order]

    F = frames.size
    N = max(int(counts.max()) if F else 0, int(width))
    dup_obs = np.zeros(K, dtype=bool)
    if K > 1:
        same = (fr[1:] == fr[:-1]) & (ids_o[1:] == ids_o[:-1])
        dup_obs[1:] |= same
        dup_obs[:-1] |= same
    t_first = take(tracks.t_ns)[start] if F else np.zeros(0, np.int64)
    ref_idx: IntArray = np.asarray(take(rows), dtype=np.int64)
    m = ref_idx >= 0
    if F and np.all(counts == N):
        # Every frame has N observations: the stack is a reshape.
        duplicate = np.asarray(dup_obs.reshape(F, N).any(axis=1))
        uv = np.stack([take(tracks.u_px), take(tracks.v_px)], axis=1).reshape(F, N, 2)
        duv = np.stack([take(du), take(dv)], axis=1).reshape(F, N, 2)
        ref_index = ref_idx.reshape(F, N)
        mask = m.reshape(F, N)
        sig: FloatArray | None = None
        if tracks.sigma_px is not None:
            sig = np.asarray(take(tracks.sigma_px), dtype=np.float64).reshape(F, N)
    else:
        row = np.repeat(np.arange(F), counts)
        col = np.arange(K) - start[row]
        duplicate = np.zeros(F, dtype=bool)
        duplicate[row[dup_obs]] = True
        uv = np.full((F, N, 2), np.nan)
        ref_index = np.full((F, N), -1, dtype=np.int64)
        duv = np.full((F, N, 2), np.nan)
        mask = np.zeros((F, N), dtype=bool)
        uv[row, col, 0] = take(tracks.u_px)
        uv[row, col, 1] = take(tracks.v_px)
        duv[row, col, 0] = take(du)
        duv[row, col, 1] = take(dv)
        mask[row, col] = m
        ref_index[row, col] = ref_idx
        sig = None
        if tracks.sigma_px is not None:
            sig = np.full((F, N), np.nan, dtype=np.float64)
            sig[row, col] = take(tracks.sigma_px)
    return FrameStack(
        frame=frames.astype(np.int64),
        t_ns=t_first.astype(np.int64),
        uv_px=uv,
        ref_index=ref_index,
        duv_pxps=duv,
        mask=mask,
        duplicate=duplicate,
        sigma_px=sig,
    )


def stack_frame(
    uv_px: FloatArray,
    feature_id: IntArray,
    duv_pxps: FloatArray,
    reference: Reference,
    *,
    frame: int = 0,
    t_ns: int = 0,
    sigma_px: FloatArray | None = None,
) -> FrameStack:
    """One frame's :class:`FrameStack` (``F = 1``), without building a :class:`TrackLog`.

    ``uv_px, duv_pxps (K, 2)`` (px, px/s; NaN velocities where unknown), ``feature_id (K,)``
    and optionally ``sigma_px (K,)`` (px, NaN where unknown) of one frame: the same arrays, in the same layout, as :func:`stack_tracks` makes of the
    one-frame log (features in id order, stable; every observation kept, those the reference
    lacks masked), so :func:`~vislog.estimation.pipeline.estimate_stack` gives the same bits
    (``tests/estimation/test_planar_pipeline.py``). The closed loop's per-frame call.
    """
    ids = np.asarray(feature_id, dtype=np.int64).reshape(-1)
    order = np.argsort(ids, kind="stable")
    ids_o = ids[order]
    rows = reference_rows(reference.feature_ids, ids_o)
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    duv = np.asarray(duv_pxps, dtype=np.float64).reshape(-1, 2)
    return FrameStack(
        frame=np.array([frame], dtype=np.int64),
        t_ns=np.array([t_ns], dtype=np.int64),
        uv_px=np.ascontiguousarray(uv[order])[None],
        ref_index=rows[None],
        duv_pxps=np.ascontiguousarray(duv[order])[None],
        mask=(rows >= 0)[None],
        duplicate=np.array([bool(ids_o.size > 1 and (ids_o[1:] == ids_o[:-1]).any())]),
        sigma_px=None
        if sigma_px is None
        else np.asarray(sigma_px, dtype=np.float64).reshape(-1)[order][None],
    )


def concat_tracks(parts: list[TrackLog]) -> TrackLog:
    """Join track logs (in order); image velocities are kept only if every part has them, pixel
    sigmas if any part has them (NaN for the others' observations)."""
    if len(parts) == 1:
        return parts[0]
    vel = bool(parts) and all(p.has_velocities for p in parts)
    sig = None
    if any(p.has_sigma for p in parts):
        sig = np.concatenate(
            [p.sigma_px if p.sigma_px is not None else np.full(p.n_observations, np.nan)
             for p in parts]
        )  # fmt: skip

    def cat(name: str) -> Any:
        vals = [getattr(p, name) for p in parts]
        return np.concatenate(vals) if vals else np.zeros(0)

    return TrackLog(
        t_ns=cat("t_ns"),
        frame=cat("frame"),
        feature_id=cat("feature_id"),
        u_px=cat("u_px"),
        v_px=cat("v_px"),
        du_pxps=cat("du_pxps") if vel else None,
        dv_pxps=cat("dv_pxps") if vel else None,
        sigma_px=sig,
    )
