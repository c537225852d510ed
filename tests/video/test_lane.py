"""The second lane (vislog.video._lane.SecondLane) and its use by the tile refinement.

The lane must return what the job returns wherever it ran, run a job the helper has not taken
in the caller's thread, give up on a job the helper is late with (``MISSED``: the caller does
it) and then back off, hand the helper's exception to the caller, and stop its thread when
closed. ``TileKLT.refine`` with a lane must give the results without one bit for bit: every
output pixel and every point's KLT depend only on its own tile, whichever thread did it.
"""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from vislog.video._lane import MISSED, SecondLane
from vislog.video.klt_tiles import TileKLT, tile_side

CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.01)


def _run(lane: SecondLane, job):  # what a caller does
    if lane.submit(job):
        got = lane.collect()
        return job() if got is MISSED else got
    return job()


def test_results_in_order_wherever_the_job_ran() -> None:
    with SecondLane() as lane:
        for k in range(200):
            got, where = _run(lane, lambda k=k: (k, threading.current_thread().name))
            assert got == k
            assert where in ("vislog-lane", threading.current_thread().name)
        assert lane.ran + lane.stolen + lane.missed + lane.refused == 200


def test_a_job_the_helper_has_not_taken_runs_in_the_caller() -> None:
    """Holding the lane's (re-entrant) lock keeps the helper from taking the job: collect()
    must then run it here rather than wait."""
    with SecondLane() as lane:
        with lane._cv:
            assert lane.submit(lambda: threading.current_thread().name)
            assert lane.collect() == threading.current_thread().name
        assert (lane.stolen, lane.ran) == (1, 0)
        assert _run(lane, lambda: 5) == 5  # and the lane goes on


def test_a_late_job_is_given_up_and_the_lane_backs_off() -> None:
    """A job the helper has begun and does not finish in time: collect() returns MISSED
    within a bounded wait; while the helper still runs it the lane refuses jobs, then it
    refuses the next one (back-off), then takes jobs again."""
    with SecondLane() as lane:
        gate, started = threading.Event(), threading.Event()

        def slow() -> str:
            started.set()
            gate.wait(10.0)
            return "late"

        assert lane.submit(slow)
        assert started.wait(10.0)
        t0 = time.perf_counter()
        assert lane.collect() is MISSED
        assert time.perf_counter() - t0 < 1.0  # patience about the helper's usual job time
        assert not lane.submit(lambda: 1)  # the helper is still on the dropped job
        gate.set()
        while lane._state != 0:  # the helper drops the late result and goes idle
            time.sleep(0.001)
        assert not lane.submit(lambda: 2)  # backing off: one job refused after one miss
        assert lane.submit(lambda: 3)
        got = lane.collect()
        assert got in (3, MISSED)
        assert lane.missed >= 1 and lane.refused == 2


def test_the_helpers_exception_is_raised_by_collect() -> None:
    with SecondLane() as lane:

        def boom() -> None:
            raise ValueError("from the lane")

        assert lane.submit(boom)
        while lane._state == 1:  # until the helper has taken it
            time.sleep(0.001)
        while lane._state == 2:  # and finished it
            time.sleep(0.001)
        with pytest.raises(ValueError, match="from the lane"):
            lane.collect()
        assert _run(lane, lambda: 7) == 7  # still usable


def test_misuse_and_close() -> None:
    lane = SecondLane(name="vislog-test-lane")
    with pytest.raises(RuntimeError, match="no job"):
        lane.collect()
    with lane._cv:
        assert lane.submit(lambda: 1)
        with pytest.raises(RuntimeError, match="not collected"):
            lane.submit(lambda: 2)
        assert lane.collect() == 1
    lane.close()
    assert not any(t.name == "vislog-test-lane" for t in threading.enumerate())
    with pytest.raises(RuntimeError, match="closed"):
        lane.submit(lambda: 3)


@pytest.fixture(scope="module")
def scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A textured 640x480 reference, a homography into a frame, and 50 points."""
    rng = np.random.default_rng(3)
    ref = np.asarray(cv2.GaussianBlur(rng.integers(0, 256, (480, 640), np.uint8), (0, 0), 2.0))
    H = np.array([[0.9, 0.08, 20.0], [-0.07, 0.92, 12.0], [2e-5, -1e-5, 1.0]])
    gray = np.asarray(cv2.warpPerspective(ref, H, (640, 480), flags=cv2.INTER_LINEAR))
    p = rng.uniform([40, 40], [600, 440], (50, 2))  # frame pixels
    # tiles across the frame's edge, in the caller's rows and in the lane's
    p[[0, 5, 44, 49]] = [[12.3, 200.6], [630.2, 100.4], [300.7, 9.8], [320.1, 472.5]]
    return ref, H, gray, p  # type: ignore[return-value]


@pytest.mark.parametrize("n", [50, 41, 9, 8])
def test_tiles_with_a_lane_equal_tiles_without(scene, n: int) -> None:
    ref, H, gray, p = scene
    pred = p[:n] + np.array([0.7, -0.4])
    klt = TileKLT(21, 6, CRITERIA)
    alone = klt.refine(ref, H, gray, pred, pred)
    assert np.isfinite(alone[0]).all() and alone[2].mean() > 0.5  # a real refinement
    with SecondLane() as lane:
        for _ in range(3):
            both = klt.refine(ref, H, gray, pred, pred, lane=lane)
            for a, b in zip(alone, both, strict=True):
                assert np.array_equal(a, b, equal_nan=True)
        jobs = lane.ran + lane.stolen + lane.missed + lane.refused
        assert jobs == (3 if n > 8 else 0)  # a job a call; one row: none
    half = tile_side(21, 6) // 2
    edge = ((pred < half) | (pred > [639 - half, 479 - half])).any(axis=1)
    assert edge[0] and edge[5] and (n < 50 or (edge[44] and edge[49]))
