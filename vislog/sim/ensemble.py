"""Lockstep ensembles: many closed-loop flights side by side on one core.

A campaign flies the same landing for many seeds (and conditions). :func:`run_lockstep`
advances ``S`` flights side by side: each flight is the unchanged
:func:`vislog.sim.closed_loop.run_closed_loop` (the same dynamics, controller, camera
simulation and arithmetic as a single run), and whenever every flight still in the air has
taken its next camera frame, those frames are estimated, each by its observer's one-frame call
(:func:`vislog.estimation.frame.estimate_frame`, as in a single run). A flight that ends
(touchdown, time limit, divergence) leaves the ensemble; the others go on without it.

**Exactness.** Each flight's :class:`~vislog.sim.closed_loop.SimResult` equals, bit for bit, the
result of flying it alone (``tests/sim/test_ensemble.py``): its frames are estimated by the same
call as alone, and randomness stays per flight (each observer draws from its own seeded
generator, in the order of its own flight). (The frames of a round were once estimated as one
batch, when a one-frame call cost several times a batch's share; the one-frame path removed
that difference.)

The flights are greenlets (:mod:`greenlet`: coroutines that switch without threads, locks or
the GIL) on one core: the ensemble is about the compiled steps, not about cores; for cores run several
ensembles in processes (``vislog campaign``). Their RK4 steps run in the numba kernel
(``run_closed_loop(..., compiled=True)``, :mod:`vislog.sim._rk4_compiled`): the same operations
in the same order, so the same bits as the Python steps of a single run, at a fraction of their
cost; loading it costs about 0.5 s once per process.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from vislog.data import Reference
from vislog.sim.camera_sim import FrameMeasurement
from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.observers import VisionSetup, build_observer
from vislog.sim.observers.base import Observer, VisionObserverBase
from vislog.sim.pad import Pad
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario

__all__ = ["run_ensemble", "run_lockstep"]


def run_lockstep(
    flights: Sequence[tuple[Scenario, Observer]],
    params: HelicopterParams = HelicopterParams(),  # noqa: B008 (frozen, immutable default)
    *,
    compiled: bool = True,
) -> list[SimResult]:
    """Fly ``flights`` (scenario, observer) in lockstep; each result equals its single run.

    Parameters
    ----------
    flights : sequence of (Scenario, Observer)
        Each as it would be passed to :func:`vislog.sim.closed_loop.run_closed_loop`; the
        observers must be distinct objects. Vision observers
        (:class:`~vislog.sim.observers.base.VisionObserverBase`) that share a ``reference``
        object and an equal camera have their frames estimated in one batch; other observers
        simply fly alongside.
    params : HelicopterParams
        Plant of every flight.
    compiled : bool
        RK4 steps by the compiled kernel (``run_closed_loop(..., compiled=True)``: the same
        bits, about 3x faster a step; default), or by the Python step of single runs.

    Returns
    -------
    list of SimResult
        In the order of ``flights``; bit-identical to ``run_closed_loop(scenario, observer,
        params)`` of each (module docstring).
    """
    from greenlet import greenlet  # type: ignore[import-untyped]

    n = len(flights)
    if len({id(o) for _, o in flights}) != n:
        raise ValueError("run_lockstep needs a distinct observer for every flight")
    hub = greenlet.getcurrent()
    results: list[SimResult | None] = [None] * n

    def fly(i: int) -> None:
        scenario, obs = flights[i]
        results[i] = run_closed_loop(scenario, obs, params, compiled=compiled)

    def submit(m: FrameMeasurement) -> Any:
        # Back to the hub with this frame; the hub switches back with its estimate.
        return hub.switch(m)

    lets = [greenlet(fly) for _ in range(n)]
    vision: list[VisionObserverBase | None] = []
    for _, obs in flights:
        if isinstance(obs, VisionObserverBase):
            obs.frame_estimator = submit
            vision.append(obs)
        else:
            vision.append(None)
    try:
        # Each round: resume every flight in the air with its last estimate (a fresh flight
        # starts) until it takes its next frame or ends; then estimate the round's frames.
        reply: dict[int, Any] = {i: i for i in range(n)}
        while reply:
            pending: dict[int, FrameMeasurement] = {}
            for i, value in reply.items():
                out = lets[i].switch(value)  # a flight's first switch starts fly(i)
                if isinstance(out, FrameMeasurement):
                    pending[i] = out
            reply = _estimate_round(pending, vision)
    finally:
        for vo in vision:
            if vo is not None:
                vo.frame_estimator = None
        for g in lets:
            if g and not g.dead:
                g.throw()  # GreenletExit: unwinds the flight quietly
    return [r for r in results if r is not None]


def _alone(obs: VisionObserverBase | None, m: FrameMeasurement) -> Any:
    """``obs``'s own single-frame estimate of ``m`` (what it computes outside an ensemble)."""
    assert obs is not None
    saved, obs.frame_estimator = obs.frame_estimator, None
    try:
        return obs._planar(m)
    finally:
        obs.frame_estimator = saved


def _estimate_round(
    pending: dict[int, FrameMeasurement], vision: list[VisionObserverBase | None]
) -> dict[int, Any]:
    """One round's frames, each by its observer's own one-frame call (what it computes alone).

    The one-frame path (:func:`vislog.estimation.frame.estimate_frame`) costs less a frame than
    a batch's share did, and it keeps every flight bit-identical to its single run by
    construction.
    """
    return {i: _alone(vision[i], m) for i, m in pending.items()}


def run_ensemble(
    scenario: Scenario,
    seeds: Sequence[int],
    *,
    observer: str = "vision",
    flow_noise_pxps: float | None = None,
    feature_dropout_prob: float = 0.0,
    pad: Pad | None = None,
    reference: Reference | None = None,
    params: HelicopterParams = HelicopterParams(),  # noqa: B008 (frozen, immutable default)
) -> list[tuple[SimResult, VisionSetup]]:
    """Fly ``scenario`` once per seed, in lockstep; each equals ``vislog simulate --seed K``.

    Parameters
    ----------
    scenario : Scenario
        The flight, as ``vislog simulate`` resolves it (its ``flow_noise_pxps`` is the image
        velocity noise unless ``flow_noise_pxps`` is given); ``seed`` is replaced by each seed.
    seeds : sequence of int
        One flight per seed (:func:`vislog.sim.observers.build_observer` seeds its sensors).
    observer, flow_noise_pxps, feature_dropout_prob, pad, reference
        As for :func:`~vislog.sim.observers.build_observer`. Without ``reference`` the first
        flight's reference image is shared by all (it depends on the scenario, not the seed).
    params : HelicopterParams
        Plant.

    Returns
    -------
    list of (SimResult, VisionSetup)
        Per seed, in order: the result and the observer setup (tracks, estimates, reference).
    """
    setups: list[VisionSetup] = []
    flights: list[tuple[Scenario, Observer]] = []
    for k in seeds:
        sc = dataclasses.replace(scenario, seed=int(k))
        setup = build_observer(
            observer,
            sc,
            seed=int(k),
            flow_noise_pxps=flow_noise_pxps,
            feature_dropout_prob=feature_dropout_prob,
            pad=pad,
            reference=reference,
        )
        reference = setup.reference
        pad = setup.pad
        setups.append(setup)
        flights.append((sc, setup.observer))
    results = run_lockstep(flights, params)
    return list(zip(results, setups, strict=True))
