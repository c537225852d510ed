"""``vislog estimate`` end to end: reading, estimating and writing a 100,000-frame log.

Run: ``python benchmarks/bench_estimate_e2e.py [--frames 100000] [--cv-frames 3000] [--repeats 2]``

The logs (25 pad features per frame, 1 px pixel noise, 2 px/s flow noise, a smooth 30 Hz
descent from :func:`vislog.testing.synthetic_flight`) are generated once, vectorised, and cached
under ``benchmarks/out/`` (git-ignored): ``tracks.csv`` + ``camera.yaml`` + ``reference.yaml``
and the same content as ``log.mcap``.

For each case (CSV or MCAP in; CSV or Parquet out; ``--no-refine`` or the refined default) the
stages the command runs are timed separately by calling the same functions
``vislog.cli.estimate.run_estimate`` calls (``vislog.io.logs.read.read_input`` +
``load_calibration`` / ``load_reference``, ``estimate_tracks``, ``write_table``), best of
``--repeats``. The real CLI
is also timed once per input via subprocess (interpreter start and imports included). In the
same run, on the same CSV, the per-frame OpenCV loop a user would write (``pandas.read_csv``,
then per frame ``cv2.findHomography(ref, cur, 0)`` + ``cv2.decomposeHomographyMat``) is timed
on the first ``--cv-frames`` frames, and the ratio to vislog's end-to-end rate is printed.
A short cProfile of the estimation stage shows where its time goes. Results are also written to
``benchmarks/out/bench_estimate_e2e.json``.

``--outputs`` runs only the CSV -> Parquet ``--no-refine`` case, once per set of outputs (the
defaults; covariances off; the planar velocity without covariances, the defaults before the
pose-aided velocity), each phase timed (wall and CPU) beside the OpenCV loop, with the read +
write limit: what each default output costs.

Targets: >= 25,000 frames/s end to end from CSV (``--no-refine``, Parquet out), >= 40,000
frames/s from MCAP, estimation no more than a third of the total.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

OUT = Path(__file__).resolve().parent / "out"
N_FEATURES = 25


def _paths(frames: int) -> dict[str, Path]:
    d = OUT / f"e2e_{frames}f_{N_FEATURES}p"
    return {
        "dir": d,
        "csv": d / "tracks.csv",
        "calib": d / "camera.yaml",
        "reference": d / "reference.yaml",
        "mcap": d / "log.mcap",
    }


def make_logs(frames: int) -> dict[str, Path]:
    """Generate (or reuse) the cached CSV and MCAP logs; returns their paths."""
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.config.reference import write_reference_yaml
    from vislog.io.logs.mcap import write_log
    from vislog.io.logs.tracks_csv import write_tracks_csv
    from vislog.testing import pad_grid, synthetic_flight

    p = _paths(frames)
    if all(p[k].exists() for k in ("csv", "calib", "reference", "mcap")):
        return p
    p["dir"].mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    fl = synthetic_flight(
        frames,
        points_w=pad_grid(5, 0.6),
        noise_px=1.0,
        flow_noise_pxps=2.0,
        rng=np.random.default_rng(2026),
    )
    if fl.tracks.n_observations != frames * N_FEATURES:
        raise SystemExit("benchmark log: some features left the image; shrink the pad")
    t1 = time.perf_counter()
    write_tracks_csv(p["csv"], fl.tracks)
    write_camera_yaml(p["calib"], fl.camera)
    write_reference_yaml(p["reference"], fl.reference)
    t2 = time.perf_counter()
    write_log(p["mcap"], tracks=fl.tracks, camera=fl.camera, reference=fl.reference)
    t3 = time.perf_counter()
    print(
        f"generated {frames} frames x {N_FEATURES} features in {t1 - t0:.2f} s; "
        f"wrote CSV in {t2 - t1:.2f} s ({p['csv'].stat().st_size / 1e6:.0f} MB), "
        f"MCAP in {t3 - t2:.2f} s ({p['mcap'].stat().st_size / 1e6:.0f} MB)"
    )
    return p


def best_of(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    best, result = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def run_case(
    p: dict[str, Path], source: str, out_fmt: str, refine: bool, repeats: int
) -> dict[str, Any]:
    """Time read / estimate / write of one ``vislog estimate`` configuration.

    CSV: the phases run one after the other, as in the command. MCAP: the command decodes the
    tracks in batches while earlier batches are estimated (``estimate_track_batches``); that
    overlapped read + estimate is timed as the total, and the phases are also timed one after
    the other (full decode, then estimation) to report their split.
    """
    from vislog.estimation.pipeline import estimate_track_batches, estimate_tracks
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.logs.mcap import read_log
    from vislog.io.logs.read import read_input
    from vislog.io.tables import write_table

    log = str(p[source])
    if source == "csv":

        def read() -> tuple[Any, Any, Any]:
            loaded = read_input(log)
            return loaded, load_calibration(p["calib"]), load_reference(p["reference"])

        t_read, (loaded, camera, ref) = best_of(read, repeats)
        t_est, est = best_of(
            lambda: estimate_tracks(loaded.tracks, camera, ref, refine=refine), repeats
        )
        t_overlap = t_read + t_est
    else:

        def read_and_estimate() -> tuple[Any, Any]:
            loaded = read_input(log, stream_tracks=True)
            assert loaded.track_batches is not None
            return loaded, estimate_track_batches(
                loaded.track_batches, loaded.camera, loaded.reference, refine=refine
            )

        t_overlap, (loaded, est) = best_of(read_and_estimate, repeats)
        t_read, whole = best_of(lambda: read_log(log), repeats)
        t_est, _ = best_of(
            lambda: estimate_tracks(whole.tracks, whole.camera, whole.reference, refine=refine),
            repeats,
        )
    target = p["dir"] / f"est_{source}_{'refine' if refine else 'linear'}.{out_fmt}"
    t_write, _ = best_of(lambda: write_table(str(target), est.columns(), out_fmt), repeats)
    n = len(est)
    total = t_overlap + t_write
    return {
        "input": source,
        "output": out_fmt,
        "refine": refine,
        "frames": n,
        "pose_ok": int(est.pose_ok.sum()),
        "read_s": t_read,
        "estimate_s": t_est,
        "write_s": t_write,
        "total_s": total,
        "frames_per_s": n / total,
        "estimate_share": t_est / (t_read + t_est + t_write),
    }


def run_cli(p: dict[str, Path], source: str) -> dict[str, Any]:
    """The real command once, in a subprocess (``--no-refine``, Parquet out)."""
    out = p["dir"] / f"cli_{source}.parquet"
    args = [
        sys.executable,
        "-m",
        "vislog",
        "estimate",
        str(p[source]),
        "--no-refine",
        "-o",
        str(out),
    ]
    if source == "csv":
        args += ["--calib", str(p["calib"]), "--reference", str(p["reference"])]
    t = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True, check=False, timeout=600)
    wall = time.perf_counter() - t
    if res.returncode != 0:
        raise SystemExit(f"vislog estimate failed ({res.returncode}): {res.stderr.strip()}")
    return {"input": source, "wall_s": wall, "summary": res.stderr.strip().splitlines()[-1]}


def opencv_loop(p: dict[str, Path], cv_frames: int) -> dict[str, Any]:
    """The per-frame loop a user would write with pandas + OpenCV, on the first frames."""
    import cv2
    import pandas as pd

    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference

    cam = load_calibration(p["calib"])
    ref = load_reference(p["reference"])
    K = cam.K
    ref_uv = {int(i): uv for i, uv in zip(ref.feature_ids, ref.uv_px, strict=True)}
    t0 = time.perf_counter()
    df = pd.read_csv(p["csv"])
    t_read = time.perf_counter() - t0
    sub = df[df["frame"] < cv_frames]
    t1, c1 = time.perf_counter(), time.process_time()
    n_solutions = 0
    for _, g in sub.groupby("frame", sort=True):
        cur = g[["u_px", "v_px"]].to_numpy(dtype=np.float64)
        src = np.array([ref_uv[int(i)] for i in g["feature_id"].to_numpy()])
        H, _ = cv2.findHomography(src, cur, 0)
        if H is None:
            continue
        n, _, _, _ = cv2.decomposeHomographyMat(H, K)
        n_solutions += n
    t_loop, c_loop = time.perf_counter() - t1, time.process_time() - c1
    n_frames = int(sub["frame"].nunique())
    per_frame = t_loop / n_frames
    n_all = int(df["frame"].nunique())
    return {
        "frames_timed": n_frames,
        "read_csv_s": t_read,
        "loop_s": t_loop,
        "loop_frames_per_s": n_frames / t_loop,
        "loop_frames_per_cpu_s": n_frames / c_loop,
        "extrapolated_total_s": t_read + per_frame * n_all,
        "extrapolated_frames_per_s": n_all / (t_read + per_frame * n_all),
        "solutions": n_solutions,
    }


def profile_estimate(p: dict[str, Path], refine: bool, top: int = 12) -> str:
    from vislog.estimation.pipeline import estimate_tracks
    from vislog.io.logs.mcap import read_log

    loaded = read_log(str(p["mcap"]))
    prof = cProfile.Profile()
    prof.enable()
    estimate_tracks(loaded.tracks, loaded.camera, loaded.reference, refine=refine)  # type: ignore[arg-type]
    prof.disable()
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(top)
    lines = [x for x in s.getvalue().splitlines() if x.strip()]
    start = next(i for i, x in enumerate(lines) if x.lstrip().startswith("ncalls"))
    return "\n".join(lines[start : start + top + 1])


def profile_read(p: dict[str, Path], source: str, top: int = 8) -> str:
    from vislog.io.logs.mcap import read_log
    from vislog.io.logs.read import read_input

    prof = cProfile.Profile()
    prof.enable()
    if source == "mcap":
        read_log(str(p[source]))  # the full decode (the command decodes it batch by batch)
    else:
        read_input(str(p[source]))
    prof.disable()
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(top)
    lines = [x for x in s.getvalue().splitlines() if x.strip()]
    start = next(i for i, x in enumerate(lines) if x.lstrip().startswith("ncalls"))
    return "\n".join(lines[start : start + top + 1])


#: ``--outputs``: what each of the command's default outputs costs (CSV in, ``--no-refine``).
OUTPUT_SETS = (
    ("defaults (pose-aided velocity, covariances)", {}),
    ("pose-aided velocity, --no-covariances", {"covariances": False}),
    ("planar velocity, no covariances (the defaults before pose-aided)",
     {"velocity_method": "planar", "covariances": False}),
)  # fmt: skip


def outputs_split(p: dict[str, Path], repeats: int, cv_frames: int) -> None:
    """Per phase, CSV -> Parquet ``--no-refine``: read once, then estimate and write with each
    of :data:`OUTPUT_SETS` (best of ``repeats``, wall and CPU, the default worker threads),
    the read + write limit, and the OpenCV per-frame loop of the same run as the peer (its
    frames/s in the loop, pandas' read excluded: the ratio the 15x target is stated in)."""
    from vislog.estimation.pipeline import estimate_tracks
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.logs.read import read_input
    from vislog.io.tables import write_table

    def timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
        wall, cpu, out = np.inf, np.inf, None
        for _ in range(repeats):
            t, c = time.perf_counter(), time.process_time()
            out = fn()
            wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
        return wall, cpu, out

    t_read, c_read, loaded = timed(lambda: read_input(str(p["csv"])))
    camera, ref = load_calibration(p["calib"]), load_reference(p["reference"])
    print(f"read: {t_read:.2f} s wall, {c_read:.2f} s CPU")
    cv = opencv_loop(p, cv_frames)
    peer = cv["loop_frames_per_s"]
    print(
        f"OpenCV per-frame loop (the peer, findHomography + decomposeHomographyMat on "
        f"{cv['frames_timed']} frames): {peer:,.0f} frames/s in the loop, "
        f"{cv['extrapolated_frames_per_s']:,.0f} frames/s with pandas.read_csv of the whole log; "
        f"{cv['loop_frames_per_cpu_s']:,.0f} frames per CPU second in the loop"
    )
    for label, kw in OUTPUT_SETS:
        t_est, c_est, est = timed(
            lambda kw=kw: estimate_tracks(loaded.tracks, camera, ref, refine=False, **kw)
        )
        cols = est.columns()
        target = str(p["dir"] / "est_outputs.parquet")
        t_w, c_w, _ = timed(lambda cols=cols, target=target: write_table(target, cols, "parquet"))
        n = len(est)
        total, cpu = t_read + t_est + t_w, c_read + c_est + c_w
        print(
            f"{label}:\n    estimate {t_est:.2f} s wall / {c_est:.2f} s CPU, write {t_w:.2f} s "
            f"wall / {c_w:.2f} s CPU; total {total:.2f} s -> {n / total:,.0f} frames/s = "
            f"{n / total / peer:.1f}x the OpenCV loop; read + write alone "
            f"{n / (t_read + t_w):,.0f} frames/s ({(t_read + t_w) / total:.0%} of the total)\n"
            f"    by CPU: {cpu:.2f} s -> {n / cpu:,.0f} frames per CPU second = "
            f"{n / cpu / cv['loop_frames_per_cpu_s']:.1f}x the loop's; read + write alone "
            f"{n / (c_read + c_w):,.0f} ({(c_read + c_w) / cpu:.0%} of the CPU)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--cv-frames", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument(
        "--outputs", action="store_true", help="only the per-output split (outputs_split)"
    )
    args = ap.parse_args()

    p = make_logs(args.frames)
    if args.outputs:
        outputs_split(p, args.repeats, args.cv_frames)
        return
    print(
        f"machine: {os.cpu_count()} CPUs; numpy {np.__version__}; python {sys.version.split()[0]}"
    )
    cases = [
        ("csv", "parquet", False),
        ("mcap", "parquet", False),
        ("csv", "csv", False),
        ("mcap", "csv", False),
        ("csv", "parquet", True),
        ("mcap", "parquet", True),
    ]
    results = [run_case(p, s, o, r, args.repeats) for s, o, r in cases]
    print()
    print(
        "MCAP rows: total = read and estimate overlapped (batches decoded while earlier ones are "
        "estimated) + write; their read / est columns time the two phases run separately"
    )
    print(f"{'input':>5} {'output':>8} {'refine':>6} | {'read s':>7} {'est s':>7} {'write s':>7} "
          f"{'total s':>7} | {'frames/s':>9} {'est share':>9}")  # fmt: skip
    for r in results:
        print(
            f"{r['input']:>5} {r['output']:>8} {r['refine']!s:>6} | {r['read_s']:7.3f} "
            f"{r['estimate_s']:7.3f} {r['write_s']:7.3f} {r['total_s']:7.3f} | "
            f"{r['frames_per_s']:9,.0f} {r['estimate_share']:9.0%}"
        )
    clis = [run_cli(p, "csv"), run_cli(p, "mcap")]
    print()
    for c in clis:
        print(
            f"CLI subprocess, {c['input']} in, parquet out, --no-refine: {c['wall_s']:.2f} s wall "
            f"({args.frames / c['wall_s']:,.0f} frames/s incl. start-up)\n    {c['summary']}"
        )
    cv = opencv_loop(p, args.cv_frames)
    csv_rate = results[0]["frames_per_s"]
    print()
    print(
        f"OpenCV per-frame loop (pandas.read_csv {cv['read_csv_s']:.2f} s, then findHomography + "
        f"decomposeHomographyMat on {cv['frames_timed']} frames): "
        f"{cv['loop_frames_per_s']:,.0f} frames/s in the loop, "
        f"{cv['extrapolated_frames_per_s']:,.0f} frames/s end to end extrapolated to "
        f"{args.frames} frames (no velocities, no disambiguation, no output)"
    )
    print(
        f"vislog CSV -> Parquet (--no-refine) vs the OpenCV loop: "
        f"{csv_rate / cv['extrapolated_frames_per_s']:.1f}x faster end to end"
    )
    targets = [
        ("CSV in, --no-refine, Parquet out >= 25,000 frames/s", csv_rate >= 25_000),
        ("MCAP in, --no-refine, Parquet out >= 40,000 frames/s",
         results[1]["frames_per_s"] >= 40_000),
        ("estimation <= 1/3 of the total (CSV, --no-refine)", results[0]["estimate_share"] <= 1 / 3),
        ("estimation <= 1/3 of the total (MCAP, --no-refine)",
         results[1]["estimate_share"] <= 1 / 3),
    ]  # fmt: skip
    print()
    for name, ok in targets:
        print(f"  [{'met' if ok else 'MISSED'}] {name}")
    prof_text = {}
    if not args.no_profile:
        prof_text["estimate_linear"] = profile_estimate(p, refine=False)
        prof_text["read_csv"] = profile_read(p, "csv")
        prof_text["read_mcap"] = profile_read(p, "mcap")
        for k, v in prof_text.items():
            print(f"\nprofile ({k}, by own time):\n{v}")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_estimate_e2e.json").write_text(
        json.dumps(
            {"cases": results, "cli": clis, "opencv": cv, "targets": dict(targets)}, indent=2
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
