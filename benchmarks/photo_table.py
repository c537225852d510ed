"""Tables of the real photo sets: detection rate, reprojection RMS, pose agreement with OpenCV.

Run: ``python benchmarks/photo_table.py [--write docs/photos.md]``

For each photo set of ``tests/data/photos`` (source and licence in its README), vislog finds the
target itself (``track_frames`` with a ``chessboard:`` or ``charuco:`` reference, what
``vislog estimate PHOTOS --reference board.yaml`` runs) and estimates each photo's pose
(``estimate_tracks``). The independent route is OpenCV's own pipeline:

- **OpenCV ``left01``-``left14``** (a 9 x 6 chessboard, 25 mm squares taken as the scale):
  ``findChessboardCorners`` + ``cornerSubPix`` (11 x 11) in every photo and ``calibrateCamera``
  over the set; its per-photo extrinsics are compared with vislog's poses (vislog uses that
  calibration, and its own corners).
- **OpenCV ``choriginal.jpg``, ``chocclusion_original.jpg``** (the ChArUco tutorial's 5 x 7
  board, ``DICT_6X6_250``, whole and half hidden by a mouse, with the calibration OpenCV ships
  for it): ``CharucoDetector.detectBoard`` + ``matchImagePoints`` +
  ``solvePnP``.
- **OpenCV ``gboriginal.jpg``, ``gbocclusion.jpg``** (the ArUco board tutorial's 5 x 7
  GridBoard of its own dictionary ``tutorial_dict.yml``, with the calibration the tutorial
  passes; vislog reads the references beside the photos, which name the dictionary file): the
  tutorial's ``detect_board.cpp``, ``ArucoDetector`` (default parameters) ``detectMarkers`` +
  ``refineDetectedMarkers`` + ``GridBoard.matchImagePoints`` + ``solvePnP``.

The same comparisons, with their tolerances, are the tests ``tests/video/test_chessboard_photos.py``,
``tests/video/test_charuco.py`` and ``tests/video/test_gridboard_photos.py``. Position agreement is the distance between the two routes'
camera positions, rotation agreement the angle between their attitudes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import angle_between_rotations
from vislog.io.config.reference import load_reference, reference_from_mapping
from vislog.video.pipeline import track_frames

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT / "tests" / "data" / "photos"
#: OpenCV's board frame (x along a row, y down the print, origin at its top-left) -> w (x north =
#: up the print, y east, origin at the board's centre): ``docs/conventions.md``.
M_W_CV = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


class Frames:
    """A FrameSource (vislog.video.pipeline) over photos in memory, numbered."""

    def __init__(self, images: list[NDArray[np.uint8]]) -> None:
        self.images = images
        self.fps, self.name, self.width, self.height = 1.0, "photos", 640, 480
        self.truncated, self.warnings = False, []

    @property
    def frame_count(self) -> int:
        return len(self.images)

    def frames(self):  # type: ignore[no-untyped-def]
        for i, img in enumerate(self.images):
            yield i, i * 1_000_000_000, img


def _agreement(
    est_p: NDArray, est_R: NDArray, rvecs: list, tvecs: list, off: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """Per photo: position difference (m), rotation difference (deg), distance (m)."""
    dp, ang, dist = [], [], []
    for k, (rv, tv) in enumerate(zip(rvecs, tvecs, strict=True)):
        R = cv2.Rodrigues(rv)[0]
        p_w = M_W_CV @ (-R.T @ np.asarray(tv).ravel()) + off
        R_w_c = M_W_CV @ R.T
        dp.append(np.linalg.norm(est_p[k] - p_w))
        ang.append(np.degrees(angle_between_rotations(est_R[k] @ R_B_C_DOWN, R_w_c)))
        dist.append(np.linalg.norm(p_w))
    return np.array(dp), np.array(ang), np.array(dist)


def chessboard_row() -> str:
    cols, rows, square = 9, 6, 0.025
    files = sorted((PHOTOS / "opencv_chessboard").glob("left*.jpg"))
    images = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    pts = []
    for img in images:
        ok, c = cv2.findChessboardCorners(img, (cols, rows))
        if not ok:
            raise SystemExit("OpenCV's route does not find the board in every photo")
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
        pts.append(cv2.cornerSubPix(img, c, (11, 11), (-1, -1), crit))
    rms_cal, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        [obj] * len(images), pts, (640, 480), None, None
    )
    cam = CameraModel(K=K, D=dist.ravel(), model="plumb_bob", width=640, height=480)
    doc = {"distance_m": 0.5, "chessboard": {"cols": cols, "rows": rows, "square_m": square}}
    res = track_frames(Frames(images), cam, reference_from_mapping(doc))
    est = estimate_tracks(res.tracks, cam, res.reference)
    ok = est.pose_ok
    rms = est.columns()["reproj_rms_px"][ok]
    off = np.array([(rows - 1) * square / 2, -(cols - 1) * square / 2, 0.0])
    dp, ang, d = _agreement(est.p_w_b, est.R_w_b, list(rvecs), list(tvecs), off)
    dp, ang = dp[ok], ang[ok]
    return (
        f"| OpenCV `left01`–`left14` (chessboard 9 × 6 inner corners, 640 × 480, "
        f"{d.min():.2f}–{d.max():.2f} m away) | {len(images)} | {int(ok.sum())} / {len(images)} "
        f"| {np.median(rms):.2f} / {rms.max():.2f} px (OpenCV's calibration over the set: "
        f"{rms_cal:.2f} px) | {np.median(dp) * 1e3:.2f} / {dp.max() * 1e3:.2f} mm "
        f"| {np.median(ang):.3f} / {ang.max():.3f}° |"
    )


def charuco_row(photo: str = "choriginal") -> str:
    spec = {"squares_x": 5, "squares_y": 7, "square_m": 0.04, "marker_m": 0.02,
            "dictionary": "DICT_6X6_250"}  # fmt: skip
    img = cv2.imread(str(PHOTOS / "opencv_charuco" / f"{photo}.jpg"), cv2.IMREAD_GRAYSCALE)
    fs = cv2.FileStorage(
        str(PHOTOS / "opencv_charuco" / "tutorial_camera_charuco.yml"), cv2.FILE_STORAGE_READ
    )
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    fs.release()
    cam = CameraModel(K=K, D=D, model="plumb_bob", width=640, height=480)
    res = track_frames(
        Frames([img]), cam, reference_from_mapping({"distance_m": 1.0, "charuco": spec})
    )
    est = estimate_tracks(res.tracks, cam, res.reference)
    dic = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    board = cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, dic)
    cc, ci, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(img)
    obj, uv = board.matchImagePoints(cc, ci)
    _, rvec, tvec = cv2.solvePnP(obj, uv, K, D)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    rms_cv = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv.reshape(-1, 2)) ** 2, axis=1))))
    off = np.array([7 * 0.04 / 2, -5 * 0.04 / 2, 0.0])
    dp, ang, d = _agreement(est.p_w_b, est.R_w_b, [rvec], [tvec], off)
    n_corners = (5 - 1) * (7 - 1)  # the inner corners of 5 x 7 squares
    ok = int(est.pose_ok.sum())
    rms = float(est.columns()["reproj_rms_px"][0])
    return (
        f"| OpenCV `{photo}.jpg` (ChArUco 5 × 7{', half hidden' if photo != 'choriginal' else ''}"
        f", 640 × 480, {d[0]:.2f} m away) | 1 "
        f"| {ok} / 1, {res.tracks.feature_id.size} / {n_corners} corners (OpenCV's route "
        f"{len(ci)}) "
        f"| {rms:.3f} px (OpenCV's route {rms_cv:.3f} px) | {dp[0] * 1e3:.3f} mm "
        f"| {ang[0]:.4f}° |"
    )


def gridboard_row(photo: str, separation_m: float) -> str:
    folder = PHOTOS / "opencv_gridboard"
    img = cv2.imread(str(folder / f"{photo}.jpg"), cv2.IMREAD_GRAYSCALE)
    fs = cv2.FileStorage(str(folder / "tutorial_camera_params.yml"), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    fs = cv2.FileStorage(str(folder / "tutorial_dict.yml"), cv2.FILE_STORAGE_READ)
    dic = cv2.aruco.Dictionary()
    dic.readDictionary(fs.root())
    cam = CameraModel(K=K, D=D, model="plumb_bob", width=640, height=480)
    res = track_frames(Frames([img]), cam, load_reference(folder / f"{photo}.yaml"))
    est = estimate_tracks(res.tracks, cam, res.reference)
    board = cv2.aruco.GridBoard((5, 7), 0.04, separation_m, dic)
    det = cv2.aruco.ArucoDetector(dic, cv2.aruco.DetectorParameters())
    corners, ids, rejected = det.detectMarkers(img)
    corners, ids, _, _ = det.refineDetectedMarkers(img, board, corners, ids, rejected, K, D)
    obj, uv = board.matchImagePoints(corners, ids)
    _, rvec, tvec = cv2.solvePnP(obj, uv, K, D)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    rms_cv = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv.reshape(-1, 2)) ** 2, axis=1))))
    off = np.array([(7 * 0.04 + 6 * separation_m) / 2, -(5 * 0.04 + 4 * separation_m) / 2, 0.0])
    dp, ang, d = _agreement(est.p_w_b, est.R_w_b, [rvec], [tvec], off)
    n_vislog = np.unique(res.tracks.feature_id // 4).size
    ok = int(est.pose_ok.sum())
    rms = float(est.columns()["reproj_rms_px"][0])
    what = "whole" if photo == "gboriginal" else "occluded, OpenCV's drawing on it"
    return (
        f"| OpenCV `{photo}.jpg` (GridBoard 5 × 7 of `tutorial_dict.yml`, {what}, 640 × 480, "
        f"{d[0]:.2f} m away) | 1 | {ok} / 1, {n_vislog} / 35 markers (OpenCV's route "
        f"{len(ids)}) | {rms:.2f} px (OpenCV's route {rms_cv:.2f} px) | {dp[0] * 1e3:.2f} mm "
        f"| {ang[0]:.3f}° |"
    )


GRIDBOARD_NOTE = """
## OpenCV's ArUco board photographs

`gboriginal.jpg` and `gbocclusion.jpg` are the photographs of OpenCV's ArUco board tutorial: a
GridBoard of 5 × 7 markers printed from the tutorial's own dictionary file, which the references
beside them name (`gridboard: {dictionary: tutorial_dict.yml, ...}`), through
`vislog estimate PHOTO --calib tutorial_camera_params.yml --reference PHOTO.yaml`. The print's
lengths are not published: both take 40 mm markers (every length above scales with it), with
gaps of 10 mm on `gboriginal.jpg` (OpenCV 3's tutorial, `GridBoard::create(5, 7, 0.04, 0.01)`)
and 4 mm on `gbocclusion.jpg` (a later print, the tutorial's `-l=100 -s=10`), the ratios these
prints fit. The tutorial's calibration does not fit the photos well: OpenCV's own route leaves
about 2 px RMS (a homography, free of the intrinsics, fits `gboriginal.jpg`'s corners to 0.8 px),
so both routes' reprojection RMS are about 2 px and their poses still agree to well under 1 % of
the range. `gbocclusion.jpg` is the tutorial's figure, with OpenCV's detected-marker outlines and
axes drawn on it, and a pen and a mouse over the board: a pose from what is seen; vislog
drops one of the markers OpenCV's route decodes (its corners disagree with the other markers'
homography, `vislog.video.board_frontend`). On `gboriginal.jpg` every corner vislog finds lies
within one code cell (0.44 at most) of the corners OpenCV's own test of its tutorial asserts
(`test_aruco_tutorial.cpp`). The tests of these numbers and their tolerances (1 % of the range,
1°, vislog's RMS at most OpenCV's route's, one cell) are `tests/video/test_gridboard_photos.py`.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=Path, default=None, help="write the markdown here")
    args = parser.parse_args()
    head = (
        "| photo set | photos | detection rate | reprojection RMS, vislog (median / max) "
        "| pose agreement with OpenCV, position (median / max) | rotation (median / max) |\n"
        "|---|---|---|---|---|---|\n"
    )
    text = (
        "# Real photo sets\n\n"
        "Generated by `python benchmarks/photo_table.py --write docs/photos.md`; the photo sets "
        "and both routes are described in the script's docstring and in "
        "[video.md](video.md#real-photographs), the sets' sources and licences in "
        "`tests/data/photos/README.md`. One row per set (a single photo: one number, not a "
        "median and a max).\n\n"
        + head
        + chessboard_row()
        + "\n"
        + charuco_row()
        + "\n"
        + charuco_row("chocclusion_original")
        + "\n"
        + gridboard_row("gboriginal", 0.01)
        + "\n"
        + gridboard_row("gbocclusion", 0.004)
        + "\n"
        + GRIDBOARD_NOTE
    )
    print(text)
    if args.write is not None:
        tmp = args.write.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(args.write)


if __name__ == "__main__":
    main()
