"""Ensembles: many closed-loop flights of one campaign condition, each equal to its single run.

A campaign flies the same landing for many seeds (and conditions). :func:`run_lockstep` flies
them one after another in one process: each flight is the unchanged
:func:`vislog.sim.closed_loop.run_closed_loop` (the same dynamics, controller, camera
simulation and one-frame estimator, :func:`vislog.estimation.estimate_frame`, as a single run),
with its RK4 steps in the numba kernel (``run_closed_loop(..., compiled=True)``,
:mod:`vislog.sim._rk4_compiled`: the same operations in the same order, so the same bits as the
Python steps of a single run, at a fraction of their cost; loading it costs about 0.5 s once per
process, which an ensemble spreads over its flights and a single run does not pay).

**Exactness.** Each flight's :class:`~vislog.sim.closed_loop.SimResult` equals, bit for bit, the
result of flying it alone (``tests/sim/test_ensemble.py``): every camera frame is estimated by
its own observer's one-frame call, as in a single run, and randomness stays per flight (each
observer draws from its own seeded generator). The flights used to advance side by side so that
a round's frames could be estimated as one batch; the one-frame path now costs less a frame than
that batch did (``docs/performance.md``), so nothing is gained by holding the flights together.

For cores, run several ensembles in processes (``vislog campaign``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from vislog.data import Reference
from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.observers import VisionSetup, build_observer
from vislog.sim.observers.base import Observer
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
    """Fly ``flights`` (scenario, observer) in one process; each result equals its single run.

    Parameters
    ----------
    flights : sequence of (Scenario, Observer)
        Each as it would be passed to :func:`vislog.sim.closed_loop.run_closed_loop`; the
        observers must be distinct objects (each holds its own flight's state and logs).
    params : HelicopterParams
        Plant of every flight.
    compiled : bool
        RK4 steps by the compiled kernel (``run_closed_loop(..., compiled=True)``: the same
        bits, about 3x faster a step; default), or by the Python step of single runs.

    Returns
    -------
    list of SimResult
        In the order of ``flights``; bit-identical to ``run_closed_loop(scenario, observer,
        params)`` of each (module docstring). An error in one flight is raised at once.
    """
    if len({id(o) for _, o in flights}) != len(flights):
        raise ValueError("run_lockstep needs a distinct observer for every flight")
    return [run_closed_loop(sc, obs, params, compiled=compiled) for sc, obs in flights]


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
    """Fly ``scenario`` once per seed (:func:`run_lockstep`); each equals ``vislog simulate``.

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
