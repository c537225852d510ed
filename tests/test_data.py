"""The readers' track order, checked against a sort."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vislog.data import in_frame_order


@pytest.mark.parametrize("seed", range(20))
def test_in_frame_order_means_sorted_without_repeats(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 12))
    frame = np.sort(rng.integers(0, 4, n))
    fid = rng.integers(0, 4, n)
    if seed % 2:  # sorted by (frame, id) half of the time
        order = np.lexsort((fid, frame))
        frame, fid = frame[order], fid[order]
    pairs = list(zip(frame.tolist(), fid.tolist(), strict=True))
    want = all(a < b for a, b in itertools.pairwise(pairs))
    assert in_frame_order(frame, fid) == want


def test_a_repeated_pair_is_out_of_order() -> None:
    assert in_frame_order(np.array([0, 0, 1]), np.array([0, 1, 0]))
    assert not in_frame_order(np.array([0, 0, 1]), np.array([1, 1, 0]))
    assert not in_frame_order(np.array([1, 0]), np.array([0, 1]))
    assert in_frame_order(np.zeros(0, np.int64), np.zeros(0, np.int64))
