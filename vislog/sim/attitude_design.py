"""Attitude gains designed for the actuator lags and the camera delay (scenario ``attitude_gains``).

The linearised roll (or pitch) loop of the controller (``docs/simulation.md`` §3 and §9, "Why
20 ms breaks the pure-vision loop"): the attitude law ``τ = −k_R e_R − k_Ω e_Ω`` with
``k_R = J ω_n²``, ``k_Ω = 2ζJω_n`` (:meth:`ControllerGains.from_bandwidths`) on the rigid
body ``J s²`` (the linearised eq. 11-13 of Shakernia et al., CDC 1999, about hover, without the
rotor's own damping), behind the servo and flapping first-order lags ``1/(τ_s s + 1)`` and
``1/(τ_f s + 1)``, the zero-order hold of the control tick (a delay ``h``, half a tick) and an
estimate of age ``a`` uniform over ``[L, L + T]`` (``L`` the delay of the estimate on arrival,
``T`` the period of the estimates). The proportional term sees the attitude predicted with the
estimate's rate, ``θ(t − a) + a θ̇(t − a)``, the damping term the estimate's rate ``θ̇(t − a)``.
``J`` cancels, so the open loop is

    G(s) = (ω_n² E_p(s) + 2ζω_n s E_d(s)) e^{−s h} / ((τ_s s + 1)(τ_f s + 1) s²),

with ``E_d(s) = E[e^{−s a}]`` and ``E_p(s) = E[e^{−s a}(1 + s a)]`` (the age averaged over the
frame: a describing-function view of the sampled loop), here in closed form. Without lags and
delays the phase margin is ``atan(2ζ x)``, ``x² = 2ζ² + sqrt(4ζ⁴ + 1)`` (the crossover
``ω_c = x ω_n``). The model leaves out the rotor's damping and is pessimistic against the
simulation (``benchmarks/latency_margin.py``): read its margin as a design figure.

``attitude_gains = "lag_aware"`` picks the largest roll/pitch ``ω_n`` (at most
``attitude_wn_radps``) whose loop keeps ``attitude_phase_margin_deg``, with the scenario's
``servo_tau_s``, ``flapping_tau_s`` and the observer's timing (:func:`attitude_timing`); the yaw
``ω_n`` and ``ζ`` are kept as given (no flapping lag acts on the tail rotor's yaw moment).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vislog.errors import ConfigError
from vislog.sim.attitude_margin import (
    lag_aware_wn,
    no_lag_phase_margin_deg,
    roll_loop,
    roll_loop_margin,
)
from vislog.sim.camera_clock import CameraClock
from vislog.sim.observers.base import Observer
from vislog.sim.scenario import Scenario

__all__ = [
    "AttitudeDesign",
    "attitude_design",
    "attitude_timing",
    "flown_bandwidths",
    "lag_aware_wn",
    "no_lag_phase_margin_deg",
    "roll_loop",
    "roll_loop_margin",
]


def attitude_timing(
    scenario: Scenario, observer: Observer, *, ins_attitude: bool = False
) -> tuple[float, float]:
    """``(delay_s, frame_s)`` of the attitude the controller uses, as the closed loops time it
    (:class:`~vislog.sim.camera_clock.CameraClock`): an observer whose attitude is its IMU's
    newest sample (the ``imu`` observer, timed or behind a delayed camera) has no camera delay
    and the IMU's period (0 if untimed); any other the camera's ``exposure_s / 2 +
    camera_latency_s`` (to the physics step) and the observer's period. ``ins_attitude``: the
    ship-deck loop, whose controller takes an ideal INS's attitude at each tick for an observer
    without an IMU (:mod:`vislog.sim.deck_loop`, "Attitude"): ``(0, 0)`` there. An observer
    whose attitude is carried to every tick with the commands (``attitude_at_tick``: the
    ``kalman`` observer with ``kalman_attitude = "model"``) has ``(0, 0)`` too: the camera's
    delay and period do not reach its attitude, only its filter's error does."""
    clock = CameraClock(scenario, scenario.physics_hz, float(observer.rate_hz))
    imu = getattr(observer, "attitude_now", None) is not None
    if clock.imu_attitude(observer) or (ins_attitude and imu):
        rate = float(getattr(observer, "imu_rate_hz", 0.0))
        return 0.0, (1.0 / rate if rate > 0.0 else 0.0)
    if ins_attitude or getattr(observer, "attitude_at_tick", False):
        return 0.0, 0.0
    return clock.delay_steps / scenario.physics_hz, 1.0 / float(observer.rate_hz)


@dataclass(frozen=True, slots=True, kw_only=True)
class AttitudeDesign:
    """The attitude gains of a flight (``summary.json``'s ``simulation.attitude_design``).

    ``wn_radps`` (roll, pitch, yaw) rad/s and ``zeta``: what the controller flies;
    ``delay_s``, ``frame_s``, ``hold_s``: the loop's timing (:func:`roll_loop`);
    ``phase_margin_deg`` and ``crossover_radps``: the roll loop's, with those gains;
    ``asked_phase_margin_deg``: the margin ``lag_aware`` was asked for (``None`` for ``fixed``).
    """

    mode: str
    wn_radps: tuple[float, float, float]
    zeta: float
    delay_s: float
    frame_s: float
    hold_s: float
    phase_margin_deg: float
    crossover_radps: float
    asked_phase_margin_deg: float | None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "mode": self.mode,
            "wn_roll_pitch_radps": self.wn_radps[0],
            "wn_yaw_radps": self.wn_radps[2],
            "zeta": self.zeta,
            "model_delay_s": self.delay_s,
            "model_frame_s": self.frame_s,
            "model_hold_s": self.hold_s,
            "roll_phase_margin_deg": self.phase_margin_deg,
            "roll_crossover_radps": self.crossover_radps,
            "asked_phase_margin_deg": self.asked_phase_margin_deg,
        }


def flown_bandwidths(
    scenario: Scenario, observer: Observer, *, ins_attitude: bool | None = None
) -> tuple[tuple[float, float, float], float]:
    """``((ω_n roll, pitch, yaw) rad/s, ζ)`` of :func:`attitude_design`, without computing the
    margin for ``fixed`` (the closed loops' gains; ``summary.json`` takes the whole design)."""
    if scenario.attitude_gains == "fixed":
        wn, wn_yaw = scenario.attitude_wn_radps, scenario.attitude_wn_yaw_radps
        return (wn, wn, wn_yaw), scenario.attitude_zeta
    d = attitude_design(scenario, observer, ins_attitude=ins_attitude)
    return d.wn_radps, d.zeta


def attitude_design(
    scenario: Scenario, observer: Observer, *, ins_attitude: bool | None = None
) -> AttitudeDesign:
    """The attitude gains of ``scenario`` flown with ``observer`` (``attitude_gains`` key).

    ``ins_attitude`` (:func:`attitude_timing`): default, whether ``scenario`` lands on a
    moving deck (a ``[deck]`` table or ``deck_sea_state`` above 0).

    ``fixed``: ``attitude_wn_radps`` (roll, pitch), ``attitude_wn_yaw_radps``,
    ``attitude_zeta`` as given. ``lag_aware``: roll/pitch from :func:`lag_aware_wn`.

    Raises
    ------
    ConfigError
        When ``lag_aware`` finds no ``ω_n`` keeping ``attitude_phase_margin_deg``.
    """
    if ins_attitude is None:
        ins_attitude = scenario.deck is not None and scenario.deck.moving
    delay_s, frame_s = attitude_timing(scenario, observer, ins_attitude=ins_attitude)
    loop = {
        "zeta": scenario.attitude_zeta,
        "servo_tau_s": scenario.servo_tau_s,
        "flapping_tau_s": scenario.flapping_tau_s,
        "delay_s": delay_s,
        "frame_s": frame_s,
        "hold_s": 0.5 / scenario.control_hz,
    }
    wn = scenario.attitude_wn_radps
    asked = None
    if scenario.attitude_gains == "lag_aware":
        asked = scenario.attitude_phase_margin_deg
        try:
            wn = lag_aware_wn(asked, wn_max_radps=wn, **loop)
        except ValueError as exc:
            raise ConfigError(
                f"scenario: key 'attitude_phase_margin_deg': {exc} with this scenario's lags "
                'and camera delay; ask for a smaller margin or use attitude_gains = "fixed"'
            ) from None
    wc, pm = roll_loop_margin(wn_radps=wn, **loop)
    return AttitudeDesign(
        mode=scenario.attitude_gains,
        wn_radps=(wn, wn, scenario.attitude_wn_yaw_radps),
        zeta=scenario.attitude_zeta,
        delay_s=delay_s,
        frame_s=frame_s,
        hold_s=loop["hold_s"],
        phase_margin_deg=pm,
        crossover_radps=wc,
        asked_phase_margin_deg=asked,
    )
