"""Closed-loop landing simulation: full model, observer, flatness controller, touchdown verdict.

Timing (all on an integer-nanosecond grid, ``t_n = n · dt_ns``): the full model is integrated with
RK4 at ``physics_hz``; the controller runs every ``control_every`` physics steps and its output is
held constant in between (zero-order hold); the observer is called at the physics step nearest to
each multiple of ``1/observer.rate_hz``; the arrays of :class:`SimResult` are recorded at the
physics step nearest to each multiple of ``1/camera_hz``. At a control tick the loop

1. predicts the last valid estimate to the tick with constant velocity (or the observer's
   ``predict``)
   (:func:`vislog.sim.observers.base.predict_estimate`; ``None``, ``valid=False`` and non-finite
   observations are counted as dropouts and keep the previous estimate);
2. evaluates the reference and calls :func:`vislog.sim.controller.flatness_control`; before the
   first valid estimate it holds the hover-trim controls;
3. hands the tick's command to the observer's ``command(t_ns, cmd)`` where it has one (the
   ``kalman`` observer's attitude filter on the commanded moments).

The rotation block of the state is projected back onto SO(3)
(:func:`vislog.geometry.so3.project_to_so3`) at every control tick; between two ticks RK4 keeps
``‖RᵀR − I‖`` near 1e-15.

**Touchdown** is a physical event: the run stops when the lowest landing-gear point
(:attr:`HelicopterParams.gear_points_b_m`) reaches the pad plane. The crossing inside the last
physics step is located by regula falsi on partial RK4 steps (to < 1 µm), and the state there is
judged against :data:`SUCCESS_MAX_HORIZONTAL_M`, :data:`SUCCESS_MAX_VERTICAL_SPEED_MPS` and
:data:`SUCCESS_MAX_TILT_DEG` (``docs/simulation.md`` §5).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import quat_wxyz_from_matrix
from vislog.sim.attitude_design import flown_bandwidths
from vislog.sim.camera_clock import CameraClock
from vislog.sim.controller import (
    ControllerGains,
    flatness_control,
    initial_controller_state,
)
from vislog.sim.dynamics import (
    _K,
    _pack,
    _reorthonormalize_vec,
    _rigid_consts,
    _rk4_vec,
    _saturate4,
    _wrench,
    hover_state,
    rk4_stepper,
)
from vislog.sim.observers.base import Observer, StateEstimate
from vislog.sim.params import HelicopterParams
from vislog.sim.plant import Plant
from vislog.sim.reference_path import ReferencePath
from vislog.sim.scenario import Scenario, has_plant_conditions
from vislog.sim.state import RigidBodyState

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
_st = RigidBodyState.from_vector  # a flat state vector as a RigidBodyState

#: Touchdown succeeds if the c.g. is at most this far (horizontally) from the pad centre, m.
SUCCESS_MAX_HORIZONTAL_M = 0.2
#: ... and the vertical speed toward the pad is at most this, m/s.
SUCCESS_MAX_VERTICAL_SPEED_MPS = 0.5
#: ... and the body z axis is tilted from the pad normal by at most this, degrees.
SUCCESS_MAX_TILT_DEG = 5.0

#: A state component beyond this magnitude (or non-finite) ends the run as "diverged".
_DIVERGED = 1e6


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Touchdown:
    """State at the first contact of the landing gear with the pad, and the verdict.

    Attributes
    ----------
    time_s : float
        Contact time, s.
    position_m : (3,) float64
        Position of the c.g. in the pad frame at contact, m.
    horizontal_error_m : float
        Horizontal distance of the c.g. from the pad centre, m.
    vertical_speed_mps : float
        Speed toward the pad (along the pad normal, positive = descending), m/s.
    tilt_deg : float
        Angle between the body z axis and the pad normal, degrees.
    success : bool
        All three within the module thresholds.
    reason : str
        ``"ok"`` or which thresholds were exceeded.
    """

    time_s: float
    position_m: FloatArray
    horizontal_error_m: float
    vertical_speed_mps: float
    tilt_deg: float
    success: bool
    reason: str


def judge_touchdown(
    time_s: float,
    p_pad_b: FloatArray,
    v_pad: FloatArray,
    R_pad_b: FloatArray,
    *,
    max_horizontal_m: float = SUCCESS_MAX_HORIZONTAL_M,
    max_speed_mps: float = SUCCESS_MAX_VERTICAL_SPEED_MPS,
    max_tilt_deg: float = SUCCESS_MAX_TILT_DEG,
    speed_name: str = "vertical speed",
    tilt_name: str = "tilt",
) -> Touchdown:
    """Verdict on a contact state given in the pad frame.

    Parameters
    ----------
    time_s : float
        Contact time, s.
    p_pad_b : (3,) float64
        c.g. position in the pad frame, m.
    v_pad : (3,) float64
        c.g. velocity relative to the pad, in the pad frame, m/s.
    R_pad_b : (3, 3) float64
        Attitude relative to the pad frame.
    max_horizontal_m, max_speed_mps, max_tilt_deg : float
        Success limits (m, m/s, degrees); the static pad's by default (a ship deck passes its
        own, :mod:`vislog.sim.deck_loop`).
    speed_name, tilt_name : str
        How the failure reasons name the speed and the tilt.
    """
    p = np.array(p_pad_b, dtype=np.float64)
    horizontal = float(math.hypot(p[0], p[1]))
    vz = float(v_pad[2])
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(R_pad_b[2, 2])))))
    failures = []
    if horizontal > max_horizontal_m:
        failures.append(f"horizontal error {horizontal:.3f} m > {max_horizontal_m} m")
    if abs(vz) > max_speed_mps:
        failures.append(f"{speed_name} {vz:.3f} m/s > {max_speed_mps} m/s")
    if tilt > max_tilt_deg:
        failures.append(f"{tilt_name} {tilt:.2f} deg > {max_tilt_deg} deg")
    p.setflags(write=False)
    return Touchdown(
        time_s=float(time_s),
        position_m=p,
        horizontal_error_m=horizontal,
        vertical_speed_mps=vz,
        tilt_deg=tilt,
        success=not failures,
        reason="; ".join(failures) if failures else "ok",
    )


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class SimResult:
    """Everything one closed-loop run produced (no files are written).

    Camera-rate arrays (``N`` rows, times ``t_ns``):

    Attributes
    ----------
    t_ns : (N,) int64
        Sample times, ns.
    p_w_b, v_w, v_b, omega_b : (N, 3) float64
        True position (m), velocity in ``w`` and in ``b`` (m/s), body rate (rad/s).
    R_w_b : (N, 3, 3) float64
        True attitude. ``q_w_b`` (N, 4): the same as Hamilton quaternions, wxyz.
    est_p_w_b, est_v_w, est_omega_b : (N, 3) float64
        The (predicted) estimate the controller used at the latest control tick; NaN before the
        first valid estimate. ``est_R_w_b`` (N, 3, 3) likewise.
    est_age_s : (N,) float64
        Time since the observation the used estimate came from, s (NaN if none).
    ref_p_w : (N, 3) float64; ref_psi_rad : (N,) float64
        Reference position and heading.
    u_t_ns : (M,) int64
        Control-rate times, ns; ``T_M_N, T_T_N, a1s_rad, b1s_rad`` (M,) the commanded controls.
    touchdown : Touchdown or None
        Contact record; ``None`` if the gear never touched the pad.
    outcome : str
        ``"touchdown"``, ``"timeout"`` (no contact within ``duration_s``) or ``"diverged"``.
    n_observations, n_dropouts : int
        Observer calls, and those that returned ``None`` or ``valid=False``.
    scenario : Scenario; params : HelicopterParams
        The inputs of the run.
    """

    t_ns: IntArray
    p_w_b: FloatArray
    R_w_b: FloatArray
    q_w_b: FloatArray
    v_w: FloatArray
    v_b: FloatArray
    omega_b: FloatArray
    est_p_w_b: FloatArray
    est_v_w: FloatArray
    est_R_w_b: FloatArray
    est_omega_b: FloatArray
    est_age_s: FloatArray
    ref_p_w: FloatArray
    ref_psi_rad: FloatArray
    u_t_ns: IntArray
    T_M_N: FloatArray
    T_T_N: FloatArray
    a1s_rad: FloatArray
    b1s_rad: FloatArray
    touchdown: Touchdown | None
    outcome: str
    n_observations: int
    n_dropouts: int
    scenario: Scenario
    params: HelicopterParams

    @property
    def success(self) -> bool:
        """True when the run ended in a successful touchdown."""
        return self.touchdown is not None and self.touchdown.success


def _diverged(x: list[float]) -> bool:
    """Whether an entry of the 18 state entries ``x[:18]`` is not ``abs(v) < _DIVERGED`` (beyond
    it, or NaN): the run has diverged."""
    return not all(map(_DIVERGED.__gt__, map(abs, x[:18])))


def _gear_height_static(x: list[float], gear: tuple[tuple[float, float, float], ...]) -> float:
    """Largest z (down) of the gear points in ``w``: ``≥ 0`` means contact with the level pad."""
    pz, r20, r21, r22 = x[2], x[12], x[13], x[14]
    # ``max`` of the generator, written out (it runs every RK4 step): the first largest value.
    best = -math.inf
    first = True
    for gx, gy, gz in gear:
        z = pz + r20 * gx + r21 * gy + r22 * gz
        if first or z > best:
            best, first = z, False
    return best


def _gear_height_moving(
    x: list[float],
    gear: tuple[tuple[float, float, float], ...],
    p_pad: FloatArray,
    R_pad: FloatArray,
) -> float:
    R = np.array(x[6:15]).reshape(3, 3)
    q = np.asarray(gear, dtype=np.float64) @ R.T + np.array(x[0:3])
    return float(np.max((q - p_pad) @ R_pad[:, 2]))


class _Recorder:
    """The arrays of a :class:`SimResult`, filled during the run.

    Camera-rate rows (``n_rec`` at most): time, the 18 state entries ``(p, v, R, ω)``, the used
    estimate in the same layout, its age and the reference ``(p, ψ)``; control-rate rows
    (``n_ctl`` at most): time and the four commanded controls.
    """

    def __init__(self, n_rec: int, n_ctl: int) -> None:
        self.n_rec = n_rec
        self.t = np.zeros(n_rec, dtype=np.int64)
        self.x = np.full((n_rec, 18), np.nan)
        self.est = np.full((n_rec, 18), np.nan)
        self.age = np.full(n_rec, np.nan)
        self.ref = np.full((n_rec, 4), np.nan)
        self.n_ctl = n_ctl
        self.ctl_t = np.zeros(n_ctl, dtype=np.int64)
        self.ctl_u = np.zeros((n_ctl, 4))
        self.i = 0
        self.i_ctl = 0

    def control(self, t_ns: int, cmd: tuple[float, float, float, float]) -> None:
        """Log the controls commanded at ``t_ns``."""
        if self.i_ctl < self.n_ctl:
            self.ctl_t[self.i_ctl] = t_ns
            self.ctl_u[self.i_ctl] = cmd
            self.i_ctl += 1

    def sample(
        self,
        t_ns: int,
        x: list[float],
        traj: ReferencePath,
        used: StateEstimate | None,
        held_obs_t_ns: int,
    ) -> None:
        """Record the state ``x``, the reference and the used estimate at ``t_ns``."""
        i = self.i
        if i >= self.n_rec:
            return
        self.t[i] = t_ns
        self.x[i] = x[:18]
        r = traj.evaluate(t_ns * 1e-9)
        self.ref[i, :3] = r.p
        self.ref[i, 3] = r.psi
        if used is not None:
            self.est[i, 0:3] = used.p_w_b
            self.est[i, 3:6] = used.v_w
            self.est[i, 6:15] = used.R_w_b.ravel()
            self.est[i, 15:18] = used.omega_b
            self.age[i] = (t_ns - held_obs_t_ns) * 1e-9
        self.i = i + 1

    def result(
        self,
        *,
        touchdown: Touchdown | None,
        outcome: str,
        n_observations: int,
        n_dropouts: int,
        scenario: Scenario,
        params: HelicopterParams,
    ) -> SimResult:
        """The :class:`SimResult` of the rows recorded so far."""
        R_rec = self.x[: self.i, 6:15].reshape(-1, 3, 3)
        v_w = self.x[: self.i, 3:6]
        return SimResult(
            t_ns=self.t[: self.i].copy(),
            p_w_b=self.x[: self.i, 0:3].copy(),
            R_w_b=R_rec.copy(),
            q_w_b=np.asarray(quat_wxyz_from_matrix(R_rec)),
            v_w=v_w.copy(),
            v_b=np.einsum("nji,nj->ni", R_rec, v_w),
            omega_b=self.x[: self.i, 15:18].copy(),
            est_p_w_b=self.est[: self.i, 0:3].copy(),
            est_v_w=self.est[: self.i, 3:6].copy(),
            est_R_w_b=self.est[: self.i, 6:15].reshape(-1, 3, 3).copy(),
            est_omega_b=self.est[: self.i, 15:18].copy(),
            est_age_s=self.age[: self.i].copy(),
            ref_p_w=self.ref[: self.i, 0:3].copy(),
            ref_psi_rad=self.ref[: self.i, 3].copy(),
            u_t_ns=self.ctl_t[: self.i_ctl].copy(),
            T_M_N=self.ctl_u[: self.i_ctl, 0].copy(),
            T_T_N=self.ctl_u[: self.i_ctl, 1].copy(),
            a1s_rad=self.ctl_u[: self.i_ctl, 2].copy(),
            b1s_rad=self.ctl_u[: self.i_ctl, 3].copy(),
            touchdown=touchdown,
            outcome=outcome,
            n_observations=n_observations,
            n_dropouts=n_dropouts,
            scenario=scenario,
            params=params,
        )


def _timing(
    scenario: Scenario, observer: Observer
) -> tuple[int, float, int, float, int, float, float]:
    """``(dt_ns, dt_s, control_every, physics_hz, n_max, observer_hz, camera_hz)`` of a run."""
    dt_ns = scenario.physics_dt_ns
    phys_hz = scenario.physics_hz
    obs_rate = float(observer.rate_hz)
    if not obs_rate > 0.0:
        raise ValueError(f"observer.rate_hz must be > 0, got {obs_rate}")
    n_max = round(scenario.duration_s * phys_hz)
    return dt_ns, dt_ns * 1e-9, scenario.control_every, phys_hz, n_max, obs_rate, scenario.camera_hz


def run_closed_loop(
    scenario: Scenario,
    observer: Observer,
    params: HelicopterParams = HelicopterParams(),  # noqa: B008 (frozen, immutable default)
    *,
    progress: Callable[[float], None] | None = None,
    gains: ControllerGains | None = None,
    controller_params: HelicopterParams | None = None,
    compiled: bool = False,
) -> SimResult:
    """Simulate the landing of ``scenario`` with ``observer`` in the feedback loop.

    Parameters
    ----------
    scenario : Scenario
        Start, reference, rates and time limit.
    observer : Observer
        Source of the estimates the controller uses (e.g. ``TruthObserver()``).
    params : HelicopterParams
        Plant (the simulated helicopter).
    progress : callable or None
        Called with the fraction of ``duration_s`` simulated, in [0, 1], about every 1 %, and with
        1.0 at the end.
    gains : ControllerGains or None
        Controller gains; default ``ControllerGains.from_bandwidths(controller_params)`` with the
        scenario's attitude gains (:func:`vislog.sim.attitude_design.flown_bandwidths`).
    controller_params : HelicopterParams or None
        Design model of the controller (default: ``params``); differ from ``params`` to test
        robustness to model error.
    compiled : bool
        RK4 by the numba kernel (:mod:`vislog.sim._rk4_compiled`; the same bits; ensembles).

    Returns
    -------
    SimResult
        Camera-rate truth / estimate / reference arrays, control-rate controls, touchdown.
    """
    design = params if controller_params is None else controller_params
    gains = _flown_gains(scenario, observer, design) if gains is None else gains
    k = _pack(params)
    gear = tuple((float(a), float(b), float(c)) for a, b, c in params.gear_points_b_m)
    pad = scenario.pad_motion

    dt_ns, dt_s, every, phys_hz, n_max, obs_rate, cam_rate = _timing(scenario, observer)
    control_dt_s = every * dt_s

    traj = scenario.reference()
    state0, u_trim = hover_state(scenario.start_p_w_b, scenario.psi0_rad, params)
    x = state0.to_vector()
    memory = initial_controller_state(u_trim)
    cmd = u_trim.as_tuple()

    plant = Plant(scenario, params, k, cmd) if has_plant_conditions(scenario) else None
    clock = CameraClock(scenario, phys_hz, obs_rate)
    rec = _Recorder(math.floor(scenario.duration_s * cam_rate) + 2, n_max // every + 2)
    rec_k = next_rec = 0
    held: StateEstimate | None = None
    used: StateEstimate | None = None
    held_obs_t_ns = 0
    progress_every = max(every, n_max // 100)
    touchdown: Touchdown | None = None
    outcome = "timeout"

    advance = _advancer(k, gear, pad, dt_s, compiled, plant)
    kernel = _control_kernel(compiled)
    on_command = getattr(observer, "command", None)  # filters on the commands (kalman_attitude)
    n = 0
    while True:
        t_ns = n * dt_ns
        if n == clock.next_obs:
            est = clock.observe(observer, n, t_ns, _st(x))
            if est is not None:
                held, held_obs_t_ns = est, int(est.t_ns)
        if n % every == 0:
            _reorthonormalize_vec(x)
            arrived = clock.receive(n)
            if arrived is not None:
                held, held_obs_t_ns = arrived, int(arrived.t_ns)
            if held is not None:
                used = clock.used_estimate(held, observer, partial(_st, x), t_ns)
                ref = traj.evaluate(t_ns * 1e-9)
                u, memory = flatness_control(
                    used, ref, memory, control_dt_s, params=design, gains=gains, kernel=kernel
                )
                cmd = u.as_tuple()
            rec.control(t_ns, cmd)
            if on_command is not None:
                on_command(t_ns, cmd)
            if progress is not None and n % progress_every == 0:
                progress(min(n / n_max, 1.0) if n_max > 0 else 1.0)
        if n == next_rec:
            rec.sample(t_ns, x, traj, used, held_obs_t_ns)
            rec_k += 1
            next_rec = round(rec_k * phys_hz / cam_rate)
        if n >= n_max:
            break

        # The steps to the next event (observation, tick, record, limit); see _advancer.
        n_stop = min(clock.next_obs, next_rec, n_max, (n // every + 1) * every)
        x, x_new, n, h_new = advance(x, cmd, n, n_stop, n % every == 0)
        if h_new >= 0.0:
            sub = None if plant is None else plant.substep(x)
            touchdown = _locate_touchdown(
                x, cmd, n * dt_s, dt_s, x_new, h_new, k, gear, scenario, sub
            )
            outcome = "touchdown"
            break
        if n % every == 0 and _diverged(x_new):
            outcome = "diverged"
            break
        x = x_new
        n += 1

    if progress is not None:
        progress(1.0)

    return rec.result(
        touchdown=touchdown, outcome=outcome, n_observations=clock.n_obs,
        n_dropouts=clock.n_drop, scenario=scenario, params=params,
    )  # fmt: skip


def _flown_gains(
    scenario: Scenario, observer: Observer, design: HelicopterParams
) -> ControllerGains:
    """The controller's gains for ``design`` with the scenario's attitude bandwidths as flown with
    ``observer`` (:func:`vislog.sim.attitude_design.flown_bandwidths`)."""
    wn, zeta = flown_bandwidths(scenario, observer)
    return ControllerGains.from_bandwidths(design, attitude_wn_radps=wn, attitude_zeta=zeta)


def _control_kernel(compiled: bool) -> Callable[..., tuple[float, ...]] | None:
    """The compiled controller algebra for ``compiled`` runs (the ensembles':
    :mod:`vislog.sim._control_compiled`, the same bits), else ``None`` (Python)."""
    if not compiled:
        return None
    from vislog.sim._control_compiled import demand

    return demand


#: ``advance(x, cmd, n, n_stop, check) -> (x_prev, x_new, n_last, h_new)`` (:func:`_advancer`).
_Advance = Callable[
    [list[float], tuple[float, float, float, float], int, int, bool],
    tuple[list[float], list[float], int, float],
]


def _advancer(
    k: _K,
    gear: tuple[tuple[float, float, float], ...],
    pad: Any,
    dt_s: float,
    compiled: bool,
    plant: Plant | None = None,
) -> _Advance:
    """``advance(x, cmd, n, n_stop, check)``: the RK4 steps ``n .. n_stop - 1`` of the loop,
    stopping at the first whose gear reaches the pad and, with ``check`` (``n`` is a control
    tick), after the first step if it diverged (:func:`_diverged`); returns ``(x_prev, x_new,
    n_last, h_new)`` of the last step taken (``n_last``: its index; ``h_new``: the gear height
    after it, ``>= 0`` at contact). Each step is the one :func:`rk4_stepper` takes, so a burst
    equals single steps. ``compiled`` on the level pad: the burst runs in the numba kernel
    (:func:`vislog.sim._rk4_compiled.free_steps`, the same bits). With a ``plant`` (flight
    conditions) every step is :meth:`Plant.advance <vislog.sim.plant.Plant.advance>` in Python.
    """
    if plant is not None:
        return _stepping_advancer(plant.advance, gear, pad, plant.dt_s)
    if compiled and pad is None and k.tau <= 0.0:
        from vislog.sim._rk4_compiled import free_steps

        c_arr, gear_arr = np.array(_rigid_consts(k)), np.array(gear, dtype=np.float64)
        last: list[Any] = [None, None]

        def advance_compiled(
            x: list[float],
            cmd: tuple[float, float, float, float],
            n: int,
            n_stop: int,
            check: bool,
        ) -> tuple[list[float], list[float], int, float]:
            if len(x) != 18:
                raise ValueError("the compiled loop needs the 18-entry state (no actuator lag)")
            if cmd is not last[0]:
                last[0] = cmd  # held here, so its id cannot be reused while it is compared
                last[1] = np.array(_wrench(*_saturate4(cmd[0], cmd[1], cmd[2], cmd[3], k), k))
            limit = _DIVERGED if check else 0.0
            xp, xn, i, h = free_steps(
                np.array(x), last[1], dt_s, c_arr, gear_arr, n_stop - n, limit
            )
            return xp.tolist(), xn.tolist(), n + int(i), float(h)

        return advance_compiled
    step = rk4_stepper(k)

    def rk4_step(x: list[float], cmd: tuple[float, float, float, float], n: int) -> list[float]:
        return step(x, cmd, dt_s)

    return _stepping_advancer(rk4_step, gear, pad, dt_s)


def _stepping_advancer(
    step: Callable[[list[float], tuple[float, float, float, float], int], list[float]],
    gear: tuple[tuple[float, float, float], ...],
    pad: Any,
    dt_s: float,
) -> _Advance:
    """:func:`_advancer`'s ``advance`` in Python, by ``step(x, cmd, n)`` (the state after step
    ``n``) of ``dt_s`` seconds."""

    def advance(
        x: list[float], cmd: tuple[float, float, float, float], n: int, n_stop: int, check: bool
    ) -> tuple[list[float], list[float], int, float]:
        while True:
            x_new = step(x, cmd, n)
            if pad is None:
                h_new = _gear_height_static(x_new, gear)
            else:
                h_new = _gear_height_moving(x_new, gear, *pad.pose((n + 1) * dt_s)[:2])
            if h_new >= 0.0 or n + 1 >= n_stop or (check and _diverged(x_new)):
                return x, x_new, n, h_new
            x = x_new
            n += 1
            check = False

    return advance


def _locate_touchdown(
    x0: list[float],
    cmd: tuple[float, float, float, float],
    t0_s: float,
    dt_s: float,
    x1: list[float],
    h1: float,
    k: _K,
    gear: tuple[tuple[float, float, float], ...],
    scenario: Scenario,
    substep: Callable[[float], list[float]] | None = None,
) -> Touchdown:
    """Find the contact inside the step ``[t0, t0 + dt]`` (regula falsi) and judge it.

    ``substep(tc)``: the state ``tc`` seconds into the step from ``x0`` (default: RK4 with
    ``cmd`` held; a :class:`~vislog.sim.plant.Plant` gives its held wrench's).
    """
    pad = scenario.pad_motion

    def height(x: list[float], t_s: float) -> float:
        if pad is None:
            return _gear_height_static(x, gear)
        p_pad, R_pad, _ = pad.pose(t_s)
        return _gear_height_moving(x, gear, p_pad, R_pad)

    lo, hi = 0.0, dt_s
    h_lo, h_hi = height(x0, t0_s), h1
    xc, tc = x1, dt_s
    for _ in range(30):
        if h_hi - h_lo <= 0.0:
            break
        tc = lo + (hi - lo) * (-h_lo) / (h_hi - h_lo)
        if tc <= 0.0:
            xc, tc = x0, 0.0
            break
        xc = _rk4_vec(x0, cmd, tc, k) if substep is None else substep(tc)
        hc = height(xc, t0_s + tc)
        if abs(hc) < 1e-9:
            break
        if hc < 0.0:
            lo, h_lo = tc, hc
        else:
            hi, h_hi = tc, hc
    t_s = t0_s + tc
    p = np.array(xc[0:3])
    v = np.array(xc[3:6])
    R = project_rotation(xc)
    if pad is None:
        return judge_touchdown(t_s, p, v, R)
    p_pad, R_pad, v_pad = pad.pose(t_s)
    return judge_touchdown(t_s, R_pad.T @ (p - p_pad), R_pad.T @ (v - v_pad), R_pad.T @ R)


def project_rotation(x: list[float]) -> FloatArray:
    """Rotation block of a flat state vector, projected onto SO(3)."""
    y = list(x)
    _reorthonormalize_vec(y)
    return np.array(y[6:15]).reshape(3, 3)
