"""Velocity accuracy: pose-aided (the default) against the paper's B route (``planar``).

Run: ``python benchmarks/bench_velocity.py [--noise 0.5 1 2 4] [--seeds 3] [--duration 30]``
or ``python benchmarks/bench_velocity.py --speed 20000`` (throughput only, below).

For every noise level and seed, ``vislog simulate --seed S --noise-px σ --csv-dir DIR`` flies a
closed-loop landing (the simulator's defaults: 36 pad features, f = 400 px, 30 Hz, image-velocity
noise ``σ`` px/s). Both velocity methods then estimate the same log (its ``tracks.csv``,
``camera.yaml``, ``reference.yaml``), twice: with the simulator's image velocities ("sim flow")
and with velocities differentiated from the tracks by ``vislog.estimation.flow`` (the
``du_pxps``/``dv_pxps`` columns dropped: "track flow", what a log without velocities gets).
Errors are taken against ``truth.csv`` at the frame times, over the frames where both methods
have a usable velocity. Printed: a Markdown table of the RMS of ``|v_b - v_true|`` (m/s) and
``|ω_b - ω_true|`` (rad/s) over all seeds, and the ratio planar / pose-aided
(``docs/evaluation.md`` has the committed numbers).

``--speed F``: frames/s of ``estimate_tracks`` (one worker, CPU time of the process, best of 5)
per velocity method on a synthetic flight of ``F`` frames (25 pad points, 1 px and 1 px/s
noise; :func:`vislog.testing.synthetic_flight`), covariances included (``docs/performance.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vislog.estimation.pipeline import estimate_tracks
from vislog.io.config.calibration import load_calibration
from vislog.io.config.reference import load_reference
from vislog.io.logs.tracks_csv import read_tracks_csv
from vislog.io.tables import read_table

FloatArray = NDArray[np.float64]
METHODS = ("planar", "pose-aided")


def _xyz(t: dict[str, NDArray[np.generic]], keys: tuple[str, str, str]) -> FloatArray:
    return np.stack([np.asarray(t[k], dtype=np.float64) for k in keys], axis=1)


def _errors(run: Path, flow: str) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Per-frame ``|δv|`` and ``|δω|`` of both methods on one simulated log."""
    tracks = read_tracks_csv(str(run / "tracks.csv"))
    if flow == "track":
        tracks = dataclasses.replace(tracks, du_pxps=None, dv_pxps=None)
    cam = load_calibration(str(run / "camera.yaml"))
    ref = load_reference(str(run / "reference.yaml"))
    truth = read_table(run / "truth.csv")
    tt = np.rint(np.asarray(truth["t_s"], dtype=np.float64) * 1e9).astype(np.int64)
    vk, wk = ("vx_mps", "vy_mps", "vz_mps"), ("wx_radps", "wy_radps", "wz_radps")
    ests = {m: estimate_tracks(tracks, cam, ref, velocity_method=m) for m in METHODS}
    ok = ests["planar"].velocity_ok & ests["pose-aided"].velocity_ok
    out = {}
    for m, est in ests.items():
        i = np.searchsorted(tt, est.t_ns)
        assert np.array_equal(tt[i], est.t_ns)
        dv = np.linalg.norm(est.v_b - _xyz(truth, vk)[i], axis=1)
        dw = np.linalg.norm(est.omega_b - _xyz(truth, wk)[i], axis=1)
        out[m] = (dv[ok], dw[ok])
    return out


def speed(frames: int) -> None:
    """Print frames/s of each velocity method (module docstring)."""
    from vislog.testing import synthetic_flight

    fl = synthetic_flight(frames, noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(0))
    for m in ("planar", "pose-aided", "eight-point"):
        best = np.inf
        for _ in range(5):
            t0 = time.process_time()
            estimate_tracks(fl.tracks, fl.camera, fl.reference, velocity_method=m, workers=1)
            best = min(best, time.process_time() - t0)
        print(f"{m:12s} {frames / best:9.0f} frames/s")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.5, 1.0, 2.0, 4.0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--speed", type=int, default=0, metavar="FRAMES")
    args = ap.parse_args(argv)
    if args.speed:
        speed(args.speed)
        return
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for sigma in args.noise:
            acc: dict[tuple[str, str], list[tuple[FloatArray, FloatArray]]] = {}
            frames = 0
            for seed in range(args.seeds):
                run = Path(tmp) / f"s{sigma}_{seed}"
                cmd = [
                    sys.executable, "-m", "vislog", "simulate", "-o", str(run) + ".mcap",
                    "--seed", str(seed), "--noise-px", str(sigma), "--csv-dir", str(run),
                    "--duration", str(args.duration),
                ]  # fmt: skip
                subprocess.run(cmd, check=True, capture_output=True)
                for flow in ("sim", "track"):
                    for m, e in _errors(run, flow).items():
                        acc.setdefault((flow, m), []).append(e)
                frames += len(acc[("sim", "planar")][-1][0])
            for flow in ("sim", "track"):
                rms = {}
                for m in METHODS:
                    dv = np.concatenate([e[0] for e in acc[(flow, m)]])
                    dw = np.concatenate([e[1] for e in acc[(flow, m)]])
                    rms[m] = (float(np.sqrt(np.mean(dv**2))), float(np.sqrt(np.mean(dw**2))))
                rows.append((sigma, flow, frames, rms))
    print("| noise (px, px/s) | flow | frames | v RMSE planar | v RMSE pose-aided | ratio "
          "| ω RMSE planar | ω RMSE pose-aided | ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for sigma, flow, frames, rms in rows:
        (vp, wp), (va, wa) = rms["planar"], rms["pose-aided"]
        print(
            f"| {sigma:g} | {flow} | {frames} | {vp:.4f} m/s | {va:.4f} m/s | {vp / va:.2f} "
            f"| {wp:.4f} rad/s | {wa:.4f} rad/s | {wp / wa:.2f} |"
        )


if __name__ == "__main__":
    main()
