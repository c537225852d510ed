"""Lockstep ensembles (vislog.sim.ensemble): every flight equals its single run, bit for bit.

The oracle is :func:`vislog.sim.closed_loop.run_closed_loop` on the same scenario and a freshly
built observer with the same seed: the closed loop is chaotic, so any difference in the
estimator's arithmetic or in the order of the random draws would show up in the trajectory long
before touchdown.
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

from vislog.sim import Scenario, TruthObserver, run_closed_loop
from vislog.sim.closed_loop import SimResult
from vislog.sim.ensemble import run_ensemble, run_lockstep
from vislog.sim.observers import build_observer

#: A short landing: 1 m hover point, touchdown near 3.3 s; the pad is partly out of view at the
#: start (9-23 of 36 features).
SHORT = replace(
    Scenario(),
    p_d_m=(0.0, 0.0, -1.0),
    start_offset_m=(0.3, 0.2, -0.6),
    approach_s=1.5,
    hover_until_s=1.5,
    descent_rate_mps=0.5,
    duration_s=6.0,
    flow_noise_pxps=2.0,
)

_ARRAYS = [f.name for f in fields(SimResult) if f.name not in ("touchdown", "scenario", "params")]


def _assert_same(a: SimResult, b: SimResult) -> None:
    for name in _ARRAYS:
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape, name
            assert np.array_equal(va, vb, equal_nan=True), name
        else:
            assert va == vb, name
    assert (a.touchdown is None) == (b.touchdown is None)
    if a.touchdown is not None and b.touchdown is not None:
        assert a.touchdown.time_s == b.touchdown.time_s
        assert np.array_equal(a.touchdown.position_m, b.touchdown.position_m)
        assert a.touchdown.reason == b.touchdown.reason


def _single(scenario: Scenario, seed: int, kind: str = "vision") -> tuple[SimResult, object]:
    setup = build_observer(kind, scenario, seed=seed)
    return run_closed_loop(scenario, setup.observer), setup


@pytest.mark.slow
def test_run_ensemble_equals_single_runs_for_several_seeds() -> None:
    seeds = [0, 1, 5, 11]
    ens = run_ensemble(SHORT, seeds)
    assert [r.scenario.seed for r, _ in ens] == seeds
    ends = set()
    for k, (res, setup) in zip(seeds, ens, strict=True):
        single, ssetup = _single(replace(SHORT, seed=k), k)
        _assert_same(res, single)
        # The in-loop estimator outputs (what the log stores) are identical too.
        ec, sc = setup.vision.estimate_columns(), ssetup.vision.estimate_columns()
        assert ec.keys() == sc.keys()
        for key in ec:
            assert np.array_equal(ec[key], sc[key], equal_nan=ec[key].dtype.kind == "f"), key
        assert res.outcome == "touchdown"
        ends.add(len(res.t_ns))
    # The flights end at different frames: finished flights left the ensemble early.
    assert len(ends) > 1


@pytest.mark.slow
def test_lockstep_mixes_noise_levels_durations_and_observers() -> None:
    """One ensemble of different conditions: 1 px and 3 px noise, a flight that times out
    early, a Kalman observer and a truth observer flying alongside."""
    ref = build_observer("vision", SHORT, seed=0).reference
    cases = [
        (replace(SHORT, noise_px=1.0, flow_noise_pxps=1.0, seed=3), "vision"),
        (replace(SHORT, noise_px=3.0, flow_noise_pxps=3.0, seed=4), "vision"),
        (replace(SHORT, duration_s=1.0, seed=5), "vision"),
        (replace(SHORT, seed=6), "kalman"),
    ]
    flights = []
    for sc, kind in cases:
        obs = build_observer(kind, sc, seed=sc.seed, reference=ref).observer
        flights.append((sc, obs))
    flights.append((SHORT, TruthObserver(rate_hz=100.0)))
    results = run_lockstep(flights)
    assert len(results) == len(flights)
    for (sc, kind), res in zip(cases, results, strict=False):
        single = run_closed_loop(sc, build_observer(kind, sc, seed=sc.seed).observer)
        _assert_same(res, single)
    _assert_same(results[-1], run_closed_loop(SHORT, TruthObserver(rate_hz=100.0)))
    assert results[2].outcome == "timeout" and results[0].outcome == "touchdown"


def test_lockstep_needs_distinct_observers() -> None:
    obs = TruthObserver()
    with pytest.raises(ValueError, match="distinct observer"):
        run_lockstep([(SHORT, obs), (SHORT, obs)])


class _Failing(TruthObserver):
    def __init__(self, after: int) -> None:
        super().__init__(rate_hz=30.0)
        self.left = after

    def observe(self, t_ns: int, truth: object) -> object:  # type: ignore[override]
        self.left -= 1
        if self.left < 0:
            raise RuntimeError("observer broke")
        return super().observe(t_ns, truth)  # type: ignore[arg-type]


def test_an_error_in_one_flight_ends_the_ensemble_and_is_raised() -> None:
    sc = replace(SHORT, duration_s=1.0)
    vis = build_observer("vision", sc, seed=0).observer
    with pytest.raises(RuntimeError, match="observer broke"):
        run_lockstep([(sc, vis), (sc, _Failing(after=5))])


@pytest.mark.slow
def test_robust_observers_are_estimated_frame_by_frame_and_still_equal() -> None:
    sc = replace(SHORT, duration_s=1.0)

    def robust(seed: int):  # type: ignore[no-untyped-def]
        obs = build_observer("vision", sc, seed=seed).observer
        obs.robust = True  # type: ignore[attr-defined]
        return obs

    results = run_lockstep([(sc, robust(1)), (sc, robust(2))])
    for seed, res in zip((1, 2), results, strict=True):
        _assert_same(res, run_closed_loop(sc, robust(seed)))
