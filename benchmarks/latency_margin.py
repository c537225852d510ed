"""Why camera latency breaks the pure-vision loop once the actuators lag: the attitude loop's
phase margin, and the closed loop flown with the true state and with vision.

Usage::

    python benchmarks/latency_margin.py [--seeds 3] [--no-fly]

Part 1 (instant): the linearised roll loop of the controller (:mod:`vislog.sim.attitude_design`,
the model that ``attitude_gains = "lag_aware"`` designs with; ``docs/simulation.md`` §3,
``k_R = J ω_n²``, ``k_Ω = 2ζJω_n``, the default gains) on ``J s²``, behind the servo
(``servo_tau_s``) and flapping (``flapping_tau_s``) first-order lags, the 100 Hz control hold
(half a tick of delay) and a camera estimate of age ``a`` uniform over
``[L, L + 1/camera_hz]`` (``L`` the latency): the proportional term sees the attitude
predicted with the frame's rate, ``θ(t − a) + a θ̇(t − a)``, the damping term the frame's rate
``θ̇(t − a)``. It prints the crossover and the phase margin against the latency, with and
without the lags. The loop averages the age over the frame (a describing-function view of the
sampled loop) and leaves out the rotor's own damping: it is pessimistic against the simulation
(its zero margin with the lags lies near 3 ms of latency, where the flights lose the roll loop
between 15 and 20 ms), so read it for the trend, not the threshold.

Part 2 (minutes on a loaded 2-core machine): the Fig. 4 landing flown (a) with the true state
sampled at 30 Hz, servo 0.033 s and flapping 0.05 s on, at 0-30 ms of latency (no estimation
noise at all: what remains is the loop), and (b) with pure vision (2 px, points) without the
actuator lags, the paper's own plant, at 20-100 ms, over ``--seeds`` seeds.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from vislog.sim import Scenario
from vislog.sim.attitude_margin import roll_loop_margin
from vislog.sim.closed_loop import run_closed_loop
from vislog.sim.observers import TruthObserver, build_observer

LAG = {"servo_tau_s": 0.033, "flapping_tau_s": 0.05}


def margin(latency_s: float, servo_s: float, flap_s: float) -> tuple[float, float]:
    """``(crossover rad/s, phase margin deg)`` of the roll loop with the default gains
    (:func:`vislog.sim.attitude_margin.roll_loop_margin`, the model of the module docstring)."""
    return roll_loop_margin(
        wn_radps=8.0,
        zeta=0.8,
        servo_tau_s=servo_s,
        flapping_tau_s=flap_s,
        delay_s=latency_s,
        frame_s=1 / 30,
        hold_s=0.005,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--no-fly", action="store_true")
    a = ap.parse_args()
    print("latency ms | with servo+flapping lag: crossover rad/s, PM deg | without lags")
    for L in (0.0, 0.01, 0.02, 0.05, 0.1):
        wl, pl = margin(L, 0.033, 0.05)
        w0, p0 = margin(L, 0.0, 0.0)
        print(
            f"{L * 1e3:6.0f}     | {wl:5.1f}, {pl:6.1f}                          | {w0:5.1f}, {p0:6.1f}"
        )
    if a.no_fly:
        return
    base = replace(Scenario(), **LAG)  # type: ignore[arg-type]
    for L in (0.0, 0.01, 0.015, 0.02, 0.03):
        res = run_closed_loop(replace(base, camera_latency_s=L), TruthObserver(30.0))
        t = res.t_ns * 1e-9
        late = (t > 10.0) & (t < 18.0)
        print(
            f"true state 30 Hz, lags, {L * 1e3:4.0f} ms: {res.outcome}, success {res.success}, "
            f"max |omega| 10-18 s {np.abs(res.omega_b[late]).max():.3f} rad/s",
            flush=True,
        )
    for L in (0.02, 0.05, 0.1):
        ok = 0
        for seed in range(a.seeds):
            sc = replace(Scenario(seed=seed), camera_latency_s=L)
            obs = build_observer("vision", sc, seed=seed, flow_noise_pxps=2.0).observer
            ok += int(run_closed_loop(sc, obs).success)
        print(f"pure vision 2 px, no lags, {L * 1e3:4.0f} ms: {ok}/{a.seeds} landed", flush=True)


if __name__ == "__main__":
    main()
