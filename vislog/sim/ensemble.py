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

The flights run in threads that take turns (the GIL): the ensemble is about batching, not about
cores; for cores run several ensembles in processes (``vislog campaign``).
"""

from __future__ import annotations

import dataclasses
import threading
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
    frames of different flights never merge), the same estimator call.
    """
    from vislog.estimation.pipeline import estimate_stack
    from vislog.estimation.stacking import sort_tracks, stack_tracks, with_velocities

    batch = [dataclasses.replace(m, frame=j) for j, m in enumerate(frames)]
    tracks = sort_tracks(with_velocities(tracklog_from_frames(batch)))
    stack = stack_tracks(tracks, obs.reference, width=frames[0].n_features)
    res = estimate_stack(
        stack,
        obs.camera,
        obs.reference,
        refine=obs.refine,
        robust=obs.robust,
        velocity_method="planar",
        rng=None,
    )
    rows = []
    for j, m in enumerate(frames):
        r = _row(res, j)
        r.frame[0] = m.frame
        rows.append(r)
    return rows


class _Batcher:
    """Collects one frame from every flight in the air, estimates them together, hands back.

    Each flight's thread calls :meth:`estimate` from its observer and blocks until the batch
    that holds its frame has been estimated; :meth:`leave` when the flight ends. The batch runs
    in the thread that completes it.
    """

    def __init__(self, n: int) -> None:
        self.cond = threading.Condition()
        self.live = n
        self.pending: dict[int, tuple[VisionObserverBase, FrameMeasurement]] = {}
        self.done: dict[int, Any] = {}
        self.batches = 0
        self.calls = 0
        self.error: BaseException | None = None

    def _run_batch(self) -> None:
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i, (obs, m) in self.pending.items():
            key = (
                id(obs.reference),
                _camera_key(obs.camera),
                obs.refine,
                obs.robust,
                m.feature_id.tobytes(),
            )
            groups.setdefault(key, []).append(i)
        try:
            for members in groups.values():
                obs = self.pending[members[0]][0]
                rows = _estimate_group(obs, [self.pending[i][1] for i in members])
                self.done.update(zip(members, rows, strict=True))
                self.calls += 1
        except BaseException as exc:  # handed to every waiting flight
            self.error = exc
        self.batches += 1
        self.pending.clear()
        self.cond.notify_all()

    def estimate(self, i: int, obs: VisionObserverBase, m: FrameMeasurement) -> Any:
        with self.cond:
            self.pending[i] = (obs, m)
            if len(self.pending) == self.live:
                self._run_batch()
            while i not in self.done and self.error is None:
                self.cond.wait()
            if self.error is not None:
                raise RuntimeError("ensemble estimation failed") from self.error
            return self.done.pop(i)

    def leave(self) -> None:
        with self.cond:
            self.live -= 1
            if self.pending and len(self.pending) == self.live:
                self._run_batch()


def run_lockstep(
    flights: Sequence[tuple[Scenario, Observer]],
    params: HelicopterParams = HelicopterParams(),  # noqa: B008 (frozen, immutable default)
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

    Returns
    -------
    list of SimResult
        In the order of ``flights``; bit-identical to ``run_closed_loop(scenario, observer,
        params)`` of each (module docstring).
    """
    n = len(flights)
    if len({id(o) for _, o in flights}) != n:
        raise ValueError("run_lockstep needs a distinct observer for every flight")
    vision = [isinstance(o, VisionObserverBase) for _, o in flights]
    batcher = _Batcher(sum(vision))
    results: list[SimResult | None] = [None] * n
    errors: list[BaseException | None] = [None] * n

    def fly(i: int) -> None:
        scenario, obs = flights[i]
        try:
            results[i] = run_closed_loop(scenario, obs, params)
        except BaseException as exc:  # re-raised in the caller's thread
            errors[i] = exc
        finally:
            if isinstance(obs, VisionObserverBase):
                obs.frame_estimator = None
                batcher.leave()

    for i, (_, obs) in enumerate(flights):
        if isinstance(obs, VisionObserverBase):
            obs.frame_estimator = _Submit(batcher, i, obs)
    threads = [threading.Thread(target=fly, args=(i,), daemon=True) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for exc in errors:
        if exc is not None:
            raise exc
    return [r for r in results if r is not None]


class _Submit:
    """The ``frame_estimator`` of flight ``i``: its frames go to the shared batcher."""

    def __init__(self, batcher: _Batcher, i: int, obs: VisionObserverBase) -> None:
        self.batcher, self.i, self.obs = batcher, i, obs

    def __call__(self, m: FrameMeasurement) -> Any:
        return self.batcher.estimate(self.i, self.obs, m)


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
