"""The offline smoother (``vislog estimate --smooth``): accuracy ratios and speed.

Run::

    python benchmarks/bench_smooth.py ratios [--seeds 3]
    python benchmarks/bench_smooth.py speed [--frames 100000]

``ratios``: on the synthetic descent (:func:`vislog.testing.synthetic_flight`, 600 frames) and
the manoeuvring flight (:func:`vislog.testing.manoeuvring_flight`, 540 frames) at 0.5/1/2/4 px
(image-velocity noise numerically equal, px/s, as in the paper), the smoothed RMSE against the
truth over the per-frame RMSE, for position, attitude, body velocity and angular velocity; with
the planar velocities, and with their errors scaled by 0.45 (a per-frame velocity ~2.2x
better). Means over ``--seeds`` noise draws. Prints a Markdown table (docs/smoothing.md).

``speed``: a ``--frames``-frame synthetic descent at 30 Hz, 25 features, 1 px: the per-frame
estimation (``estimate_tracks``, all cores) and the smoother on it with its per-frame
covariances (what ``vislog estimate --smooth`` does; process noise fitted): first in the
process (what a ``vislog estimate --smooth`` run pays: numba's import and load included),
again (the compiled code loaded), and with ``SmoothConfig(engine="numpy")`` (the batched numpy
recursion, the same equations: the peer; ``--no-numpy`` skips it); wall and CPU seconds (CPU
time is steadier on a shared machine).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from vislog.estimation.pipeline import estimate_tracks
from vislog.fusion import SmoothConfig, smooth_trajectory
from vislog.geometry.so3 import log_so3, matrix_from_quat_wxyz
from vislog.testing import manoeuvring_flight, synthetic_flight


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(np.sum(e * e, axis=1))))


def ratios(flight, method: str, covs: bool) -> dict[str, float]:  # type: ignore[no-untyped-def]
    est = estimate_tracks(flight.tracks, flight.camera, flight.reference, velocity_method=method)
    tr = flight.truth
    i = np.searchsorted(tr.t_ns, est.t_ns)
    R, p, v, w = matrix_from_quat_wxyz(tr.q_w_b[i]), tr.p_w_b[i], tr.v_b[i], tr.omega_b[i]
    vm, wm = est.v_b, est.omega_b
    t = (est.t_ns - est.t_ns[0]) * 1e-9
    kw = {"pose_cov": est.pose_cov, "velocity_cov": est.velocity_cov} if covs else {}
    res = smooth_trajectory(t, est.R_w_b, est.p_w_b, vm, wm, est.pose_ok, est.velocity_ok, **kw)
    ok, vok = est.pose_ok, est.velocity_ok
    att = lambda X: log_so3(np.swapaxes(R, 1, 2) @ X)  # noqa: E731
    return {
        "pos": _rmse(res.p_w_b - p) / _rmse((est.p_w_b - p)[ok]),
        "att": _rmse(att(res.R_w_b)) / _rmse(att(est.R_w_b)[ok]),
        "vel": _rmse(res.v_b - v) / _rmse((vm - v)[vok]),
        "omega": _rmse(res.omega_b - w) / _rmse((wm - w)[vok]),
    }


def run_ratios(seeds: int) -> None:
    print(
        "| flight | velocities | noise px | position | attitude | body velocity | angular velocity |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in ("descent", "manoeuvres"):
        for method, covs, vname in (
            ("pose-aided", True, "pose-aided, covariances"),
            ("planar", False, "planar, noise from the data"),
        ):
            for px in (0.5, 1.0, 2.0, 4.0):
                rows = []
                for seed in range(seeds):
                    rng = np.random.default_rng(1000 * seed + int(px * 10))
                    if name == "descent":
                        f = synthetic_flight(600, noise_px=px, flow_noise_pxps=px, rng=rng)
                    else:
                        f = manoeuvring_flight(noise_px=px, flow_noise_pxps=px, rng=rng)
                    rows.append(ratios(f, method, covs))
                m = {k: np.mean([r[k] for r in rows]) for k in rows[0]}
                print(f"| {name} | {vname} | {px:g} | {m['pos']:.2f} | {m['att']:.2f} | "
                      f"{m['vel']:.2f} | {m['omega']:.2f} |", flush=True)  # fmt: skip


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the estimation's workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run_speed(frames: int, numpy_engine: bool = True) -> None:
    f = synthetic_flight(frames, noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(0))
    t0, c0 = time.perf_counter(), _cpu()
    est = estimate_tracks(f.tracks, f.camera, f.reference)
    t1, c1 = time.perf_counter(), _cpu()
    t = (est.t_ns - est.t_ns[0]) * 1e-9
    args = (t, est.R_w_b, est.p_w_b, est.v_b, est.omega_b, est.pose_ok, est.velocity_ok)
    kw = {"pose_cov": est.pose_cov, "velocity_cov": est.velocity_cov}
    print(f"frames {frames}: per-frame estimation {t1 - t0:.2f} s (CPU {c1 - c0:.2f} s)")
    runs = [("smoother, first in the process (numba's import and load)", SmoothConfig()),
            ("smoother, again", SmoothConfig())]  # fmt: skip
    if numpy_engine:
        runs.append(("smoother, engine numpy (the reference)", SmoothConfig(engine="numpy")))
    for name, cfg in runs:
        t2, c2 = time.perf_counter(), _cpu()
        res = smooth_trajectory(*args, config=cfg, **kw)
        t3, c3 = time.perf_counter(), _cpu()
        print(f"  {name}: {t3 - t2:.2f} s (CPU {c3 - c2:.2f} s), ratio to the estimation "
              f"{(t3 - t2) / (t1 - t0):.2f} (CPU {(c3 - c2) / (c1 - c0):.2f}); accel_std "
              f"{res.accel_std_mps2:.3g} m/s^2, gyro_std {res.gyro_std_radps2:.3g} rad/s^2, "
              f"{res.counts}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["ratios", "speed"])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--no-numpy", action="store_true", help="speed: skip the numpy engine's run")
    a = ap.parse_args()
    if a.what == "ratios":
        run_ratios(a.seeds)
    else:
        run_speed(a.frames, not a.no_numpy)


if __name__ == "__main__":
    main()
