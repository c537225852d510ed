"""Pose error against each camera effect, vislog beside the per-frame OpenCV route.

Run: ``python benchmarks/bench_degradations.py [--frames 40] [--write docs/degradations.md]``

The pad ``vislog pad`` prints by default (``nested`` layout, 1.2 m, ``--dictionary``), rendered
by vislog's renderer (``CameraRenderer.render_frame``, OpenCV's marker bitmaps) into 640x480
frames of a pass: the camera descends from 4 m to 1.5 m while it moves east at 2 m/s (yaw 0.2 rad
over the pass), 30 frames/s at 2 m/s (faster passes are filmed faster, so that every row flies
the same path: 2.6 m across the pad, whose edge leaves the view in the last frames). Each row of the table renders the same pass with one camera effect
(``vislog.io.outputs.degradations``), on top of a baseline of 1 grey level of read noise:

- **blur L px**: motion blur of ``L`` px (the exposure ``T = L h / (f V)`` of each frame, so that
  the pad moves ``L`` px in the image during it);
- **noise sigma**: Gaussian read noise of ``sigma`` grey levels;
- **JPEG q**: JPEG at quality ``q``;
- **exposure EV**: under- or over-exposed by ``EV`` stops, gamma 2.2;
- **rolling shutter V**: a 30 us line delay (480 rows: 14.4 ms readout), the pass at ``V`` m/s;
  vislog is given the line delay in its calibration (``line_delay_s``), the OpenCV route has no
  such input.

Both routes see the same frames. **vislog**: the frames as an image sequence through the board
front end and the estimators (``track_frames`` + ``estimate_tracks``, what ``vislog estimate
FRAMES/ --fps 30`` runs). **OpenCV**: per frame ``cv2.aruco.ArucoDetector`` (default parameters),
the board's corners of every marker found into ``cv2.solvePnP(SOLVEPNP_IPPE)``. Reported: the
detection rate (frames with a pose) of each, the rate of poses within 3 % of the range (the
right ones), and the RMS camera position error (mm) and RMS attitude error (degrees) over the
frames where both have a pose, against the rendering's truth at each frame's stamp (row 0's time).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.board import DICTIONARIES, pad_layout
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import angle_between_rotations, rot_z
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.io.outputs.degradations import Degradations, constant_twist
from vislog.io.outputs.simulation import CameraRenderer, board_texture
from vislog.sim.pad import board_pad
from vislog.video.pipeline import track_frames

FPS = 30.0
LINE_DELAY_S = 30e-6
BASE = Degradations(read_noise_dn=1.0)


@dataclass
class Frames:
    """A FrameSource (vislog.video.pipeline) over frames in memory."""

    images: list[NDArray[np.uint8]]
    fps: float = FPS
    name: str = "rendered"
    width: int = 640
    height: int = 480
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)

    @property
    def frame_count(self) -> int:
        return len(self.images)

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8] | None]]:
        for i, img in enumerate(self.images):
            yield i, round(i * 1e9 / self.fps), img


def conditions() -> list[tuple[str, str, float, Degradations]]:
    """(group, label, pass speed m/s, effects) of each row; blur rows' exposure is per frame."""
    d = dataclasses.replace
    rows = [("baseline", "1 grey level read noise", 2.0, BASE)]
    rows += [("blur", f"{L:g} px", 2.0, d(BASE, exposure_s=float(L))) for L in (2, 5, 10)]
    rows += [("noise", f"sigma {s:g}", 2.0, d(BASE, read_noise_dn=float(s))) for s in (3, 8, 16)]
    rows += [("JPEG", f"q {q}", 2.0, d(BASE, jpeg_quality=q)) for q in (90, 50, 20)]
    rows += [
        ("exposure", f"{ev:+g} EV, gamma 2.2", 2.0, d(BASE, exposure_ev=ev, gamma=2.2))
        for ev in (-3.0, -1.5, 1.0)
    ]
    rows += [
        ("rolling shutter", f"{V:g} m/s", V, d(BASE, line_delay_s=LINE_DELAY_S))
        for V in (2.0, 5.0, 10.0)
    ]
    return rows


def scene(dictionary: str) -> dict:
    f = 320 / np.tan(np.radians(30))
    cam = CameraModel(K=[[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]], width=640, height=480)
    board = pad_layout("nested", 1.2, dictionary).board
    ref = reference_from_mapping(yaml.safe_load(board_reference_yaml(board)))
    renderer = CameraRenderer(
        cam, board_pad(board), texture_px=2048, texture=board_texture(board, 2048)
    )
    return {"cam": cam, "board": board, "ref": ref, "renderer": renderer, "dict": dictionary}


def render(
    sc: dict, n: int, speed: float, deg: Degradations, seed: int
) -> tuple[list, NDArray, NDArray]:
    """The pass's frames (at ``FPS * speed / 2`` frames/s), true camera positions (n, 3) and
    attitudes (n, 3, 3)."""
    t = np.arange(n) / (FPS * speed / 2.0)
    span = speed * t[-1]
    h = np.linspace(4.0, 1.5, n)
    P = np.column_stack([np.zeros(n), -span / 2 + speed * t, -h])
    yaw_rate = 0.2 / max(t[-1], 1e-9)
    R = np.stack([rot_z(yaw_rate * ti) @ R_B_C_DOWN for ti in t])
    vz = (h[-1] - h[0]) / t[-1] * -1.0  # descending: z grows
    rng = np.random.default_rng(seed)
    images = []
    for i in range(n):
        v_w = np.array([0.0, speed, vz])
        omega_c = R_B_C_DOWN.T @ np.array([0.0, 0.0, yaw_rate])
        di = deg
        if deg.exposure_s:  # exposure_s holds the blur length L px: T = L h / (f V)
            di = dataclasses.replace(deg, exposure_s=deg.exposure_s * h[i] / (sc["cam"].fx * speed))
        pose = constant_twist(P[i], R[i], v_w, omega_c)
        images.append(sc["renderer"].render_frame(pose, di, rng))
    return images, P, R


def vislog_route(
    sc: dict, images: list, line_delay_s: float, fps: float
) -> tuple[NDArray, NDArray, NDArray]:
    cam = dataclasses.replace(sc["cam"], line_delay_s=line_delay_s)
    res = track_frames(Frames(images, fps=fps), cam, sc["ref"])
    est = estimate_tracks(res.tracks, cam, res.reference)
    p = np.where(est.pose_ok[:, None], est.p_w_b, np.nan)
    R_w_c = est.R_w_b @ R_B_C_DOWN
    return est.pose_ok, p, R_w_c


def opencv_route(sc: dict, images: list) -> tuple[NDArray, NDArray, NDArray]:
    cam, ref = sc["cam"], sc["ref"]
    corners = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m.tolist(), strict=True))
    markers = set(sc["board"].marker_ids.tolist())
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARIES[sc["dict"]][0]))
    n = len(images)
    ok = np.zeros(n, bool)
    P = np.full((n, 3), np.nan)
    R = np.full((n, 3, 3), np.nan)
    for f, img in enumerate(images):
        found, ids, _ = det.detectMarkers(img)
        obj, uv = [], []
        for c, i in zip(found, [] if ids is None else ids.ravel(), strict=True):
            if int(i) in markers:
                obj += [[*corners[4 * int(i) + k], 0.0] for k in range(4)]
                uv += np.asarray(c).reshape(4, 2).tolist()
        if len(obj) >= 4:
            good, rvec, tvec = cv2.solvePnP(
                np.array(obj), np.array(uv), cam.K, None, flags=cv2.SOLVEPNP_IPPE
            )
            if good:
                R_c_w = cv2.Rodrigues(rvec)[0]
                ok[f], P[f], R[f] = True, -R_c_w.T @ tvec.ravel(), R_c_w.T
    return ok, P, R


def errors(
    ok: NDArray, P: NDArray, R: NDArray, P_true: NDArray, R_true: NDArray, both: NDArray
) -> tuple[float, float]:
    if not both.any():
        return float("nan"), float("nan")
    pos = np.linalg.norm(P[both] - P_true[both], axis=1)
    ang = np.degrees(angle_between_rotations(R[both], R_true[both]))
    return float(np.sqrt(np.mean(pos**2)) * 1e3), float(np.sqrt(np.mean(ang**2)))


#: A pose counts as right within this fraction of the camera's range to the pad (the bound
#: vislog guarantees for a single square's ``ok`` pose: docs/conventions.md, "One square alone").
GOOD_FRACTION = 0.03


def good_rate(ok: NDArray, P: NDArray, P_true: NDArray) -> float:
    """The fraction of frames with a pose within :data:`GOOD_FRACTION` of the range."""
    err = np.linalg.norm(np.where(ok[:, None], P, np.inf) - P_true, axis=1)
    return float(np.mean(err <= GOOD_FRACTION * np.linalg.norm(P_true, axis=1)))


def run(n: int, dictionary: str) -> list[dict]:
    sc = scene(dictionary)
    out = []
    for k, (group, label, speed, deg) in enumerate(conditions()):
        images, P, R = render(sc, n, speed, deg, seed=k)
        v_ok, v_P, v_R = vislog_route(sc, images, deg.line_delay_s, FPS * speed / 2.0)
        o_ok, o_P, o_R = opencv_route(sc, images)
        both = v_ok & o_ok
        vp, va = errors(v_ok, v_P, v_R, P, R, both)
        op, oa = errors(o_ok, o_P, o_R, P, R, both)
        out.append({
            "group": group, "label": label, "v_rate": v_ok.mean(), "o_rate": o_ok.mean(),
            "v_good": good_rate(v_ok, v_P, P), "o_good": good_rate(o_ok, o_P, P),
            "v_mm": vp, "o_mm": op, "v_deg": va, "o_deg": oa, "n_both": int(both.sum()),
        })  # fmt: skip
        print(
            f"{group:>16} {label:<24} vislog {v_ok.mean():5.0%} {vp:7.1f} mm {va:6.3f} deg | "
            f"OpenCV {o_ok.mean():5.0%} {op:7.1f} mm {oa:6.3f} deg",
            flush=True,
        )
    return out


def table(rows: list[dict], n: int, dictionary: str, seconds: float, load: str = "") -> str:
    lines = [
        "| effect | setting | detection rate, vislog / OpenCV | poses within 3 % of the range, "
        "vislog / OpenCV | position RMS mm, vislog / OpenCV | attitude RMS deg, vislog / OpenCV "
        "| vislog at or below |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        below = r["v_mm"] <= r["o_mm"] and r["v_deg"] <= r["o_deg"] and r["v_good"] >= r["o_good"]
        lines.append(
            f"| {r['group']} | {r['label']} | {r['v_rate']:.0%} / {r['o_rate']:.0%} "
            f"| {r['v_good']:.0%} / {r['o_good']:.0%} "
            f"| {r['v_mm']:.1f} / {r['o_mm']:.1f} | {r['v_deg']:.3f} / {r['o_deg']:.3f} "
            f"| {'yes' if below else '**no**'} |"
        )
    head = (
        "# Pose error against camera effects\n\n"
        "Generated by `python benchmarks/bench_degradations.py --write docs/degradations.md` "
        f"({n} frames a row, {dictionary}, {platform.machine()}, {seconds:.0f} s{load}); the scene, "
        "the effects and both routes are described in the benchmark's docstring and in "
        "`docs/simulation.md` section 10. Errors are RMS over the frames where both routes have a "
        "pose. The detection rate counts the frames with a pose; the next column only those whose "
        "position is within 3 % of the camera's range to the pad (the bound vislog keeps for the "
        "pose of one square alone, `docs/conventions.md`: where it cannot, the frame is "
        "`ambiguous_pose` and has no pose, while OpenCV's IPPE returns one of the two solutions "
        "anyway). *At or below* means vislog's position and attitude errors are at or below the "
        "OpenCV route's and its rate of poses within 3 % at or above.\n\n"
    )
    return head + "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40, help="frames per row")
    parser.add_argument("--dictionary", default="DICT_4X4_50", help="board dictionary")
    parser.add_argument("--write", type=Path, default=None, help="write the markdown table here")
    args = parser.parse_args()
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    rows = run(args.frames, args.dictionary)
    load = f" at a load average of {load0:.1f} -> {os.getloadavg()[0]:.1f}"
    text = table(rows, args.frames, args.dictionary, time.perf_counter() - t0, load)
    print(text)
    if args.write is not None:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
