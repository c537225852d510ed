"""The plant under flight conditions: actuators, relative wind and ground effect around eqs. (11)-(13).

:func:`vislog.sim.closed_loop.run_closed_loop` (and the ship-deck loop,
:func:`vislog.sim.deck_loop.run_deck_loop`, whose scenarios have no air keys) steps the rigid
body of :mod:`vislog.sim.dynamics` with the commanded controls held over each physics step.
With any plant condition of the scenario on (:func:`vislog.sim.scenario.has_plant_conditions`)
it steps a :class:`Plant` instead, which per physics step ``[t_n, t_n + h]``:

1. moves the servos and the rotor lags (:class:`vislog.sim.actuators.Actuators`) with the held
   command and takes the applied controls ``(T_M, T_T, a1s, b1s)`` over the step;
2. scales the main-rotor thrust by the Cheeseman-Bennett ratio at the rotor hub's height above
   the pad (``ground_effect``; :func:`vislog.sim.air.ground_effect_ratio`);
3. adds the fuselage drag of the **relative wind on the body**, ``v_rel_b = R_w_bᵀ (v_w −
   v_air_w)``, ``F_i = −½ ρ S_i v_rel,i |v_rel|`` (``HelicopterParams.fuselage_area_m2``), with
   the air's velocity ``v_air_w`` = mean wind + 1-cosine gust (along the mean wind) + Dryden
   turbulence (mean-wind axes ``u`` along, ``v`` to the right, ``w`` down; sampled at the control
   rate and held, from the scenario's seed on its own stream);
4. takes one RK4 step of the rigid body with that rotor-plus-drag wrench held (the drag is
   evaluated at the step's start: its time constant ``m / (ρ S |v|)`` is seconds, the step 1 ms).

The wrench is held over the step as in the calm-air path, so the same RK4 kernel
(:func:`vislog.sim.dynamics._rk4_rigid_c`) integrates it. Turbulence acts on the body as a
translational relative wind only: its rotational components (``p, q, r`` gusts) and the
rotor's response to the relative wind (blowback, translational lift, inflow) are not modelled
(``docs/simulation.md`` §9).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from vislog.sim.actuators import ActuatorConfig, Actuators
from vislog.sim.air import (
    MIN_FROZEN_FIELD_SPEED_MPS,
    DrydenTurbulence,
    dryden_low_altitude,
    ground_effect_ratio,
    one_minus_cosine_gust,
    wind_vector_w,
)
from vislog.sim.dynamics import _K, _rigid_consts, _rk4_rigid_c, _saturate4, _wrench
from vislog.sim.params import HelicopterParams
from vislog.sim.scenario import Scenario

FloatArray = NDArray[np.float64]

#: Spawn key of the turbulence generator's stream (independent of the camera's noise).
TURBULENCE_STREAM = 0xA1


def actuator_config(scenario: Scenario) -> ActuatorConfig:
    """The :class:`~vislog.sim.actuators.ActuatorConfig` of the scenario's servo keys."""
    return ActuatorConfig(
        servo_tau_s=scenario.servo_tau_s,
        servo_speed_s_per_60deg=scenario.servo_speed_s_per_60deg,
        rotor_thrust_tau_s=scenario.rotor_thrust_tau_s,
        flapping_tau_s=scenario.flapping_tau_s,
    )


def frozen_field_speed_mps(scenario: Scenario) -> float:
    """Airspeed ``V`` of the frozen turbulence field: the mean wind, at least
    :data:`~vislog.sim.air.MIN_FROZEN_FIELD_SPEED_MPS` (a hovering helicopter in calm air)."""
    return max(scenario.wind_speed_mps, MIN_FROZEN_FIELD_SPEED_MPS)


def turbulence_series(scenario: Scenario, n: int, dt_s: float) -> FloatArray:
    """``(n, 3)`` Dryden gust velocities in ``w`` (NED, m/s) at the steps ``k dt_s``.

    Intensities and scale lengths at the hover height ``−p_d_z`` (clamped as in
    :func:`~vislog.sim.air.dryden_low_altitude`), airspeed :func:`frozen_field_speed_mps`;
    zeros for ``turbulence = "none"``.
    """
    if scenario.turbulence == "none" or n <= 0:
        return np.zeros((max(n, 0), 3))
    sigma, L = dryden_low_altitude(-scenario.p_d_m[2], scenario.turbulence)
    rng = np.random.default_rng(
        np.random.SeedSequence(scenario.seed, spawn_key=(TURBULENCE_STREAM,))
    )
    gen = DrydenTurbulence(sigma, L, frozen_field_speed_mps(scenario), dt_s, rng)
    uvw = gen.series(n)[0]
    to = math.radians(scenario.wind_from_deg + 180.0)  # the direction the wind blows to
    c, s = math.cos(to), math.sin(to)
    out = np.empty_like(uvw)
    out[:, 0] = c * uvw[:, 0] - s * uvw[:, 1]
    out[:, 1] = s * uvw[:, 0] + c * uvw[:, 1]
    out[:, 2] = uvw[:, 2]
    return out


class Plant:
    """The plant of one run under the scenario's flight conditions (module docstring).

    Parameters
    ----------
    scenario : Scenario
        Flight conditions, seed, rates and duration.
    params : HelicopterParams
        Airframe (no ``actuator_tau_s`` lag: the servos replace it).
    k : the packed plant constants of ``params``
    trim : (T_M, T_T, a1s, b1s)
        The hover-trim controls the run starts with (the actuators' initial state).
    """

    def __init__(
        self,
        scenario: Scenario,
        params: HelicopterParams,
        k: _K,
        trim: tuple[float, float, float, float],
    ) -> None:
        if params.lag_enabled:
            raise ValueError(
                "HelicopterParams.actuator_tau_s and the scenario's servo model are exclusive"
            )
        self.k = k
        self.c = _rigid_consts(k)
        self.dt_s = scenario.physics_dt_ns * 1e-9
        self.every = scenario.control_every
        cfg = actuator_config(scenario)
        self.act = (
            Actuators(cfg, trim, T_M_max_N=k.TMmax, flap_max_rad=k.flap) if cfg.enabled else None
        )
        self.ground_effect = scenario.ground_effect
        self.radius = float(params.rotor_radius_m)
        self.hub = (-float(params.l_M_m), float(params.y_M_m), -float(params.h_M_m))
        self.wind = [
            float(v) for v in wind_vector_w(scenario.wind_speed_mps, scenario.wind_from_deg)
        ]
        n_tick = round(scenario.duration_s * scenario.control_hz) + 2
        self.turb = turbulence_series(scenario, n_tick, self.every * self.dt_s).tolist()
        self.has_air = (
            scenario.wind_speed_mps > 0.0
            or scenario.gust_mps > 0.0
            or scenario.turbulence != "none"
        )
        self.gust = (scenario.gust_mps, scenario.gust_start_s, scenario.gust_length_m)
        self.gust_v = frozen_field_speed_mps(scenario)
        to = math.radians(scenario.wind_from_deg + 180.0)
        self.gust_dir = (math.cos(to), math.sin(to))
        self.last_wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        half_rho = 0.5 * float(params.air_density_kgpm3)
        self.drag = tuple(half_rho * float(a) for a in params.fuselage_area_m2)

    def air_velocity_w(self, n: int) -> tuple[float, float, float]:
        """Velocity of the air in ``w`` at physics step ``n`` (mean + gust + turbulence), m/s."""
        tx, ty, tz = self.turb[min(n // self.every, len(self.turb) - 1)]
        vm, t0, d = self.gust
        g = 0.0
        if vm > 0.0:
            x = self.gust_v * (n * self.dt_s - t0)
            g = float(one_minus_cosine_gust(np.array([x]), vm, d)[0])
        return (
            self.wind[0] + g * self.gust_dir[0] + tx,
            self.wind[1] + g * self.gust_dir[1] + ty,
            self.wind[2] + tz,
        )

    def wrench(
        self, x: list[float], cmd: tuple[float, float, float, float], n: int
    ) -> tuple[float, float, float, float, float, float]:
        """Rotor-plus-drag body force (N) and torque (N m) held over step ``n``; advances the
        actuators by one step."""
        k = self.k
        u = self.act.step(cmd, self.dt_s) if self.act is not None else cmd
        TM, TT, a, b = _saturate4(u[0], u[1], u[2], u[3], k)
        if self.ground_effect:
            hx, hy, hz = self.hub
            z_hub = -(x[2] + x[12] * hx + x[13] * hy + x[14] * hz)
            TM *= ground_effect_ratio(z_hub, self.radius)
        fx, fy, fz, tx, ty, tz = _wrench(TM, TT, a, b, k)
        if self.has_air:
            ax, ay, az = self.air_velocity_w(n)
            rx, ry, rz = x[3] - ax, x[4] - ay, x[5] - az
            # v_rel_b = R^T v_rel_w
            bx = x[6] * rx + x[9] * ry + x[12] * rz
            by = x[7] * rx + x[10] * ry + x[13] * rz
            bz = x[8] * rx + x[11] * ry + x[14] * rz
            speed = math.sqrt(bx * bx + by * by + bz * bz)
            fx -= self.drag[0] * bx * speed
            fy -= self.drag[1] * by * speed
            fz -= self.drag[2] * bz * speed
        return fx, fy, fz, tx, ty, tz

    def advance(
        self, x: list[float], cmd: tuple[float, float, float, float], n: int
    ) -> list[float]:
        """The state after physics step ``n`` from ``x`` (its wrench is kept for
        :meth:`substep`)."""
        self.last_wrench = self.wrench(x, cmd, n)
        return _rk4_rigid_c(x, self.last_wrench, self.dt_s, self.c)

    def substep(self, x0: list[float]) -> Callable[[float], list[float]]:
        """``f(tc)``: the state ``tc`` s into the last step from ``x0``, its wrench held."""
        w, c = self.last_wrench, self.c
        return lambda tc: _rk4_rigid_c(x0, w, tc, c)
