"""Decimation of long series for display: min/max per bucket, so spikes survive.

A page that draws every frame of a 100,000-frame flight is slow to open and large on disk, so
the HTML report (:mod:`vislog.viz.html_report`) draws at most about ``n_out`` points per trace.
The reduction is the min/max one (as in the M4 and MinMaxLTTB preselection of Van Der Donckt
et al., 2023): the finite samples are cut into ``n_out // 2 - 1`` buckets of (nearly) equal
count in their time order, and from each bucket the sample with the smallest and the one with
the largest value are kept, with the first and the last finite sample. So the extremes of
every bucket, and a one-frame spike in particular, are on the page; the CSV outputs keep every
frame. Status series keep every change of status (:func:`status_indices`). numpy only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DEFAULT_POINTS", "minmax_indices", "status_indices", "union_indices"]

IndexArray = NDArray[np.intp]

#: Points per trace the report draws at most (about; the union of a band's traces may hold more).
DEFAULT_POINTS = 2000


def minmax_indices(y: ArrayLike, n_out: int = DEFAULT_POINTS) -> IndexArray:
    """Indices (sorted, into ``y``) of the finite samples to draw: min and max per bucket.

    Parameters
    ----------
    y : (F,) array_like of float
        The series in time order (NaN/inf samples are never kept: they are gaps).
    n_out : int
        The largest number of indices returned (>= 4).

    Returns
    -------
    (K,) intp
        ``K <= n_out``. Every finite index when there are at most ``n_out``; otherwise the first
        and the last finite sample and, for each of ``B = n_out // 2 - 1`` buckets of
        consecutive finite samples (of ``m``, bucket ``b`` holds ``b m // B`` to
        ``(b + 1) m // B - 1``), its argmin and argmax. The global minimum and maximum are
        always kept.
    """
    if n_out < 4:
        raise ValueError(f"n_out must be >= 4, got {n_out}")
    v = np.asarray(y, dtype=np.float64).ravel()
    finite = np.flatnonzero(np.isfinite(v))
    m = finite.size
    if m <= n_out:
        return finite.astype(np.intp)
    n_buckets = n_out // 2 - 1
    edges = (np.arange(n_buckets + 1, dtype=np.intp) * m) // n_buckets  # exact integers
    bucket = np.repeat(np.arange(n_buckets), np.diff(edges))
    vals = v[finite]
    order = np.lexsort((vals, bucket))  # by bucket, then by value within it
    lows = order[edges[:-1]]
    highs = order[edges[1:] - 1]
    keep = np.concatenate([[0, m - 1], lows, highs])
    return finite[np.unique(keep)].astype(np.intp)


def union_indices(*series: ArrayLike, n_out: int = DEFAULT_POINTS) -> IndexArray:
    """The union of :func:`minmax_indices` of several series of one trace (x, y, z of a 3-D
    path; a value and its 1σ band), so that all are drawn at the same samples. At most
    ``len(series) * n_out`` indices."""
    parts = [minmax_indices(s, n_out) for s in series]
    if not parts:
        return np.zeros(0, dtype=np.intp)
    return np.unique(np.concatenate(parts)).astype(np.intp)


def status_indices(status: ArrayLike, n_out: int = DEFAULT_POINTS) -> IndexArray:
    """Indices of a per-frame status series to draw: every change of status and its neighbour
    frame (the first and last frame of each run), plus ``n_out`` evenly spaced frames; when the
    changes alone exceed ``4 n_out`` (a status flickering every frame), ``4 n_out`` evenly spaced
    ones of them.

    Parameters
    ----------
    status : (F,) array_like of str
        One status per frame, in time order.
    """
    s = np.asarray(status).ravel()
    n = s.size
    if n <= n_out:
        return np.arange(n, dtype=np.intp)
    change = np.flatnonzero(s[1:] != s[:-1]) + 1
    keep = np.unique(np.concatenate([[0, n - 1], change, change - 1]))
    if keep.size > 4 * n_out:
        keep = keep[np.linspace(0, keep.size - 1, 4 * n_out).round().astype(np.intp)]
    even = np.linspace(0, n - 1, n_out).round().astype(np.intp)
    return np.unique(np.concatenate([keep, even])).astype(np.intp)
