"""Closed-loop landing on a moving ship deck (:class:`vislog.sim.deck.ShipDeck`).

The plant is integrated in the inertial NED frame ``n`` exactly as in
:func:`vislog.sim.closed_loop.run_closed_loop` (RK4, zero-order-hold controls, same timing; with
servo or rotor lag, ``servo_tau_s``, ``flapping_tau_s`` ..., the steps of the same
:class:`~vislog.sim.plant.Plant`; the camera's exposure, latency and dropped frames by the same
:class:`~vislog.sim.camera_clock.CameraClock`), and everything the rest of vislog sees is
**relative to the deck frame** ``D``:

- the observer is called with the body state relative to the deck,
  ``p = R_Dᵀ(p_n − p_D)``, ``R = R_Dᵀ R_n``, ``v = ṗ`` (derivative of the deck-frame coordinates,
  ``R_Dᵀ(v_n − v_D) − ω_D × p``) and ``ω = ω_b − Rᵀω_D`` (so ``Ṙ = R [ω]×``); its camera
  therefore sees the pad as it would on the ship, and its estimate is a relative state;
- the recorded truth (``truth.csv``, ``/vislog/truth/*``), the estimates and the reference are in
  the deck frame, so ``vislog estimate`` / ``vislog report`` work unchanged.

**Control.** The flatness-based controller (:func:`~vislog.sim.controller.flatness_control`) runs
in ``n``. The deck attitude is estimated from the IMU's inertial attitude and the vision
relative attitude, ``R̂_D = R_n R̂ᵀ``; the position and velocity errors are the relative ones
rotated into ``n`` (``e_p = R̂_D (p̂ − p_r)``, ``e_v = R̂_D (v̂ − v_r)``), the reference
acceleration and jerk are rotated the same way and the heading is ``ψ̂_D + ψ_r``. The deck's own
acceleration is not measured; it is rejected by feedback, with a vertical position bandwidth of
:data:`DECK_VERTICAL_WN_RADPS` (higher than the 1.2 rad/s of the static pad).

**Attitude.** The controller's inertial attitude and body rates are an INS's: the true ones
(an ideal INS) for an observer without an IMU (``vision``, ``kalman``, ``truth``), whose own
attitude is the deck-relative one of the camera. With the ``imu`` observer they are its IMU's:
its IMU measures the deck-relative state the observer sees (noise, bias random walk, its own
rate, the newest sample at each tick, :meth:`CameraClock.current_attitude`), and the loop
carries those errors to the inertial attitude and rates, ``R = R_n R_relᵀ R̂_rel``,
``ω = ω_b + (ω̂_rel − ω_rel)``. ``R̂_D = R R̂ᵀ`` is then the true deck attitude (both factors
are the IMU's; a real aircraft would need the vision relative attitude for it).

**Descent.** The final descent waits for a *quiescent period*: it starts at the first control
tick after ``hover_until_s`` at which the estimated deck tilt has stayed below
``quiescent_tilt_deg`` for ``quiescent_window_s`` (or at ``hover_until_s + max_wait_s``). Roll
is narrow-band (a lightly damped resonance), so its envelope changes slowly and a calm spell
outlasts the few seconds of the final descent; this needs no deck-motion model in the aircraft.

**Contact.** Touchdown is the first crossing of a landing-gear point through the moving, tilted
deck plane, located inside the physics step by regula falsi and judged in the deck frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import quat_wxyz_from_matrix
from vislog.sim.attitude_design import flown_bandwidths
from vislog.sim.camera_clock import CameraClock
from vislog.sim.closed_loop import (
    _DIVERGED,
    SimResult,
    Touchdown,
    _gear_height_moving,
    _locate_touchdown,
    _timing,
    judge_touchdown,
)
from vislog.sim.controller import (
    ControllerGains,
    _cross,
    flatness_control,
    initial_controller_state,
)
from vislog.sim.deck import DeckConfig, DeckSamples, ShipDeck
from vislog.sim.dynamics import _K, _pack, _reorthonormalize_vec, _rk4_vec, hover_state
from vislog.sim.observers.base import Observer, StateEstimate
from vislog.sim.params import HelicopterParams
from vislog.sim.plant import Plant
from vislog.sim.reference_path import CompositePath, FlatOutput, RampTerm
from vislog.sim.scenario import Scenario, has_plant_conditions
from vislog.sim.state import Controls, RigidBodyState

FloatArray = NDArray[np.float64]

#: Vertical position-loop bandwidth on a moving deck, rad/s (ζ = 0.9 as on the static pad).
DECK_VERTICAL_WN_RADPS = 3.0
#: Horizontal position-loop bandwidth on a moving deck, rad/s.
DECK_HORIZONTAL_WN_RADPS = 0.7
#: Deck landing succeeds within this distance of the pad centre (m), speed toward the deck
#: (m/s) and tilt to the deck normal (degrees) (the static pad keeps 0.2 / 0.5 / 5).
DECK_MAX_HORIZONTAL_M = 0.25
DECK_MAX_SPEED_TOWARD_DECK_MPS = 0.7
DECK_MAX_TILT_DEG = 6.0
#: Time constant of the low-pass filter of the estimated deck attitude, s.
DECK_ATTITUDE_TAU_S = 0.3
#: Flare: once the estimated gear height above the deck is below this (m), a relative descent
#: faster than :data:`DECK_FLARE_RATE_MPS` slows to it, ramped smoothly over
#: :data:`DECK_FLARE_RAMP_S` (a heaving deck adds its own speed at contact; a slower final
#: descent leaves more time for the deck to roll, so the flare is no slower than needed).
DECK_FLARE_HEIGHT_M = 0.6
DECK_FLARE_RATE_MPS = 0.3
DECK_FLARE_RAMP_S = 0.5


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class DeckRun:
    """The deck side of a deck landing.

    Attributes
    ----------
    deck : DeckSamples
        Deck pose and velocity at the recorded (camera-rate) times of the :class:`SimResult`.
    descent_start_s : float or None
        Time the final descent started (after the quiescent wait); ``None`` if it never did.
    contact : dict or None
        The deck's own motion at contact (``summary.json`` ``touchdown.deck``), ``None`` without
        a touchdown.
    """

    deck: DeckSamples
    descent_start_s: float | None
    contact: dict[str, object] | None


def relative_state(
    x: list[float], p_d: FloatArray, R_d: FloatArray, v_d: FloatArray, w_d: FloatArray
) -> RigidBodyState:
    """Body state relative to the deck frame (module docstring) from the inertial state ``x``."""
    p = np.array(x[0:3])
    v = np.array(x[3:6])
    R = np.array(x[6:15]).reshape(3, 3)
    w = np.array(x[15:18])
    p_rel = R_d.T @ (p - p_d)
    R_rel = R_d.T @ R
    v_rel = R_d.T @ (v - v_d) - _cross(w_d, p_rel)
    return RigidBodyState(p_w_b=p_rel, v_w=v_rel, R_w_b=R_rel, omega_b=w - R_rel.T @ w_d)


def _inertial_inputs(
    used: StateEstimate, R_n_b: FloatArray, w_b: FloatArray, r: FlatOutput, R_d: FloatArray
) -> tuple[StateEstimate, FlatOutput]:
    """Estimate and reference in ``n`` axes (relative origin) for the controller, given ``R̂_D``."""
    est = StateEstimate(
        t_ns=used.t_ns, p_w_b=R_d @ used.p_w_b, v_w=R_d @ used.v_w, R_w_b=R_n_b, omega_b=w_b
    )
    psi_d = math.atan2(R_d[1, 0], R_d[0, 0])
    ref = FlatOutput(
        t_s=r.t_s, p=R_d @ r.p, v=R_d @ r.v, a=R_d @ r.a, j=R_d @ r.j, s=R_d @ r.s,
        psi=psi_d + r.psi, psi_dot=r.psi_dot, psi_ddot=r.psi_ddot,
    )  # fmt: skip
    return est, ref


def deck_gains(
    params: HelicopterParams,
    *,
    attitude_wn_radps: tuple[float, float, float] = (8.0, 8.0, 4.0),
    attitude_zeta: float = 0.8,
) -> ControllerGains:
    """Static-pad gains with the vertical loop at :data:`DECK_VERTICAL_WN_RADPS` and the
    attitude loop at ``attitude_wn_radps`` (roll, pitch, yaw; rad/s) and ``attitude_zeta``."""
    g = ControllerGains.from_bandwidths(
        params,
        position_wn_radps=DECK_HORIZONTAL_WN_RADPS,
        attitude_wn_radps=attitude_wn_radps,
        attitude_zeta=attitude_zeta,
    )
    wn = DECK_VERTICAL_WN_RADPS
    kp = np.array(g.kp_per_s2)
    kd = np.array(g.kd_per_s)
    kp[2], kd[2] = wn * wn, 2.0 * 0.9 * wn
    return replace(g, kp_per_s2=kp, kd_per_s=kd)


class _DescentGate:
    """The relative reference: hover until a quiescent period, then the scenario's descent."""

    def __init__(self, scenario: Scenario, cfg: DeckConfig, gear_depth_m: float = 0.0) -> None:
        self.scenario = scenario
        self.gear_depth_m = gear_depth_m
        self.t_flare: float | None = None
        self.cfg = cfg
        self.traj = replace(scenario, hover_until_s=max(scenario.hover_until_s, 1e9)).reference()
        self.cos_q = math.cos(math.radians(cfg.quiescent_tilt_deg))
        self.quiet_since = 0.0
        self.t_desc: float | None = None
        self.R_d: FloatArray | None = None

    def reference(
        self, t_s: float, used: StateEstimate, R_n_b: FloatArray, dt_s: float
    ) -> tuple[FlatOutput, FloatArray]:
        """Reference at ``t_s`` and the filtered deck attitude ``R̂_D``, updating the gate.

        ``R̂_D`` low-passes ``R_n_b R̂ᵀ`` (IMU attitude times the vision relative attitude) with
        the time constant :data:`DECK_ATTITUDE_TAU_S`, re-projected onto SO(3); the gate watches
        its tilt.
        """
        meas = R_n_b @ used.R_w_b.T
        if self.R_d is None:
            self.R_d = meas
        else:
            a = min(1.0, dt_s / DECK_ATTITUDE_TAU_S)
            R = self.R_d + a * (meas - self.R_d)
            for _ in range(2):  # Newton-Schulz steps of the polar decomposition
                R = R @ (1.5 * np.eye(3) - 0.5 * (R.T @ R))
            self.R_d = R
        if self.R_d[2, 2] < self.cos_q:
            self.quiet_since = t_s
        t0 = self.scenario.hover_until_s
        if (
            self.t_desc is None
            and t_s >= t0
            and (
                t_s - self.quiet_since >= self.cfg.quiescent_window_s
                or t_s >= t0 + self.cfg.max_wait_s
            )
        ):
            self.t_desc = t_s
            self.traj = replace(self.scenario, hover_until_s=t_s).reference()
        slower = self.scenario.descent_rate_mps - DECK_FLARE_RATE_MPS
        if (
            slower > 0.0
            and self.t_desc is not None
            and self.t_flare is None
            and -used.p_w_b[2] - self.gear_depth_m <= DECK_FLARE_HEIGHT_M
        ):
            self.t_flare = t_s
            flare = RampTerm(
                t0_s=t_s,
                duration_s=DECK_FLARE_RAMP_S,
                velocity_mps=np.array([0.0, 0.0, -slower]),
                order=self.scenario.trajectory_order,
            )
            base = self.traj
            self.traj = CompositePath(
                p0_m=base.p0_m, psi0_rad=base.psi0_rad, terms=(*base.terms, flare)
            )
        return self.traj.evaluate(t_s), self.R_d


class _Grid:
    """Pad centre and deck normal at the control ticks, evaluated in blocks of ``block`` ticks
    as the run reaches them (a landing rarely uses its whole ``duration_s``)."""

    def __init__(self, deck: ShipDeck, n: int, dt_s: float, block: int) -> None:
        self.deck, self.n, self.dt_s, self.block = deck, n, dt_s, block
        self.Pl: list[list[float]] = []
        self.Nl: list[list[float]] = []
        self.filled = 0
        self.fill()

    def fill(self) -> None:
        """Evaluate the next block of ticks."""
        a, b = self.filled, min(self.n, self.filled + self.block)
        s = self.deck.sample(np.arange(a, b, dtype=np.float64) * self.dt_s)
        self.Pl.extend(s.p_n_d.tolist())
        self.Nl.extend(s.R_n_d[:, :, 2].tolist())
        self.filled = b


class _Rows:
    """Camera-rate rows: time, physics index, relative truth, used estimate, age, reference."""

    def __init__(self, n: int) -> None:
        self.t = np.zeros(n, dtype=np.int64)
        self.k = np.zeros(n, dtype=np.int64)
        self.x = np.full((n, 18), np.nan)
        self.est = np.full((n, 18), np.nan)
        self.age = np.full(n, np.nan)
        self.ref = np.full((n, 4), np.nan)
        self.i = 0

    def add(self, t_ns: int, k: int, s: RigidBodyState, used: StateEstimate | None,
            age_s: float, ref: FlatOutput) -> None:  # fmt: skip
        i = self.i
        if i >= len(self.t):
            return
        self.t[i], self.k[i] = t_ns, k
        self.x[i] = np.concatenate([s.p_w_b, s.v_w, s.R_w_b.ravel(), s.omega_b])
        if used is not None:
            self.est[i] = np.concatenate([used.p_w_b, used.v_w, used.R_w_b.ravel(), used.omega_b])
            self.age[i] = age_s
        self.ref[i] = (*ref.p, ref.psi)
        self.i = i + 1


def _result(rows: _Rows, ctl_t: list[int], ctl_u: list[tuple[float, float, float, float]],
            **kw: object) -> SimResult:  # fmt: skip
    n = rows.i
    R = rows.x[:n, 6:15].reshape(-1, 3, 3).copy()
    v = rows.x[:n, 3:6].copy()
    u = np.array(ctl_u, dtype=np.float64).reshape(-1, 4)
    return SimResult(
        t_ns=rows.t[:n].copy(), p_w_b=rows.x[:n, 0:3].copy(), R_w_b=R,
        q_w_b=np.asarray(quat_wxyz_from_matrix(R)), v_w=v, v_b=np.einsum("nji,nj->ni", R, v),
        omega_b=rows.x[:n, 15:18].copy(), est_p_w_b=rows.est[:n, 0:3].copy(),
        est_v_w=rows.est[:n, 3:6].copy(), est_R_w_b=rows.est[:n, 6:15].reshape(-1, 3, 3).copy(),
        est_omega_b=rows.est[:n, 15:18].copy(), est_age_s=rows.age[:n].copy(),
        ref_p_w=rows.ref[:n, 0:3].copy(), ref_psi_rad=rows.ref[:n, 3].copy(),
        u_t_ns=np.array(ctl_t, dtype=np.int64), T_M_N=u[:, 0].copy(), T_T_N=u[:, 1].copy(),
        a1s_rad=u[:, 2].copy(), b1s_rad=u[:, 3].copy(), **kw,  # type: ignore[arg-type]
    )  # fmt: skip


def run_deck_loop(
    scenario: Scenario,
    observer: Observer,
    deck: ShipDeck,
    params: HelicopterParams = HelicopterParams(),  # noqa: B008 (frozen, immutable default)
    *,
    progress: Callable[[float], None] | None = None,
    gains: ControllerGains | None = None,
) -> tuple[SimResult, DeckRun]:
    """Simulate the landing of ``scenario`` on ``deck`` (module docstring for frames and control).

    ``scenario``'s positions (start, hover point, reference) are read in the deck frame; the
    helicopter starts moving with the pad. The aircraft's flight conditions apply as on the
    static pad (servos and rotor lag through :class:`~vislog.sim.plant.Plant`, the camera
    timing through :class:`~vislog.sim.camera_clock.CameraClock`, the ``imu`` observer's IMU);
    the air keys are refused before this (:func:`vislog.sim.landing.fly_landing`). Returns the
    :class:`SimResult` (all arrays relative to the deck) and the :class:`DeckRun`.
    """
    if gains is None:
        wn, zeta = flown_bandwidths(scenario, observer, ins_attitude=True)
        gains = deck_gains(params, attitude_wn_radps=wn, attitude_zeta=zeta)
    k = _pack(params)
    gear = tuple((float(a), float(b), float(c)) for a, b, c in params.gear_points_b_m)
    # Gear reach from the c.g., plus how far the deck can move in one control period (< 5 cm).
    reach = max(math.sqrt(a * a + b * b + c * c) for a, b, c in gear) + 0.1
    cfg = deck.config
    dt_ns, dt_s, every, phys_hz, n_max, obs_rate, cam_rate = _timing(scenario, observer)
    grid = _Grid(deck, n_max // every + 2, every * dt_s, max(1, round(phys_hz / every)))
    Pl, Nl = grid.Pl, grid.Nl
    s0 = deck.sample(np.zeros(1))

    gate = _DescentGate(scenario, cfg, max(c for _, _, c in gear))
    chi = math.radians(cfg.ship_heading_deg)
    state0, u_trim = hover_state(
        s0.p_n_d[0] + s0.R_n_d[0] @ scenario.start_p_w_b, chi + scenario.psi0_rad, params
    )
    x = replace(state0, v_w=s0.v_n[0].copy()).to_vector()
    clock = CameraClock(scenario, phys_hz, obs_rate)
    ctl = _DeckControl(observer, clock, gate, deck, params, gains, every * dt_s, u_trim)
    plant = Plant(scenario, params, k, ctl.cmd) if has_plant_conditions(scenario) else None
    rows = _Rows(math.floor(scenario.duration_s * cam_rate) + 2)
    ctl_t: list[int] = []
    ctl_u: list[tuple[float, float, float, float]] = []
    rec_k = next_rec = 0
    touchdown: Touchdown | None = None
    outcome = "timeout"
    n = 0
    while True:
        t_ns = n * dt_ns
        t_s = t_ns * 1e-9
        if n in (clock.next_obs, next_rec):
            rel = relative_state(x, *deck.state_at(t_s))
        if n == clock.next_obs:
            ctl.hold(clock.observe(observer, n, t_ns, rel))
        if n % every == 0:
            _reorthonormalize_vec(x)
            ctl.hold(clock.receive(n))
            ctl.tick(x, t_ns)
            ctl_t.append(t_ns)
            ctl_u.append(ctl.cmd)
            if progress is not None and n % max(every, n_max // 100) == 0:
                progress(min(n / n_max, 1.0) if n_max > 0 else 1.0)
        if n == next_rec:
            age = (t_ns - ctl.held_t) * 1e-9
            rows.add(t_ns, n, rel, ctl.used, age, gate.traj.evaluate(t_s))
            rec_k += 1
            next_rec = round(rec_k * phys_hz / cam_rate)
        if n >= n_max:
            break
        cmd = ctl.cmd
        x_new = _rk4_vec(x, cmd, dt_s, k) if plant is None else plant.advance(x, cmd, n)
        j = (n + 1) // every  # the deck at the last control tick: a cheap "far from it" test
        if j >= grid.filled:
            grid.fill()
        p, q = Pl[j], Nl[j]
        d = (x_new[0] - p[0]) * q[0] + (x_new[1] - p[1]) * q[1] + (x_new[2] - p[2]) * q[2]
        if d > -reach:
            p_pad, R_pad, _ = deck.pose((n + 1) * dt_s)
            h_new = _gear_height_moving(x_new, gear, p_pad, R_pad)
            if h_new >= 0.0:
                sub = None if plant is None else plant.substep(x)
                touchdown = _touchdown(
                    x, cmd, n * dt_s, dt_s, x_new, h_new, k, gear, scenario, deck, sub
                )
                outcome = "touchdown"
                break
        if n % every == 0 and not all(abs(v) < _DIVERGED for v in x_new[:18]):
            outcome = "diverged"
            break
        x = x_new
        n += 1
    if progress is not None:
        progress(1.0)
    res = _result(
        rows, ctl_t, ctl_u, touchdown=touchdown, outcome=outcome, n_observations=clock.n_obs,
        n_dropouts=clock.n_drop, scenario=scenario, params=params,
    )  # fmt: skip
    samples = deck.sample(np.asarray(res.t_ns * 1e-9, dtype=np.float64))
    contact = None if touchdown is None else deck_motion_at(deck, touchdown.time_s)
    return res, DeckRun(deck=samples, descent_start_s=gate.t_desc, contact=contact)


class _DeckControl:
    """The control side of the deck loop: the held estimate, the used one, the commands.

    At a control tick (:meth:`tick`) the held estimate is brought to the tick by the camera
    clock (:meth:`CameraClock.used_estimate`: constant velocity, or the ``imu`` observer's dead
    reckoning and newest IMU sample), the relative reference and ``R̂_D`` come from the
    :class:`_DescentGate`, and the flatness controller runs in ``n`` with the aircraft's
    inertial attitude and body rates: the true ones (an ideal INS) for an observer without an
    IMU, the IMU's for the ``imu`` observer (module docstring, "Attitude").
    """

    def __init__(self, observer: Observer, clock: CameraClock, gate: _DescentGate,
                 deck: ShipDeck, params: HelicopterParams, gains: ControllerGains,
                 ctl_dt_s: float, u_trim: Controls) -> None:  # fmt: skip
        self.observer, self.clock, self.gate, self.deck = observer, clock, gate, deck
        self.params, self.gains, self.dt_s = params, gains, ctl_dt_s
        self.memory = initial_controller_state(u_trim)
        self.cmd = u_trim.as_tuple()
        self.held: StateEstimate | None = None
        self.used: StateEstimate | None = None
        self.held_t = 0

    def hold(self, est: StateEstimate | None) -> None:
        """Keep ``est`` (a new valid estimate that reached the controller) as the held one."""
        if est is not None:
            self.held, self.held_t = est, int(est.t_ns)

    def tick(self, x: list[float], t_ns: int) -> None:
        """Run the controller at ``t_ns`` on the inertial state ``x`` (after the held
        estimate is updated); before the first estimate the trim controls stay."""
        if self.held is None:
            return
        t_s = t_ns * 1e-9
        R_n_b = np.array(x[6:15]).reshape(3, 3)
        w_b = np.array(x[15:18])
        rel: list[RigidBodyState] = []

        def truth() -> RigidBodyState:
            if not rel:
                rel.append(relative_state(x, *self.deck.state_at(t_s)))
            return rel[0]

        used = self.clock.used_estimate(self.held, self.observer, truth, t_ns)
        if self.clock.imu_attitude(self.observer):
            # The IMU's attitude and rate errors, drawn on the deck-relative state the observer
            # sees, carried to the inertial attitude and rates: R = R_n (R_relᵀ R̂_rel),
            # ω = ω_b + (ω̂_rel − ω_rel).
            r = truth()
            R_n_b = R_n_b @ (r.R_w_b.T @ used.R_w_b)
            w_b = w_b + (used.omega_b - r.omega_b)
        self.used = used
        ref_rel, R_d = self.gate.reference(t_s, used, R_n_b, self.dt_s)
        est_n, ref_n = _inertial_inputs(used, R_n_b, w_b, ref_rel, R_d)
        u, self.memory = flatness_control(
            est_n, ref_n, self.memory, self.dt_s, params=self.params, gains=self.gains
        )
        self.cmd = u.as_tuple()


def _touchdown(x0: list[float], cmd: tuple[float, float, float, float], t0_s: float,
               dt_s: float, x1: list[float], h1: float, k: _K,
               gear: tuple[tuple[float, float, float], ...], scenario: Scenario, deck: ShipDeck,
               substep: Callable[[float], list[float]] | None = None) -> Touchdown:  # fmt: skip
    """Contact time (regula falsi on the moving plane), judged relative to the deck.

    ``substep(tc)``: the state ``tc`` s into the step from ``x0`` (a
    :class:`~vislog.sim.plant.Plant`'s held wrench; default RK4 with ``cmd`` held)."""
    moving = replace(scenario, pad_motion=deck)
    td = _locate_touchdown(x0, cmd, t0_s, dt_s, x1, h1, k, gear, moving, substep)
    tc = td.time_s - t0_s
    if tc <= 0.0:
        xc = list(x0)
    elif substep is None:
        xc = _rk4_vec(x0, cmd, tc, k)
    else:
        xc = substep(tc)
    _reorthonormalize_vec(xc)
    rel = relative_state(xc, *deck.state_at(td.time_s))
    return judge_touchdown(
        td.time_s, rel.p_w_b, rel.v_w, rel.R_w_b,
        max_horizontal_m=DECK_MAX_HORIZONTAL_M, max_speed_mps=DECK_MAX_SPEED_TOWARD_DECK_MPS,
        max_tilt_deg=DECK_MAX_TILT_DEG, speed_name="speed toward the deck",
        tilt_name="tilt to the deck",
    )  # fmt: skip


def deck_motion_at(deck: ShipDeck, t_s: float) -> dict[str, object]:
    """The deck's own motion at ``t_s`` (``summary.json`` ``touchdown.deck``; NED, SI units)."""
    s = deck.sample(np.array([float(t_s)]))
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(s.R_n_d[0, 2, 2])))))
    return {
        "position_m": [float(v) for v in s.p_n_d[0]],
        "velocity_mps": [float(v) for v in s.v_n[0]],
        "omega_radps": [float(v) for v in s.omega_d[0]],
        "heave_rate_mps": float(s.v_n[0, 2]),
        "roll_deg": math.degrees(float(s.roll_rad[0])),
        "pitch_deg": math.degrees(float(s.pitch_rad[0])),
        "tilt_deg": tilt,
    }
