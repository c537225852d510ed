"""The AprilTag 3 path beside the ArUco path (``python benchmarks/bench_apriltag.py``).

One pad layout (``vislog pad --layout grid``, 1.2 m: 4 x 4 markers whose prints cover the
same squares) printed twice, with OpenCV's ``DICT_APRILTAG_36h11`` (the ArUco path:
``cv2.aruco.ArucoDetector``) and with an AprilTag 3 family (default tagStandard41h12: the
AprilTag C library through pupil-apriltags), rendered along the same descent (8 m -> 0.4 m,
geometric in height, drifting and yawing; 640x480, 0.7 px blur and sensor noise, as
``tests/video/_board_scenes.py``). Timed in the same run, best of ``--repeat``, frames held in
memory (no decoding):

- **front end + estimate**: :func:`vislog.video.pipeline.track_frames` (detection every frame,
  KLT, verification) then :func:`vislog.estimation.pipeline.estimate_tracks`;
- **detector alone**: ``ArucoDetector.detectMarkers`` (vislog's parameters) against the
  AprilTag detector (:func:`vislog.io.tags.apriltag_detector`).

Prints frames/s of each, the ratios AprilTag / ArUco, the load average before and after, and
both paths' position error against the rendering truth (rms, m).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "video"))
from _board_scenes import Frames, camera_60deg, descent, render

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.board import DICTIONARIES, pad_layout
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.io.tags import apriltag_detector
from vislog.video.pipeline import track_frames
from vislog.viz.pad_page import pad_page, render_png

SIZE_M = 1.2


def scene(family: str, n: int) -> dict:
    lay = pad_layout("grid", SIZE_M, family)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 200), np.uint8), 0)
    ref = reference_from_mapping(yaml.safe_load(board_reference_yaml(lay.board)))
    cam = camera_60deg()
    P, R = descent(n)
    rng = np.random.default_rng(0)
    images = [render(tex, SIZE_M, cam, p, r, rng) for p, r in zip(P, R, strict=True)]
    return {"family": family, "ref": ref, "cam": cam, "P": P, "images": images}


def run(s: dict) -> tuple[float, float]:
    """Seconds for track_frames + estimate_tracks; position error rms (m)."""
    t0 = time.perf_counter()
    res = track_frames(Frames(s["images"]), s["cam"], s["ref"])
    est = estimate_tracks(res.tracks, s["cam"], res.reference)
    dt = time.perf_counter() - t0
    ok = est.pose_ok
    return dt, float(np.sqrt(np.mean(np.sum((est.p_w_b[ok] - s["P"][ok]) ** 2, axis=1))))


def detector_seconds(s: dict) -> float:
    if s["family"] in DICTIONARIES:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.minMarkerPerimeterRate = 0.02
        det = cv2.aruco.ArucoDetector(
            cv2.aruco.getPredefinedDictionary(DICTIONARIES[s["family"]][0]), params
        )
        t0 = time.perf_counter()
        for img in s["images"]:
            det.detectMarkers(img)
        return time.perf_counter() - t0
    at = apriltag_detector(s["family"])
    t0 = time.perf_counter()
    for img in s["images"]:
        at.detect(img)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames per path")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    parser.add_argument("--family", default="tagStandard41h12", help="AprilTag 3 family")
    args = parser.parse_args()
    scenes = [scene("DICT_APRILTAG_36h11", args.frames), scene(args.family, args.frames)]
    load0 = os.getloadavg()[0]
    best = {s["family"]: [float("inf"), float("inf"), 0.0] for s in scenes}
    for _ in range(args.repeat):
        for s in scenes:  # interleaved, so that a change of load hits both
            dt, rms = run(s)
            b = best[s["family"]]
            b[0], b[2] = min(b[0], dt), rms
            b[1] = min(b[1], detector_seconds(s))
    load1 = os.getloadavg()[0]
    n = args.frames
    print(
        f"{n} frames 640x480 per path, best of {args.repeat}; load average {load0:.1f} -> {load1:.1f}"
    )
    for fam, (t, td, rms) in best.items():
        print(f"{fam:>20}: front end + estimate {n / t:7.0f} frames/s, detector alone "
              f"{n / td:7.0f} frames/s, position error rms {rms:.4f} m")  # fmt: skip
    (ta, tda, _), (tb, tdb, _) = best.values()
    print(f"ratio AprilTag 3 / ArUco: front end + estimate {ta / tb:.2f}, detector {tda / tdb:.2f}")


if __name__ == "__main__":
    main()
