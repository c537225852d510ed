"""Lockstep ensembles: many closed-loop flights at once, their camera frames estimated as one batch.

A campaign flies the same landing for many seeds (and conditions). One flight spends most of its
time in the planar estimators called on one frame at a time (``docs/performance.md``), where
numpy's per-call overhead dominates; estimated together, the frames of ``S`` flights cost little
more than one. :func:`run_lockstep` therefore advances ``S`` flights side by side: each flight
is the unchanged :func:`vislog.sim.closed_loop.run_closed_loop` (the same dynamics, controller,
camera simulation and arithmetic as a single run), and whenever every flight still in the air
has taken its next camera frame, those frames go to the estimators as one batch. A flight that
ends (touchdown, time limit, divergence) leaves the ensemble; the others go on without it.

**Exactness.** Each flight's :class:`~vislog.sim.closed_loop.SimResult` equals, bit for bit, the
result of flying it alone (``tests/sim/test_ensemble.py``):

- the frames of one batch are grouped by their list of visible feature ids, so every group is
  stacked with exactly the width and the column order a single frame gets (padding would change
  the summation order of the moments), and every frame of a group shares the reference points
  like a single frame does;
- the estimators' arithmetic on a frame does not depend on the other frames of its batch
  (:func:`vislog.estimation._linalg.moments_from_rows` keeps the memory layout, and so the
  matmul kernels, independent of the batch size);
- randomness stays per flight: each observer draws from its own seeded generator, in the order
  of its own flight.

The flights are greenlets (:mod:`greenlet`: coroutines that switch without threads, locks or
the GIL) on one core: the ensemble is about batching, not about cores; for cores run several
ensembles in processes (``vislog campaign``). Their RK4 steps run in the numba kernel
(``run_closed_loop(..., compiled=True)``, :mod:`vislog.sim._rk4_compiled`): the same operations
in the same order, so the same bits as the Python steps of a single run, at a fraction of their
cost; loading it costs about 0.5 s once per process.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.sim.camera_sim import FrameMeasurement, tracklog_from_frames
from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.observers import VisionSetup, build_observer
from vislog.sim.observers.base import Observer, VisionObserverBase
from vislog.sim.pad import Pad
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario

__all__ = ["run_ensemble", "run_lockstep"]


def _camera_key(camera: CameraModel) -> tuple[Any, ...]:
    return (camera.model, camera.width, camera.height, camera.K.tobytes(), camera.D.tobytes())


def _row(res: Any, j: int) -> Any:
    """Row ``j`` of a :class:`~vislog.estimation.pipeline.FrameEstimates` as a one-frame result."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if isinstance(v, np.ndarray):
            out[f.name] = v[j : j + 1].copy()
        elif isinstance(v, dict):
            out[f.name] = {k: a[j : j + 1].copy() for k, a in v.items()}
        else:
            out[f.name] = v
    return type(res)(**out)


def _estimate_group(obs: VisionObserverBase, frames: list[FrameMeasurement]) -> list[Any]:
    """The planar estimates of frames that see the same feature ids, one batch, split by frame.

    Equals ``obs._planar(m)`` for each frame ``m``: the same stacking (renumbered frames, so
    frames of different flights never merge, two apart, so that no flight's frame is another's
    ``frame - 1``: the single-square rule of :mod:`vislog.estimation.square_flip` reads that row
    as the same flight's previous frame), the same estimator call.
    """
    from vislog.estimation.pipeline import estimate_stack
    from vislog.estimation.stacking import sort_tracks, stack_tracks, with_velocities

    batch = [dataclasses.replace(m, frame=2 * j) for j, m in enumerate(frames)]
    tracks = sort_tracks(with_velocities(tracklog_from_frames(batch)))
    stack = stack_tracks(tracks, obs.reference, width=frames[0].n_features)
    res = estimate_stack(stack, obs.camera, obs.reference, rng=None, **obs.estimator_options)
    rows = []
    for j, m in enumerate(frames):
        r = _row(res, j)
        r.frame[0] = m.frame
        rows.append(r)
    return rows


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
    """One round's frames, grouped by observer setup and feature ids, estimated group by group."""
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, m in pending.items():
        obs = vision[i]
        assert obs is not None
        key = (
            id(obs.reference),
            _camera_key(obs.camera),
            tuple(sorted(obs.estimator_options.items())),
            m.feature_id.tobytes(),
        )
        groups.setdefault(key, []).append(i)
    reply: dict[int, Any] = {}
    for members in groups.values():
        obs = vision[members[0]]
        assert obs is not None
        frames = [pending[i] for i in members]
        if obs.robust:
            # RANSAC draws per call: a batch would draw differently; estimate frame by frame.
            rows = [_alone(vision[i], pending[i]) for i in members]
        else:
            rows = _estimate_group(obs, frames)
        reply.update(zip(members, rows, strict=True))
    return reply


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
