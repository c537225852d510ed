"""The camera clock of the closed loops: when frames are taken and when their estimates arrive.

Shared by the static-pad loop (:func:`vislog.sim.closed_loop.run_closed_loop`) and the ship-deck
loop (:func:`vislog.sim.deck_loop.run_deck_loop`), so ``exposure_s``, ``camera_latency_s`` and
the ``imu`` observer's IMU mean the same on both (``docs/simulation.md`` §9, "Camera timing").
Times are integer physics steps ``n`` (``t_n = n · dt_ns``) and nanoseconds.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from vislog.sim.observers.base import Observer, StateEstimate, predict_estimate
from vislog.sim.scenario import Scenario
from vislog.sim.state import RigidBodyState

__all__ = ["CameraClock", "finite_estimate"]


def finite_estimate(est: StateEstimate) -> bool:
    """A non-finite estimate is treated like ``valid=False`` (a dropout), never used."""
    # ``np.isfinite(a).all()`` as the ufunc reduction that ``all`` runs, without its wrapper.
    all_of = np.logical_and.reduce
    return bool(
        all_of(np.isfinite(est.p_w_b), axis=None)
        and all_of(np.isfinite(est.v_w), axis=None)
        and all_of(np.isfinite(est.R_w_b), axis=None)
        and all_of(np.isfinite(est.omega_b), axis=None)
    )


class CameraClock:
    """When the observer is called and when its estimates reach the controller.

    Frame ``k`` is exposed from ``k / rate`` for ``exposure_s``: the observer sees the state at
    mid-exposure (the physics step nearest to ``k / rate + exposure_s / 2``), and its estimate
    reaches the controller ``exposure_s / 2 + camera_latency_s`` later, at the first control
    tick at or after that step. With both 0 (the default) an estimate is used at once, as in the
    paper's loop.

    The state handed to the observer is the loop's business: the static pad's inertial state,
    the deck loop's state relative to the deck.
    """

    def __init__(self, scenario: Scenario, phys_hz: float, obs_rate: float) -> None:
        self.phys_hz, self.obs_rate = phys_hz, obs_rate
        self.mid_steps = 0.5 * scenario.exposure_s * phys_hz
        self.delay_steps = round(self.mid_steps + scenario.camera_latency_s * phys_hz)
        self.queue: deque[tuple[int, StateEstimate]] = deque()
        self.k = self.n_obs = self.n_drop = 0
        self.next_obs = round(self.mid_steps)

    def observe(
        self, observer: Observer, n: int, t_ns: int, truth: RigidBodyState
    ) -> StateEstimate | None:
        """Call ``observer`` at step ``n`` (state ``truth``) and schedule the next frame.

        Returns the estimate if it is valid and the loop has no delay (used at once); a valid
        estimate with a delay is queued for :meth:`receive`; ``None``, invalid or non-finite
        estimates are dropouts.
        """
        est = observer.observe(t_ns, truth)
        self.n_obs += 1
        self.k += 1
        self.next_obs = round(self.k * self.phys_hz / self.obs_rate + self.mid_steps)
        if est is None or not est.valid or not finite_estimate(est):
            self.n_drop += 1
            return None
        if self.delay_steps > 0:
            self.queue.append((n + self.delay_steps, est))
            return None
        return est

    def used_estimate(
        self,
        held: StateEstimate,
        observer: Observer,
        truth: Callable[[], RigidBodyState],
        t_ns: int,
    ) -> StateEstimate:
        """``held`` at the tick ``t_ns``: the observer's ``predict`` (``imu``) or constant
        velocity, with :meth:`current_attitude`. ``truth()``: the state at the tick (built only
        when the observer needs it)."""
        predict = getattr(observer, "predict", None)
        at = predict_estimate(held, t_ns) if predict is None else predict(held, t_ns, truth())
        return self.current_attitude(at, observer, truth, t_ns)

    def imu_attitude(self, observer: Observer) -> bool:
        """Whether the attitude and rates at a tick are the IMU's newest sample: the observer
        has an IMU (``attitude_now``) that is timed (``imu_rate_hz``) or the camera is delayed
        (the IMU does not wait for the frame)."""
        if getattr(observer, "attitude_now", None) is None:
            return False
        return self.delay_steps > 0 or bool(getattr(observer, "imu_rate_hz", 0.0))

    def current_attitude(
        self,
        used: StateEstimate,
        observer: Observer,
        truth: Callable[[], RigidBodyState],
        t_ns: int,
    ) -> StateEstimate:
        """``used`` with the attitude and rates of the IMU's newest sample at ``t_ns`` (state
        ``truth()``) when :meth:`imu_attitude`; else ``used``."""
        if not self.imu_attitude(observer):
            return used
        R_w_b, omega_b = observer.attitude_now(truth(), t_ns)  # type: ignore[attr-defined]
        return replace(used, R_w_b=R_w_b, omega_b=omega_b)

    def receive(self, n: int) -> StateEstimate | None:
        """The newest estimate that has arrived by step ``n`` (``None``: none new)."""
        out = None
        while self.queue and self.queue[0][0] <= n:
            out = self.queue.popleft()[1]
        return out
