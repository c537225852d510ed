"""Min/max decimation (:mod:`vislog.viz.decimate`) against a plain per-bucket loop."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vislog.viz.decimate import minmax_indices, status_indices, union_indices


def _loop_oracle(y: np.ndarray, n_out: int) -> set[int]:
    """The same rule written as a loop: buckets of the finite samples, argmin/argmax in each."""
    finite = [i for i in range(y.size) if np.isfinite(y[i])]
    if len(finite) <= n_out:
        return set(finite)
    nb = n_out // 2 - 1
    edges = [k * len(finite) // nb for k in range(nb + 1)]
    keep = {finite[0], finite[-1]}
    for b in range(nb):
        part = finite[edges[b] : edges[b + 1]]
        vals = [y[i] for i in part]
        keep.add(part[min(range(len(part)), key=lambda j: (vals[j], j))])
        keep.add(part[max(range(len(part)), key=lambda j: (vals[j], j))])
    return keep


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(min_value=1, max_value=3000),
    n_out=st.integers(min_value=4, max_value=400),
    seed=st.integers(min_value=0, max_value=2**32 - 1),
    nan_fraction=st.sampled_from([0.0, 0.1, 0.9]),
)
def test_minmax_keeps_each_bucket_s_extremes(
    n: int, n_out: int, seed: int, nan_fraction: float
) -> None:
    rng = np.random.default_rng(seed)
    y = np.cumsum(rng.normal(size=n))
    y[rng.random(n) < nan_fraction] = np.nan
    idx = minmax_indices(y, n_out)
    assert idx.size <= n_out and np.all(np.diff(idx) > 0)
    assert set(idx.tolist()) == _loop_oracle(y, n_out)  # ties: the first min, the last max
    fin = y[np.isfinite(y)]
    if fin.size:
        assert np.max(y[idx]) == np.max(fin) and np.min(y[idx]) == np.min(fin)


def test_a_one_frame_spike_survives_a_100_fold_reduction() -> None:
    rng = np.random.default_rng(3)
    y = rng.normal(scale=0.01, size=100_000)
    y[73_421] = 5.0
    y[12_000] = -4.0
    idx = minmax_indices(y, 1000)
    assert idx.size <= 1000
    assert {73_421, 12_000, 0, 99_999} <= set(idx.tolist())


def test_union_draws_every_series_of_a_trace_at_the_same_samples() -> None:
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=5000), rng.normal(size=5000)
    idx = union_indices(a, b, n_out=100)
    assert set(minmax_indices(a, 100)) | set(minmax_indices(b, 100)) == set(idx.tolist())


def test_status_keeps_every_change() -> None:
    s = np.full(50_000, "ok", dtype=object)
    s[[10, 20_001, 20_002, 49_998]] = "too_few_points"
    idx = set(status_indices(s, 200).tolist())
    for k in (10, 20_001, 20_002, 49_998):
        assert {k - 1, k, k + 1} <= idx
    assert len(idx) <= 200 + 16
    assert status_indices(s[:100], 200).tolist() == list(range(100))
