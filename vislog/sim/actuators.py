"""Servos and rotor lag between the controller's commands and the controls of eqs. (11)-(13).

The controller commands ``(T_M, T_T, a1s, b1s)`` (:class:`vislog.sim.state.Controls`). In flight
the commands of the collective (``T_M``) and of the two cyclic axes (``a1s``, ``b1s``) move
servos, and the rotor follows the servos with its own lag; the tail-rotor command acts directly
(its servo is about ten times faster than the swash-plate servos, :data:`TAIL_NOTE`). Two stages
per axis, each stepped at the physics rate with the command held (zero-order hold):

1. **Servo** (``servo_tau_s`` > 0): first-order lag, then rate limit, then travel limit
   (``docs/simulation.md`` §9)::

       δ_lin = δ_c + (δ − δ_c) exp(−h/τ_s)              # exact step of  δ̇ = (δ_c − δ)/τ_s
       δ    ← clip(δ + clip(δ_lin − δ, −r h, r h), lo, hi)

   ``r`` is the slew rate in control units per second: the servo arm turns at
   ``ω_max = (π/3) / servo_speed_s_per_60deg`` rad/s over ``±servo_travel_deg``, which spans the
   control's range ``[lo, hi]`` (``0 ≤ T_M ≤ T_M_max``, ``|a1s|, |b1s| ≤ flap_max``), so
   ``r = ω_max (hi − lo) / (2 travel)``.
2. **Rotor**: the main-rotor thrust follows the collective servo with the inflow lag
   ``rotor_thrust_tau_s`` and the flapping angles follow the cyclic servos with the flapping lag
   ``flapping_tau_s`` (first order, exact step; 0 = instantaneous).

Without a rate limit the step response of stage 1 is ``δ(t) = δ_c (1 − e^{−t/τ})``; with the
slew limit active it is a ramp of slope ``r`` until ``δ_c − δ = r τ`` and the exponential after
(``tests/sim/test_sim_air.py`` checks both against the closed form).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Why the tail-rotor command bypasses the servo model (documentation string).
TAIL_NOTE = "tail rotor: fast digital servo (0.03-0.07 s/60 deg), modelled as direct"


@dataclass(frozen=True, slots=True, kw_only=True)
class ActuatorConfig:
    """Servo and rotor-lag parameters (all lags 0 = off: the paper's instantaneous controls).

    Attributes
    ----------
    servo_tau_s : float
        Servo first-order time constant, s (collective and cyclic).
    servo_speed_s_per_60deg : float
        Servo speed as on a datasheet, seconds per 60° of arm travel (sets the slew limit).
    servo_travel_deg : float
        Arm travel either side of centre, degrees, mapped onto the control's whole range.
    rotor_thrust_tau_s : float
        Lag of the main-rotor thrust behind the collective (inflow), s.
    flapping_tau_s : float
        Lag of the flapping angles ``a1s, b1s`` behind the cyclic (rotor and flybar), s.
    """

    servo_tau_s: float = 0.0
    servo_speed_s_per_60deg: float = 0.10
    servo_travel_deg: float = 45.0
    rotor_thrust_tau_s: float = 0.0
    flapping_tau_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("servo_tau_s", "rotor_thrust_tau_s", "flapping_tau_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"key '{name}': must be >= 0 s (0 = off), got {value!r}")
        for name in ("servo_speed_s_per_60deg", "servo_travel_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"key '{name}': must be > 0, got {value!r}")

    @property
    def enabled(self) -> bool:
        """Whether any stage is on."""
        return self.servo_tau_s > 0.0 or self.rotor_thrust_tau_s > 0.0 or self.flapping_tau_s > 0.0

    @property
    def servo_rate_radps(self) -> float:
        """Servo arm slew limit ``ω_max = (π/3) / servo_speed_s_per_60deg``, rad/s."""
        return (math.pi / 3.0) / self.servo_speed_s_per_60deg


def servo_step(
    delta: float, command: float, h_s: float, tau_s: float, rate: float, lo: float, hi: float
) -> float:
    """One step of length ``h_s`` of the servo of stage 1 (module docstring); returns ``δ``.

    ``tau_s`` > 0 s; ``rate`` is the slew limit in the control's units per second; ``lo, hi``
    its travel. The command is clipped to the travel first (the stops).
    """
    c = lo if command < lo else (hi if command > hi else command)
    lin = c + (delta - c) * math.exp(-h_s / tau_s)
    step = lin - delta
    lim = rate * h_s
    step = -lim if step < -lim else (lim if step > lim else step)
    out = delta + step
    return lo if out < lo else (hi if out > hi else out)


def lag_step(y: float, u: float, h_s: float, tau_s: float) -> float:
    """Exact step of ``ẏ = (u − y)/τ`` with ``u`` held over ``h_s`` (``tau_s`` = 0: ``y = u``)."""
    if tau_s <= 0.0:
        return u
    return u + (y - u) * math.exp(-h_s / tau_s)


class Actuators:
    """The two stages of the collective and both cyclic axes, stepped by :meth:`step`.

    Parameters
    ----------
    cfg : ActuatorConfig
        The lags and limits.
    trim : (T_M_N, T_T_N, a1s_rad, b1s_rad)
        Start value of every stage (hover trim: the helicopter starts at rest in trim).
    T_M_max_N, flap_max_rad : float
        Travel of the collective (``0..T_M_max``) and of the cyclic (``±flap_max``).
    """

    def __init__(
        self,
        cfg: ActuatorConfig,
        trim: tuple[float, float, float, float],
        *,
        T_M_max_N: float,
        flap_max_rad: float,
    ) -> None:
        self.cfg = cfg
        self.lo = (0.0, -flap_max_rad, -flap_max_rad)
        self.hi = (T_M_max_N, flap_max_rad, flap_max_rad)
        w = cfg.servo_rate_radps / (2.0 * math.radians(cfg.servo_travel_deg))
        self.rate = tuple(w * (h - lo) for lo, h in zip(self.lo, self.hi, strict=True))
        self.servo = [trim[0], trim[2], trim[3]]
        self.rotor = [trim[0], trim[2], trim[3]]

    def step(
        self, cmd: tuple[float, float, float, float], h_s: float
    ) -> tuple[float, float, float, float]:
        """Advance both stages by ``h_s`` with ``cmd`` held; the controls at the step's start.

        Returns the applied ``(T_M, T_T, a1s, b1s)`` over this step (the stages' outputs
        before the update: the rotor holds them for the RK4 step, zero-order hold), so a
        command takes effect one physics step after it is issued.
        """
        cfg = self.cfg
        out = (self.rotor[0], cmd[1], self.rotor[1], self.rotor[2])
        cmd3 = (cmd[0], cmd[2], cmd[3])
        for i in range(3):
            if cfg.servo_tau_s > 0.0:
                s = servo_step(
                    self.servo[i], cmd3[i], h_s, cfg.servo_tau_s, self.rate[i],
                    self.lo[i], self.hi[i],
                )  # fmt: skip
            else:
                s = min(max(cmd3[i], self.lo[i]), self.hi[i])
            self.servo[i] = s
            tau = cfg.rotor_thrust_tau_s if i == 0 else cfg.flapping_tau_s
            self.rotor[i] = lag_step(self.rotor[i], s, h_s, tau)
        return out
