"""The report page (``DIR/index.html``): its size and write time beside today's PNG figures.

Run::

    python benchmarks/bench_report_page.py [--frames 1000,10000,100000] [--repeat 3]

For each frame count, a synthetic estimate table (a descent, 30 Hz, seeded noise of known 1σ in
the ``*_std_*`` columns, 1 % failed frames, one spike) and its truth are compared
(``compare_to_truth``), then in the same process and on the same report: the PNG figures of
``vislog report -o DIR`` (:func:`vislog.viz.plots.write_report_plots`, the peer) and the page
(:func:`vislog.viz.html_report.write_flight_page`, what ``-o DIR`` adds), alternately,
``--repeat`` times each; the best CPU time of each (steadier than wall time on a shared
machine; both are one thread) and their ratio, the best wall times, and the page's size.
Then the page of ``vislog report --source``: the same page with the thumbnails of the 8 worst
and 8 failed frames (:data:`vislog.cli.report_thumbs.N_WORST`, ``N_FAILED``), made from
640x480 frames (a seeded blurred-noise texture with 36 features drawn: denser than a pad, so
larger JPEGs) by :func:`vislog.video.thumbnails.thumbnail_jpeg`; its size and its best CPU
time, encoding included (reading the frames from the video is not: it is a decoding pass,
docs/video.md). Prints a Markdown table (docs/performance.md, "The report page").
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from vislog.cli.report_thumbs import N_FAILED, N_WORST
from vislog.evaluation.metrics import compare_to_truth
from vislog.evaluation.series import PoseSeries
from vislog.geometry.so3 import matrix_from_euler_zyx, quat_wxyz_from_matrix
from vislog.video.thumbnails import thumbnail_jpeg
from vislog.viz.html_report import write_flight_page
from vislog.viz.html_thumbs import FrameThumb
from vislog.viz.plots import write_report_plots


def _case(n: int, seed: int = 0) -> tuple[PoseSeries, PoseSeries, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    T = t[-1] + 1 / 30
    p = np.column_stack([2 * np.exp(-3 * t / T), np.exp(-3 * t / T), -(20.0 - 19.5 * t / T)])
    q = quat_wxyz_from_matrix(
        matrix_from_euler_zyx(0.02 * np.sin(t), 0.01 * np.cos(t), 0.4 + 0 * t)
    )
    v = np.column_stack([0.3 * np.cos(t), 0.1 * np.sin(t), 19.5 / T + 0 * t])
    w = np.column_stack([0.02 * np.cos(t), 0 * t, 0.1 * np.sin(t)])
    truth = PoseSeries(t_s=t, p_w_b=p, q_w_b=q, v_b=v, omega_b=w)
    fail = rng.random(n) < 0.01
    pe = p + rng.normal(scale=0.05, size=(n, 3))
    pe[n // 3, 0] += 3.0
    qe, ve, we = q.copy(), v + rng.normal(scale=0.1, size=(n, 3)), w.copy()
    for a in (pe, qe, ve, we):
        a[fail] = np.nan
    status = np.where(fail, "too_few_points", "ok")
    est = PoseSeries(t_s=t, p_w_b=pe, q_w_b=qe, v_b=ve, omega_b=we, pose_status=status,
                     velocity_status=status, frame=np.arange(n))  # fmt: skip
    std = {c: np.where(fail, np.nan, 0.05) for c in ("x_std_m", "y_std_m", "z_std_m")}
    std |= {c: np.where(fail, np.nan, 0.1) for c in ("vx_std_mps", "vy_std_mps", "vz_std_mps")}
    return truth, est, std


def _frames(k: int, seed: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """``k`` 640x480 gray frames (blurred seeded noise) and 36 feature pixels each."""
    import cv2

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        img = cv2.GaussianBlur(rng.integers(0, 256, (480, 640), dtype=np.uint8), (0, 0), 2.0)
        out.append((img, rng.uniform([20, 20], [620, 460], size=(36, 2))))
    return out


def _thumbs(frames: list[tuple[np.ndarray, np.ndarray]], est: PoseSeries) -> list[FrameThumb]:
    out = []
    for k, (img, uv) in enumerate(frames):
        th = thumbnail_jpeg(img, uv, np.arange(36), frame=k)
        out.append(FrameThumb(frame=k, t_s=float(est.t_s[k]), why="largest error",
                              pose_status="ok", velocity_status="ok", err_3d_m=0.1,
                              n_features=36, n_drawn=th.n_drawn, jpeg=th.jpeg, width=th.width,
                              height=th.height))  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", default="1000,10000,100000")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(
        "| frames | page size (MB) | page CPU (s) | PNG figures CPU (s) | PNG / page | page wall (s) | PNGs wall (s) "
        f"| with {N_WORST + N_FAILED} thumbnails (MB) | with thumbnails CPU (s) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    frames = _frames(N_WORST + N_FAILED)
    rows: list[str] = []
    for n in (int(x) for x in args.frames.split(",")):
        truth, est, std = _case(n)
        rep = compare_to_truth(est, truth)
        t_page, t_png, w_page, w_png, t_thumb, size, size_t = [], [], [], [], [], 0, 0
        with tempfile.TemporaryDirectory() as d:
            for _ in range(args.repeat):
                c0, t0 = time.process_time(), time.perf_counter()
                write_report_plots(Path(d), rep, est, truth)
                t_png.append(time.process_time() - c0)
                w_png.append(time.perf_counter() - t0)
                c0, t0 = time.process_time(), time.perf_counter()
                size = write_flight_page(Path(d) / "index.html", rep.summary, truth, est,
                                         label="est", t_offset_s=0.0, errors=rep.errors, std=std)  # fmt: skip
                t_page.append(time.process_time() - c0)
                w_page.append(time.perf_counter() - t0)
                c0 = time.process_time()
                note = "benchmark thumbnails"
                size_t = write_flight_page(Path(d) / "thumbs.html", rep.summary, truth, est,
                                           label="est", t_offset_s=0.0, errors=rep.errors,
                                           std=std, thumbs=(_thumbs(frames, est), note))  # fmt: skip
                t_thumb.append(time.process_time() - c0)
        page, png = min(t_page), min(t_png)
        rows.append(f"| {n:,} | {size / 1e6:.2f} | {page:.2f} | {png:.2f} | {png / page:.1f}× "
                    f"| {min(w_page):.2f} | {min(w_png):.2f} | {size_t / 1e6:.2f} "
                    f"| {min(t_thumb):.2f} |")  # fmt: skip
        print(rows[-1], flush=True)


if __name__ == "__main__":
    main()
