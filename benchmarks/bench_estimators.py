"""Estimator throughput: vislog's batched estimators against per-frame OpenCV loops.

Run: ``python benchmarks/bench_estimators.py [--frames 100000] [--points 25] [--noise-px 1]``

Prints frames/s for the discrete estimator (linear, and with refinement; the last row with each
point's residual weighted by ``1 / sigma_px²``, as for tracks that carry ``sigma_px``), the differential
estimator, the linear pipeline (discrete + differential + disambiguation), and, measured in the
same run on the same data, the per-frame OpenCV loop a user would write
(``findHomography(0)`` + ``decomposeHomographyMat`` + ``filterHomographyDecompByVisibleRefpoints``)
and per-frame ``solvePnP(SOLVEPNP_IPPE)``, with the ratios. The OpenCV loops run on a subset
(``--cv-frames``) and are reported per frame.

The pipelines and the OpenCV loops are also run on ``--workers`` threads (default: all cores),
chunks of frames (or of the OpenCV loop) spread over a thread pool the way
``vislog estimate`` does it; numpy and OpenCV release the GIL in their kernels.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from vislog.estimation.differential import estimate_velocity_planar
from vislog.estimation.discrete import estimate_pose_linear, reference_points_3d, refine_pose
from vislog.estimation.pipeline import default_workers
from vislog.geometry.so3 import exp_so3

F_PX = 400.0
K = np.array([[F_PX, 0.0, 320.0], [0.0, F_PX, 240.0], [0.0, 0.0, 1.0]])


def make_data(F: int, N: int, noise_px: float, rng: np.random.Generator):
    """Random camera poses over a pad seen from a reference at d0 = 2 m (normalized coords)."""
    d0 = 2.0
    n_c0 = np.array([0.0, 0.0, 1.0])
    g = np.linspace(-0.9, 0.9, int(np.ceil(np.sqrt(N))))
    gx, gy = np.meshgrid(g, g)
    pad = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])[:N]  # metres, pad frame
    R = exp_so3(rng.normal(0.0, 0.15, (F, 3)))  # R_c0_c
    p = np.column_stack([rng.uniform(-0.5, 0.5, (F, 2)), rng.uniform(-2.0, 0.5, F)])  # p_c0_c
    X0 = pad + np.array([0.0, 0.0, d0])  # pad points in c0
    x0 = X0[:, :2] / X0[:, 2:3]
    X = np.einsum("fji,fnj->fni", R, X0[None] - p[:, None])  # current camera
    x = X[..., :2] / X[..., 2:3]
    omega = rng.normal(0.0, 0.3, (F, 3))
    v = rng.normal(0.0, 0.5, (F, 3))
    Xd = -(np.cross(omega[:, None], X) + v[:, None])
    xd = (Xd[..., :2] - x * Xd[..., 2:3]) / X[..., 2:3]
    s = noise_px / F_PX
    x_n = x + rng.normal(0.0, s, x.shape)
    xd_n = xd + rng.normal(0.0, s * 30.0, xd.shape)  # flow noise in px/s at 30 Hz
    return np.broadcast_to(x0, x.shape).copy(), x_n, xd_n, n_c0, d0


def best_of(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--points", type=int, default=25)
    ap.add_argument("--noise-px", type=float, default=1.0)
    ap.add_argument("--cv-frames", type=int, default=10_000)
    ap.add_argument("--chunk", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=default_workers())
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    F, N = args.frames, args.points
    x0, x, xd, n_c0, d0 = make_data(F, N, args.noise_px, rng)
    chunks = [slice(s, min(s + args.chunk, F)) for s in range(0, F, args.chunk)]

    def linear():
        return [estimate_pose_linear(x[c], x0[c], n_c0=n_c0, d0=d0) for c in chunks]

    lin_res = linear()

    def refined():
        for c in chunks:
            e = estimate_pose_linear(x[c], x0[c], n_c0=n_c0, d0=d0)
            refine_pose(e, x[c], x0[c], n_c0=n_c0, d0=d0, focal_px=(F_PX, F_PX))

    sigma = rng.uniform(0.5, 2.0, x.shape[:2])  # per-point sigma_px (weights 1/sigma²)

    def refined_weighted():
        for c in chunks:
            e = estimate_pose_linear(x[c], x0[c], n_c0=n_c0, d0=d0)
            refine_pose(e, x[c], x0[c], n_c0=n_c0, d0=d0, focal_px=(F_PX, F_PX), sigma_px=sigma[c])

    def differential():
        for c, e in zip(chunks, lin_res, strict=True):
            estimate_velocity_planar(x[c], xd[c], n_prior=np.einsum("fji,j->fi", e.R, n_c0))

    def linear_chunk(c):
        e = estimate_pose_linear(x[c], x0[c], n_c0=n_c0, d0=d0)
        estimate_velocity_planar(x[c], xd[c], n_prior=np.einsum("fji,j->fi", e.R, n_c0))

    def refined_chunk(c):
        e = estimate_pose_linear(x[c], x0[c], n_c0=n_c0, d0=d0)
        e = refine_pose(e, x[c], x0[c], n_c0=n_c0, d0=d0, focal_px=(F_PX, F_PX))
        estimate_velocity_planar(x[c], xd[c], n_prior=e.n)

    pool = ThreadPoolExecutor(max_workers=max(1, args.workers))

    def pipeline_linear():
        for c in chunks:
            linear_chunk(c)

    def pipeline_refined():
        for c in chunks:
            refined_chunk(c)

    def pipeline_linear_mt():
        list(pool.map(linear_chunk, chunks))

    def pipeline_refined_mt():
        list(pool.map(refined_chunk, chunks))

    Fc = min(args.cv_frames, F)
    uv = (x[:Fc] * F_PX + K[:2, 2]).astype(np.float64)
    uv0 = (x0[:Fc] * F_PX + K[:2, 2]).astype(np.float64)
    X0 = reference_points_3d(x0[0], n_c0, d0)

    def cv_homography_frames(frames):
        for i in frames:
            H, _ = cv2.findHomography(uv[i], uv0[i], 0)
            _, Rs, _, ns = cv2.decomposeHomographyMat(H, K)
            cv2.filterHomographyDecompByVisibleRefpoints(
                Rs,
                ns,
                x[i].reshape(-1, 1, 2).astype(np.float32),
                x0[i].reshape(-1, 1, 2).astype(np.float32),
            )

    def cv_ippe_frames(frames):
        for i in frames:
            cv2.solvePnP(X0, np.ascontiguousarray(uv[i]), K, None, flags=cv2.SOLVEPNP_IPPE)

    cv_parts = np.array_split(np.arange(Fc), max(1, args.workers) * 4)

    def cv_homography_loop():
        cv_homography_frames(range(Fc))

    def cv_ippe_loop():
        cv_ippe_frames(range(Fc))

    def cv_homography_mt():
        list(pool.map(cv_homography_frames, cv_parts))

    def cv_ippe_mt():
        list(pool.map(cv_ippe_frames, cv_parts))

    rows = []
    for name, fn, frames in (
        ("discrete linear", linear, F),
        ("discrete + refinement", refined, F),
        ("differential (+ disambiguation)", differential, F),
        ("pipeline: linear discrete + differential", pipeline_linear, F),
        ("pipeline: refined discrete + differential", pipeline_refined, F),
        ("OpenCV loop: findHomography(0)+decompose+filter", cv_homography_loop, Fc),
        ("OpenCV loop: solvePnP(IPPE)", cv_ippe_loop, Fc),
        (
            f"pipeline: linear discrete + differential, {args.workers} threads",
            pipeline_linear_mt,
            F,
        ),
        (
            f"pipeline: refined discrete + differential, {args.workers} threads",
            pipeline_refined_mt,
            F,
        ),
        (
            f"OpenCV loop: findHomography(0)+decompose+filter, {args.workers} threads",
            cv_homography_mt,
            Fc,
        ),
        (f"OpenCV loop: solvePnP(IPPE), {args.workers} threads", cv_ippe_mt, Fc),
        ("discrete + refinement weighted by per-point sigma_px", refined_weighted, F),
    ):
        t = best_of(fn, args.repeats)
        rows.append((name, frames / t))
    pool.shutdown()
    cv_h = rows[5][1]
    cv_ippe = rows[6][1]
    print(
        f"vislog estimator benchmark: {F} frames x {N} points, {args.noise_px} px noise, best of {args.repeats}"
    )
    print("ratios: against the single-threaded per-frame OpenCV loops")
    print(f"{'what':66s} {'frames/s':>12s} {'x OpenCV H loop':>16s} {'x IPPE loop':>12s}")
    for name, fps in rows:
        print(f"{name:66s} {fps:12,.0f} {fps / cv_h:16.1f} {fps / cv_ippe:12.2f}")


if __name__ == "__main__":
    main()
