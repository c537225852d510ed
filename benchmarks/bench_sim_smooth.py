"""The offline smoother on the simulator's own landings, with and without the flight conditions.

Usage::

    python benchmarks/bench_sim_smooth.py [--seeds 0,1,2] [--conditions calm,lag,lag+turb]
                                          [--observer vision|imu|kalman]
                                          [--imu-attitude filter|ideal]
                                          [--kalman-attitude vision|model]
                                          [--kalman-position constant_velocity|model]

For each seed and condition: fly the Fig. 4 landing with the paper's vision loop (2 px, 30 Hz),
estimate its recorded tracks frame by frame (what ``vislog estimate TRACKS`` does) and smooth
them (``vislog estimate --smooth``, :func:`vislog.fusion.smoother.smooth_trajectory` with the
per-frame covariances), and print the RMSE ratio smoothed / per-frame against the recorded truth
for the body rate and the position. Conditions (``docs/simulation.md`` §9): ``calm`` is the
paper's loop; ``lag`` adds servos (``servo_tau_s`` 0.033 s, 0.10 s/60°) and the flapping lag
(``flapping_tau_s`` 0.05 s); ``lag+turb`` also moderate Dryden turbulence in a 3 m/s wind.
``--observer`` is what flies the landing: ``vision`` (default, the paper's loop: attitude and
rates from each frame) or ``imu`` (attitude and rates from the simulated IMU, position and
velocity from vision) or ``kalman`` (the vision estimates filtered; attitude from vision);
the smoother always runs on the camera's tracks alone. ``--imu-attitude`` sets the scenario's
``imu_attitude`` (the ``imu`` observer's attitude: its complementary filter or the ideal AHRS;
default: the scenario's default); ``--kalman-attitude`` sets ``kalman_attitude`` (the
``kalman`` observer's attitude and rates: each frame's, or filtered on the commanded moments)
and ``--kalman-position`` ``kalman_position`` (its position filter's known input: none, or the
commanded thrust).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from vislog.estimation.pipeline import estimate_tracks
from vislog.fusion.smoother import smooth_trajectory
from vislog.sim import run_closed_loop
from vislog.sim.observers import build_observer
from vislog.sim.scenario import Scenario

CONDITIONS = {
    "calm": {},
    "lag": {"servo_tau_s": 0.033, "flapping_tau_s": 0.05},
    "lag+turb": {
        "servo_tau_s": 0.033,
        "flapping_tau_s": 0.05,
        "turbulence": "moderate",
        "wind_speed_mps": 3.0,
    },
}


def _rmse(e: np.ndarray) -> float:
    ok = np.isfinite(e).all(axis=1)
    return float(np.sqrt((e[ok] ** 2).sum(axis=1).mean()))


def ratios(scenario: Scenario, observer: str = "vision") -> dict[str, float]:
    """Smoothed / per-frame RMSE of the body rate and the position on one simulated landing
    flown with ``observer`` in the loop."""
    # The image-velocity noise ``vislog simulate`` uses (vislog.sim.overrides).
    setup = build_observer(observer, scenario, seed=scenario.seed, flow_noise_pxps=2.0)
    res = run_closed_loop(scenario, setup.observer)
    assert setup.vision is not None
    tracks = setup.vision.tracks()
    est = estimate_tracks(tracks, setup.vision.camera, setup.reference, workers=1)
    i = np.searchsorted(res.t_ns, est.t_ns)
    t = (est.t_ns - est.t_ns[0]) * 1e-9
    sm = smooth_trajectory(
        t, est.R_w_b, est.p_w_b, est.v_b, est.omega_b, est.pose_ok, est.velocity_ok,
        pose_cov=est.pose_cov, velocity_cov=est.velocity_cov,
    )  # fmt: skip
    w, p = res.omega_b[i], res.p_w_b[i]
    return {
        "omega": _rmse(sm.omega_b - w) / _rmse(est.omega_b - w),
        "pos": _rmse(sm.p_w_b - p) / _rmse(est.p_w_b - p),
        "omega_step_radps": _rmse(np.diff(w, axis=0)),
        "omega_frame_radps": _rmse(est.omega_b - w),
        "success": float(res.success),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--observer", default="vision", choices=("vision", "imu", "kalman"))
    ap.add_argument("--imu-attitude", default=None, choices=("filter", "ideal"))
    ap.add_argument("--kalman-attitude", default=None, choices=("vision", "model"))
    ap.add_argument("--kalman-position", default=None, choices=("constant_velocity", "model"))
    a = ap.parse_args()
    extra = {} if a.imu_attitude is None else {"imu_attitude": a.imu_attitude}
    if a.kalman_attitude is not None:
        extra["kalman_attitude"] = a.kalman_attitude
    if a.kalman_position is not None:
        extra["kalman_position"] = a.kalman_position
    for name in a.conditions.split(","):
        rows = []
        for seed in (int(s) for s in a.seeds.split(",")):
            sc = replace(Scenario(seed=seed), **CONDITIONS[name], **extra)  # type: ignore[arg-type]
            r = ratios(sc, a.observer)
            rows.append(r)
            print(
                f"{name:9s} seed {seed}: omega {r['omega']:.2f}x  pos {r['pos']:.2f}x  "
                f"(true rate step {r['omega_step_radps']:.3f} rad/s per frame, per-frame "
                f"error {r['omega_frame_radps']:.3f} rad/s, landed {bool(r['success'])})",
                flush=True,
            )
        om = [r["omega"] for r in rows]
        po = [r["pos"] for r in rows]
        print(f"{name:9s} median: omega {np.median(om):.2f}x  pos {np.median(po):.2f}x", flush=True)


if __name__ == "__main__":
    main()
