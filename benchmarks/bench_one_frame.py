"""The one-frame path's cost per call (``python benchmarks/bench_one_frame.py``).

At 4, 25 and 100 pad points (1 px, 2 px/s noise, random poses 1-6 m above the pad, f = 400 px),
CPU microseconds per frame (``time.process_time``, min of ``--repeat`` interleaved rounds over
``--frames`` frames) of, measured in the same run:

- ``estimate_frame``: the one-frame path, with the closed loop's options (the paper's planar
  velocity, no covariances) and with ``vislog estimate``'s defaults (pose-aided velocity,
  covariances);
- ``estimate_tracks`` on a one-frame log: what the closed loop called before;
- the batched path's per-frame cost: ``estimate_tracks`` over all ``--frames`` frames at once,
  one thread, divided by the frames;
- OpenCV on one frame: ``cv2.findHomography(method=0)`` + ``cv2.decomposeHomographyMat`` (the
  pose only: no disambiguation, no velocity).

``--points 25`` limits the point counts; the ratios are what to compare across machines.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from vislog.data import Reference, TrackLog
from vislog.estimation import estimate_frame
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import exp_so3

CAMERA = CameraModel.pinhole(400.0, 640, 480)


def _scene(n_points: int, frames: int, rng: np.random.Generator) -> tuple[Reference, list]:  # type: ignore[type-arg]
    side = int(np.ceil(np.sqrt(n_points)))
    g = np.linspace(-0.6, 0.6, side)
    pad = np.array([(a, b, 0.0) for a in g for b in g])[:n_points]
    pad[:, :2] += rng.normal(0, 0.02, (n_points, 2))  # not on a grid: 4 points in general position
    R_b_c = Reference(distance_m=2.0).R_b_c
    uv0 = CAMERA.project((pad - np.array([0, 0, -2.0])) @ R_b_c)
    ref = Reference(distance_m=2.0, feature_ids=np.arange(n_points), uv_px=uv0)
    out = []
    while len(out) < frames:
        p_w_c = np.array([*rng.uniform(-0.3, 0.3, 2), -rng.uniform(1.5, 4.0)])
        R_w_c = exp_so3(rng.normal(0, 0.1, 3)) @ R_b_c
        v_w, omega_c = rng.normal(0, 0.5, 3), rng.normal(0, 0.2, 3)
        X = (pad - p_w_c) @ R_w_c
        Xdot = -(np.cross(omega_c, X) + R_w_c.T @ v_w)
        x = X[:, :2] / X[:, 2:]
        xdot = (Xdot[:, :2] - x * Xdot[:, 2:]) / X[:, 2:]
        uv = CAMERA.pixel_from_normalized(x) + rng.normal(0, 1.0, x.shape)
        if not CAMERA.in_image(uv).all():
            continue
        out.append((uv, xdot * 400.0 + rng.normal(0, 2.0, x.shape), np.arange(n_points)))
    return ref, out


def _log(frames: list) -> TrackLog:  # type: ignore[type-arg]
    n = len(frames[0][2])
    uv = np.concatenate([f[0] for f in frames])
    duv = np.concatenate([f[1] for f in frames])
    fr = np.repeat(np.arange(len(frames)), n)
    return TrackLog(
        t_ns=fr * 33_000_000, frame=fr, feature_id=np.tile(np.arange(n), len(frames)),
        u_px=uv[:, 0], v_px=uv[:, 1], du_pxps=duv[:, 0], dv_pxps=duv[:, 1],
    )  # fmt: skip


def _cpu_us(fn: Callable[[], object], calls: int) -> float:
    c0 = time.process_time()
    fn()
    return (time.process_time() - c0) / calls * 1e6


def _measure(n: int, n_frames: int, repeat: int, rng: np.random.Generator) -> dict[str, float]:
    """Min CPU µs per frame of each case at ``n`` points (the module docstring)."""
    import cv2

    loop = {"velocity_method": "planar", "covariances": False}
    ref, frames = _scene(n, n_frames, rng)
    log = _log(frames)
    K, uv0 = CAMERA.K, ref.uv_px
    singles = [_log([f]) for f in frames]

    def one(kw: dict[str, object]) -> Callable[[], object]:
        return lambda: [
            estimate_frame(uv, ids, CAMERA, ref, duv_pxps=duv, **kw)  # type: ignore[arg-type]
            for uv, duv, ids in frames
        ]

    def per_frame_tracks() -> object:
        return [estimate_tracks(s, CAMERA, ref, workers=1, **loop) for s in singles]  # type: ignore[arg-type]

    def batched() -> object:
        return estimate_tracks(log, CAMERA, ref, workers=1)

    def opencv() -> object:
        out = []
        for uv, _, _ in frames:
            H, _ = cv2.findHomography(uv0, uv, 0)
            out.append(cv2.decomposeHomographyMat(H, K))
        return out

    cases = {
        "one_loop": one(loop), "one_default": one({}), "tracks_1": per_frame_tracks,
        "batched": batched, "cv2": opencv,
    }  # fmt: skip
    best = dict.fromkeys(cases, np.inf)
    for _ in range(repeat):  # interleaved rounds: every case sees the same moments of load
        for k, fn in cases.items():
            best[k] = min(best[k], _cpu_us(fn, len(frames)))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--frames", type=int, default=300, help="frames per measurement")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved rounds (min reported)")
    ap.add_argument("--points", type=int, nargs="*", default=[4, 25, 100])
    args = ap.parse_args()
    import cv2

    cv2.setNumThreads(1)
    rng = np.random.default_rng(0)
    print(f"CPU us per frame, min of {args.repeat} rounds of {args.frames} frames")
    print("points | one-frame (loop opts) | one-frame (defaults) | estimate_tracks 1 frame "
          "(loop opts) | batched per frame (defaults) | cv2 H + decompose | ratios")  # fmt: skip
    for n in args.points:
        b = _measure(n, args.frames, args.repeat, rng)
        print(
            f"{n:6d} | {b['one_loop']:8.0f} | {b['one_default']:8.0f} | {b['tracks_1']:8.0f} | "
            f"{b['batched']:8.1f} | {b['cv2']:8.1f} | estimate_tracks 1 frame / one-frame "
            f"{b['tracks_1'] / b['one_loop']:.1f}x, one-frame / batched per frame "
            f"{b['one_default'] / b['batched']:.1f}x, one-frame / cv2 {b['one_default'] / b['cv2']:.1f}x"
        )


if __name__ == "__main__":
    main()
