"""Time ``vislog estimate VIDEO --reference board.yaml`` (``python benchmarks/bench_board.py``).

Prints the pad ``vislog pad`` makes by default (the ``nested`` layout, 1.2 m,
``--dictionary``), renders a 640x480 MJPG video of it along a descent (8 m -> 0.4 m,
geometric in height, drifting and yawing a little; 0.7 px blur and sensor noise, as the board
front end's tests render it: ``tests/video/_board_scenes.py``), then times, best of
``--repeat``:

- **end to end**: :func:`vislog.cli.estimate.run_estimate` on the video with ``--calib
  camera.yaml --reference board.yaml -o est.csv`` (decode, ArucoDetector + refinement + KLT,
  estimators, CSV), i.e. the command;
- **OpenCV peer**: what a user would write, per frame ``cv2.VideoCapture.read`` + grayscale,
  ``cv2.aruco.ArucoDetector.detectMarkers`` (default parameters), the board's corners into
  ``cv2.solvePnP(SOLVEPNP_IPPE)``;

and prints frames/s of each, their ratio, and both position errors against the rendering truth
(rms, m).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from vislog.cli.estimate import run_estimate
from vislog.geometry.board import DICTIONARIES, pad_layout
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.viz.pad_page import pad_page, render_png

SIZE_M = 1.2


def _frame(
    tex: NDArray[np.uint8], cam: CameraModel, p_w_c: NDArray, R_w_c: NDArray,
    rng: np.random.Generator,
) -> NDArray[np.uint8]:  # fmt: skip
    """The pad (texture ``tex``, laid by the pinned convention) seen from ``(p_w_c, R_w_c)``."""
    n = int(np.clip(2 * SIZE_M * cam.fx / -p_w_c[2], 64, tex.shape[0]))
    t = cv2.resize(tex, (n, n), interpolation=cv2.INTER_AREA)
    k = n / SIZE_M
    T = np.array([[0, -1 / k, SIZE_M / 2 - 0.5 / k], [1 / k, 0, 0.5 / k - SIZE_M / 2], [0, 0, 1]])
    R_c_w = R_w_c.T
    H = cam.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], -R_c_w @ p_w_c]) @ T
    img = cv2.warpPerspective(t, H, (cam.width, cam.height), borderValue=190).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.standard_normal(img.shape).astype(np.float32) * 2
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def render(directory: Path, n: int, dictionary: str) -> tuple[Path, Path, Path, NDArray, dict]:
    """Video, camera.yaml, board.yaml, true camera positions (n, 3) and the board's corners."""
    f = 320 / np.tan(np.radians(30))
    cam = CameraModel(K=[[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]], width=640, height=480)
    lay = pad_layout("nested", SIZE_M, dictionary)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 200), np.uint8), 0)
    text = board_reference_yaml(lay.board)
    board, calib = directory / "board.yaml", directory / "camera.yaml"
    board.write_text(text)
    write_camera_yaml(calib, cam)
    s = np.linspace(0.0, 1.0, n)
    h = 8.0 * (0.05**s)
    P = np.column_stack([0.25 * np.sin(3 * s) * h / 8, -0.2 * np.cos(2 * s) * h / 8, -h])
    R = matrix_from_euler_zyx(0.03 * np.sin(5 * s), -0.02 * np.cos(4 * s), 0.4 * s) @ R_B_C_DOWN
    video = directory / "board.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480), False)
    rng = np.random.default_rng(0)
    for p, r in zip(P, R, strict=True):
        w.write(_frame(tex, cam, p, r, rng))
    w.release()
    ref = reference_from_mapping(yaml.safe_load(text))
    corners = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m.tolist(), strict=True))
    return video, calib, board, P, {"cam": cam, "corners": corners, "dict": dictionary}


def opencv_peer(video: Path, scene: dict) -> NDArray:
    """Per frame: decode, detectMarkers, solvePnP IPPE; camera positions (F, 3), NaN if none."""
    cam, corners = scene["cam"], scene["corners"]
    markers = {i // 4 for i in corners}
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARIES[scene["dict"]][0]))
    cap = cv2.VideoCapture(str(video))
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        found, ids, _ = det.detectMarkers(gray)
        obj, uv = [], []
        for c, i in zip(found, [] if ids is None else ids.ravel(), strict=True):
            if int(i) in markers:
                obj += [[*corners[4 * int(i) + k], 0.0] for k in range(4)]
                uv += c.reshape(4, 2).tolist()
        p = np.full(3, np.nan)
        if len(obj) >= 4:
            ok, rvec, tvec = cv2.solvePnP(
                np.array(obj), np.array(uv), cam.K, None, flags=cv2.SOLVEPNP_IPPE
            )
            if ok:
                p = -cv2.Rodrigues(rvec)[0].T @ tvec.ravel()
        out.append(p)
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600, help="video length (frames)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    parser.add_argument("--dictionary", default="DICT_APRILTAG_36h11", help="board dictionary")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        video, calib, board, P, scene = render(Path(tmp), args.frames, args.dictionary)
        out = Path(tmp) / "est.csv"
        load0 = os.getloadavg()[0]
        best_cli = best_peer = float("inf")
        peer = np.empty((0, 3))
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            code = run_estimate(
                str(video), calib=str(calib), reference=str(board), out=str(out), quiet=True,
                progress=False,
            )  # fmt: skip
            t1 = time.perf_counter()
            assert code == 0
            peer = opencv_peer(video, scene)
            t2 = time.perf_counter()
            best_cli, best_peer = min(best_cli, t1 - t0), min(best_peer, t2 - t1)
        load1 = os.getloadavg()[0]
        rows = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
        n = len(rows)
        p_est = np.column_stack([rows["x_m"], rows["y_m"], rows["z_m"]]).astype(float)
        ok = rows["pose_status"] == "ok"
        err = np.linalg.norm(p_est - P, axis=1)
        err_peer = np.linalg.norm(peer - P, axis=1)
        print(f"video: {n} frames 640x480 MJPG, {args.dictionary}, pose ok {int(ok.sum())}, "
              f"peer pose {int(np.isfinite(err_peer).sum())}; load average {load0:.1f} -> {load1:.1f}")  # fmt: skip
        print(f"vislog estimate (end to end): {n / best_cli:8.0f} frames/s")
        print(f"OpenCV peer (detect + IPPE):  {n / best_peer:8.0f} frames/s")
        print(f"ratio vislog / peer: {best_peer / best_cli:.2f}")
        print(f"position error rms: vislog {np.sqrt(np.nanmean(err[ok] ** 2)):.4f} m, "
              f"peer {np.sqrt(np.nanmean(err_peer**2)):.4f} m")  # fmt: skip


if __name__ == "__main__":
    main()
