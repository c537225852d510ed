"""Time video ingest end to end (``python benchmarks/bench_video.py``).

Renders a 640x480 mp4v video of the simulator's pad along a descending spiral (4 m -> 1.6 m,
one turn, 30 fps; blur and sensor noise as ``vislog simulate --video``), then times, best of
``--repeat``:

- decoding only (``cv2.VideoCapture.read`` into a reused buffer + grayscale);
- decoding + tracking (:func:`vislog.video.pipeline.track_video`, about 50 tracks per frame
  with the default ``--max-features 60`` detected in the reference image);
- decoding + tracking + estimation (the planar estimators on the tracks), i.e.
  ``vislog estimate VIDEO`` without writing the table.

Prints frames/s of each, the mean tracks per frame and the tracking error against the truth
projection (median / p95, px).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _track_truth import track_errors_px

from vislog.data import Reference
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import rot_z
from vislog.io.outputs.simulation import CameraRenderer, reference_png
from vislog.sim.pad import default_pad
from vislog.video.frontend import FrontEndConfig
from vislog.video.pipeline import track_video


def render(directory: Path, n: int) -> tuple[Path, Reference, CameraModel, np.ndarray, np.ndarray]:
    cam = CameraModel.pinhole(400.0, 640, 480)
    renderer = CameraRenderer(cam, default_pad())
    ref_path = directory / "reference.png"
    ref_path.write_bytes(reference_png(renderer, Reference(distance_m=2.0)))
    s = np.linspace(0.0, 1.0, n)
    h = 4.0 - 2.4 * s
    ang = 2 * np.pi * s
    p = np.column_stack([0.3 * np.cos(ang), 0.3 * np.sin(ang), -h])
    R = rot_z(np.radians(-20 + 60 * s)) @ R_B_C_DOWN
    video = directory / "bench.mp4"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"mp4v"), 30.0, (640, 480), False)
    rng = np.random.default_rng(0)
    for pi, Ri in zip(p, R, strict=True):
        img = np.asarray(cv2.GaussianBlur(renderer.render(pi, Ri).astype(np.float32), (0, 0), 0.7))
        img = img + rng.standard_normal(img.shape).astype(np.float32) * 2.0
        w.write(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    w.release()
    return video, Reference(distance_m=2.0, image_path=str(ref_path)), cam, p, R


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600, help="video length (frames)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    parser.add_argument("--max-features", type=int, default=60, help="reference features")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        video, ref, cam, p_w_c, R_w_c = render(Path(tmp), args.frames)
        cfg = FrontEndConfig(max_features=args.max_features)

        best_dec = float("inf")
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            cap = cv2.VideoCapture(str(video))
            buf = gray = None
            n = 0
            while True:
                ok, buf = cap.read(buf)
                if not ok:
                    break
                gray = cv2.cvtColor(buf, cv2.COLOR_BGR2GRAY, dst=gray)
                n += 1
            best_dec = min(best_dec, time.perf_counter() - t0)

        best_track = best_all = float("inf")
        result = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            result = track_video(video, cam, ref, config=cfg)
            t1 = time.perf_counter()
            est = estimate_tracks(result.tracks, cam, result.reference)
            t2 = time.perf_counter()
            best_track = min(best_track, t1 - t0)
            best_all = min(best_all, t2 - t0)
        assert result is not None
        ok = result.status == "ok"
        tr = result.tracks
        err = track_errors_px(tr, result.reference, cam, p_w_c, R_w_c)
        F = result.frame.size
        print(f"video: {F} frames 640x480 mp4v, {ok.sum()} tracked, "
              f"{result.n_tracks[ok].mean():.1f} tracks per frame, "
              f"{int(result.detected.sum())} detections, pose ok {int(est.pose_ok.sum())}")  # fmt: skip
        print(f"decode only:               {F / best_dec:8.0f} frames/s")
        print(f"decode + track:            {F / best_track:8.0f} frames/s")
        print(f"decode + track + estimate: {F / best_all:8.0f} frames/s")
        print(f"tracking error vs truth: median {np.median(err):.3f} px, "
              f"p95 {np.percentile(err, 95):.3f} px")  # fmt: skip


if __name__ == "__main__":
    main()
