"""Whole-process rate of ``vislog estimate`` on 640x480 JPEGs over an ArUco board.

Run: ``python benchmarks/bench_photos.py [--frames 600] [--repeat 3] [--quality 90]``

Renders the pad ``vislog pad`` prints by default (``nested`` layout, 1.2 m, ``--dictionary``)
along the descent of ``bench_board.py`` (8 m to 0.4 m, 0.7 px blur, 2 grey levels of noise),
encodes each frame as JPEG (``--quality``), and writes them twice:

- a **recording**: a rosbag2 directory (MCAP storage, written by ``rosbags``) with
  ``sensor_msgs/msg/CompressedImage`` JPEG and one ``CameraInfo`` (``bench_recording.py``'s
  writer);
- a **folder of images**: EuRoC/ASL ``cam0/data/<t_ns>.jpg`` with its ``data.csv``.

Then times, best of ``--repeat``, the **whole process**: ``python -m vislog estimate INPUT
--reference board.yaml [--calib camera.yaml] -o est.csv`` in a fresh interpreter (start-up,
imports, reading, decoding, the board front end, the estimators, the CSV), frames / wall-clock
seconds; and, in the same run, the per-frame OpenCV loop a user would write over the same JPEG
files (``cv2.imread`` gray, ``ArucoDetector.detectMarkers``, ``solvePnP(SOLVEPNP_IPPE)``), in
process, with OpenCV's own threads and on one core (``cv2.setNumThreads(1)``). Each vislog case
runs with the frame pipeline's default threads (a reader thread reads and decodes ahead of the
tracker) and with ``VISLOG_FRAME_THREADS=1`` (serial). Prints frames/s of each, the ratios to
the loops and the machine's load average.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import yaml
from bench_board import SIZE_M, _frame
from bench_recording import PERIOD_NS, T0_NS, _write_bag

from vislog.geometry.board import DICTIONARIES, pad_layout
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.viz.pad_page import pad_page, render_png


def make_inputs(root: Path, n: int, dictionary: str, quality: int) -> dict:
    f = 320 / np.tan(np.radians(30))
    cam = CameraModel(K=[[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]], width=640, height=480)
    lay = pad_layout("nested", SIZE_M, dictionary)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 200), np.uint8), 0)
    text = board_reference_yaml(lay.board)
    (root / "board.yaml").write_text(text)
    write_camera_yaml(root / "camera.yaml", cam)
    s = np.linspace(0.0, 1.0, n)
    h = 8.0 * (0.05**s)
    P = np.column_stack([0.25 * np.sin(3 * s) * h / 8, -0.2 * np.cos(2 * s) * h / 8, -h])
    R = matrix_from_euler_zyx(0.03 * np.sin(5 * s), -0.02 * np.cos(4 * s), 0.4 * s) @ R_B_C_DOWN
    rng = np.random.default_rng(0)
    data = root / "cam0" / "data"
    data.mkdir(parents=True)
    jpegs, rows = [], []
    for k, (p, r) in enumerate(zip(P, R, strict=True)):
        ok, buf = cv2.imencode(
            ".jpg", _frame(tex, cam, p, r, rng), [cv2.IMWRITE_JPEG_QUALITY, quality]
        )
        assert ok
        jpegs.append(buf.tobytes())
        t = T0_NS + k * PERIOD_NS
        (data / f"{t}.jpg").write_bytes(jpegs[-1])
        rows.append(f"{t},{t}.jpg\n")
    (root / "cam0" / "data.csv").write_text("#timestamp [ns],filename\n" + "".join(rows))
    _write_bag(root / "bag", jpegs, cam, "none")
    ref = reference_from_mapping(yaml.safe_load(text))
    return {
        "cam": cam,
        "ref": ref,
        "board": lay.board,
        "dict": dictionary,
        "files": sorted(data.iterdir()),
    }


def whole_process(args: list[str], threads: str | None = None) -> float:
    """Wall time of ``python -m vislog estimate ARGS`` with ``VISLOG_FRAME_THREADS=threads``
    (None: unset, the default)."""
    env = {k: v for k, v in os.environ.items() if k != "VISLOG_FRAME_THREADS"}
    if threads is not None:
        env["VISLOG_FRAME_THREADS"] = threads
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "vislog", "estimate", *args, "--no-progress"], check=True,
                   stderr=subprocess.DEVNULL, env=env)  # fmt: skip
    return time.perf_counter() - t0


def opencv_loop(sc: dict, cv_threads: int | None = None) -> float:
    """The per-frame loop; ``cv_threads``: ``cv2.setNumThreads`` for it (None: OpenCV's own)."""
    before = cv2.getNumThreads()
    if cv_threads is not None:
        cv2.setNumThreads(cv_threads)
    try:
        return _opencv_loop(sc)
    finally:
        cv2.setNumThreads(before)


def _opencv_loop(sc: dict) -> float:
    cam, ref = sc["cam"], sc["ref"]
    corners = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m.tolist(), strict=True))
    markers = set(sc["board"].marker_ids.tolist())
    t0 = time.perf_counter()
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARIES[sc["dict"]][0]))
    for path in sc["files"]:
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, ids, _ = det.detectMarkers(img)
        obj, uv = [], []
        for c, i in zip(found, [] if ids is None else ids.ravel(), strict=True):
            if int(i) in markers:
                obj += [[*corners[4 * int(i) + k], 0.0] for k in range(4)]
                uv += np.asarray(c).reshape(4, 2).tolist()
        if len(obj) >= 4:
            cv2.solvePnP(np.array(obj), np.array(uv), cam.K, None, flags=cv2.SOLVEPNP_IPPE)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600, help="frames")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    parser.add_argument("--quality", type=int, default=90, help="JPEG quality")
    parser.add_argument("--dictionary", default="DICT_4X4_50", help="board dictionary")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sc = make_inputs(root, args.frames, args.dictionary, args.quality)
        out = str(root / "est.csv")
        cases = {
            "recording (rosbag2, JPEG)": [str(root / "bag"), "--reference", str(root / "board.yaml"), "-o", out],
            "folder of JPEGs (EuRoC cam0/)": [
                str(root / "cam0"), "--calib", str(root / "camera.yaml"),
                "--reference", str(root / "board.yaml"), "-o", out,
            ],
        }  # fmt: skip
        load0 = os.getloadavg()[0]
        loop1, loop = "OpenCV loop, one core (in process)", "OpenCV loop (in process)"
        best: dict[str, float] = {}

        def keep(name: str, sec: float) -> None:
            best[name] = min(best.get(name, float("inf")), sec)

        for _ in range(args.repeat):
            for name, argv in cases.items():
                keep(name, whole_process(argv))
                keep(f"{name}, VISLOG_FRAME_THREADS=1", whole_process(argv, "1"))
            keep(loop1, opencv_loop(sc, 1))
            keep(loop, opencv_loop(sc))
        load1 = os.getloadavg()[0]
    print(
        f"{args.frames} frames 640x480 JPEG q{args.quality}, {args.dictionary}; load {load0:.1f} -> {load1:.1f}"
    )
    for name, sec in best.items():
        ratio = "" if "loop" in name else f"  {best[loop1] / sec:.2f}x the one-core loop"
        print(f"  {name:<52} {args.frames / sec:7.0f} frames/s  ({sec:.2f} s){ratio}")


if __name__ == "__main__":
    main()
