"""A chessboard target (``chessboard:`` in reference.yaml) on rendered frames, and its bad input.

Truth: the rendering poses; the board's corners by the pinned convention
(:class:`vislog.geometry.board.Chessboard`), rendered from an image drawn independently here
(squares filled pixel by pixel from the board's outer corner). Peer: OpenCV's own route per
frame, ``findChessboardCorners`` + ``cornerSubPix`` + ``solvePnP`` (``SOLVEPNP_IPPE``), with the
pose of the two corner orders closest to the truth (the peer is given the answer to the
180-degree ambiguity, vislog must find it itself).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import Frames, camera_60deg
from _cli import CliRunner

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import reference_from_mapping
from vislog.video.pipeline import track_frames

SQUARE_M = 0.04


def texture(cols: int, rows: int, px: int = 40) -> tuple[np.ndarray, float]:
    """A board of (cols + 1) x (rows + 1) squares, top-left square black, with a one-square
    white margin; the image and its side in m (square)."""
    n = max(cols, rows) + 3  # squares across the (square) texture
    img = np.full((n * px, n * px), 255, np.uint8)
    # offsets in px (a half square when the parities differ): the board's centre is the
    # texture's centre, the pad-frame origin
    oy, ox = (n - (rows + 1)) * px // 2, (n - (cols + 1)) * px // 2
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                y, x = oy + r * px, ox + c * px
                img[y : y + px, x : x + px] = 0
    return img, n * SQUARE_M


def render(tex: np.ndarray, size_m: float, cam, p_w_c, R_w_c, rng) -> np.ndarray:  # type: ignore[no-untyped-def]
    k = tex.shape[0] / size_m
    T = np.array([[0, -1 / k, size_m / 2 - 0.5 / k], [1 / k, 0, 0.5 / k - size_m / 2], [0, 0, 1]])
    R_c_w = R_w_c.T
    H = cam.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], -R_c_w @ p_w_c]) @ T
    img = cv2.warpPerspective(tex, H, (cam.width, cam.height), flags=cv2.INTER_AREA,
                              borderValue=200).astype(np.float32)  # fmt: skip
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.standard_normal(img.shape).astype(np.float32) * 2
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def flight(cols: int, rows: int, yaw_turn: float) -> dict:
    tex, size = texture(cols, rows)
    cam = camera_60deg()
    n = 30
    s = np.linspace(0.0, 1.0, n)
    h = 1.2 - 0.6 * s
    P = np.column_stack([0.03 * np.sin(3 * s), -0.02 * np.cos(2 * s), -h])
    R = (
        matrix_from_euler_zyx(0.05 * np.sin(5 * s), -0.04 * np.cos(4 * s), yaw_turn * s)
        @ R_B_C_DOWN
    )
    rng = np.random.default_rng(5)
    images = [render(tex, size, cam, p, r, rng) for p, r in zip(P, R, strict=True)]
    doc = {"distance_m": 1.0, "chessboard": {"cols": cols, "rows": rows, "square_m": SQUARE_M}}
    return {"cam": cam, "P": P, "R": R, "images": images, "ref": reference_from_mapping(doc)}


def _peer(d: dict) -> np.ndarray:
    ref, cam = d["ref"], d["cam"]
    obj = np.column_stack([ref.pad_xy_m, np.zeros(len(ref.pad_xy_m))])
    size = (ref.chessboard.cols, ref.chessboard.rows)
    out = np.full((len(d["images"]), 3), np.nan)
    for f, img in enumerate(d["images"]):
        ok, c = cv2.findChessboardCorners(img, size)
        if not ok:
            continue
        c = cv2.cornerSubPix(img, c, (5, 5), (-1, -1), (3, 30, 0.01)).reshape(-1, 2)
        best = np.inf
        for order in (c, c[::-1]):
            _, rv, tv = cv2.solvePnP(obj, order, cam.K, None, flags=cv2.SOLVEPNP_IPPE)
            p = -cv2.Rodrigues(rv)[0].T @ tv.ravel()
            if np.linalg.norm(p - d["P"][f]) < best:
                best, out[f] = np.linalg.norm(p - d["P"][f]), p
    return out


@pytest.mark.parametrize(("cols", "rows", "turn"), [(9, 7, 2.6), (8, 5, 0.8)])
def test_chessboard_pose_through_a_turn_past_90_degrees(cols: int, rows: int, turn: float) -> None:
    """9 x 7 is 180-degree symmetric (the order may start at either end); a yaw of 2.6 rad
    over the flight takes it past 90 degrees from the reference view: the rule (continuity
    with the previous frame) keeps the true ids throughout."""
    d = flight(cols, rows, turn)
    res = track_frames(Frames(d["images"]), d["cam"], d["ref"])
    assert (res.status == "ok").all()
    est = estimate_tracks(res.tracks, d["cam"], res.reference)
    assert est.pose_ok.all()
    err = np.linalg.norm(est.p_w_b - d["P"], axis=1)
    # a wrong corner order is a half turn about the board normal: metres off, never mm
    yaw_err = np.angle(np.exp(1j * (est.euler_zyx[:, 2] - np.linspace(0, turn, len(err)))))
    assert np.abs(yaw_err).max() < 0.05, np.abs(yaw_err).max()
    peer = np.linalg.norm(_peer(d) - d["P"], axis=1)
    assert np.isfinite(peer).all()
    assert np.sqrt(np.mean(err**2)) <= np.sqrt(np.mean(peer**2)), (err, peer)
    # corners against the truth
    tr = res.tracks
    X = np.column_stack([d["ref"].pad_xy_m[tr.feature_id], np.zeros(tr.feature_id.size)])
    Xc = np.einsum("nij,ni->nj", d["R"][tr.frame], X - d["P"][tr.frame])
    uv = d["cam"].pixel_from_normalized(Xc[:, :2] / Xc[:, 2:3])
    e = np.linalg.norm(uv - np.column_stack([tr.u_px, tr.v_px]), axis=1)
    assert np.median(e) < 0.3 and e.max() < 1.0, (np.median(e), e.max())


@pytest.mark.parametrize("yaw", [0.0, 1.5, 2.6, -2.0, 3.1])
def test_an_asymmetric_board_is_named_by_its_colours_at_any_yaw(yaw: float) -> None:
    """8 x 5 inner corners (cols + rows odd): OpenCV's order starts at the top-left inner corner
    whatever the view's rotation, so one photo at any yaw gives the true yaw."""
    d = flight(8, 5, 0.0)
    R = matrix_from_euler_zyx(0.03, -0.02, yaw) @ R_B_C_DOWN
    p = np.array([0.02, -0.01, -0.9])
    tex, size = texture(8, 5)
    img = render(tex, size, d["cam"], p, R, np.random.default_rng(7))
    res = track_frames(Frames([img]), d["cam"], d["ref"])
    est = estimate_tracks(res.tracks, d["cam"], res.reference)
    assert est.pose_ok.all()
    assert abs(np.angle(np.exp(1j * (est.euler_zyx[0, 2] - yaw)))) < 0.02
    assert np.linalg.norm(est.p_w_b[0] - p) < 0.01


@pytest.mark.parametrize("yaw", [1.2, 2.6, -2.2])
def test_a_symmetric_board_seen_once_gives_the_pose_the_rule_names(yaw: float) -> None:
    """9 x 7 (cols + rows even) in one photo: of its two poses, the documented rule takes the
    one whose board north is within 90 degrees of the reference view's (docs/conventions.md,
    "Chessboards"). Within 90 degrees that is the truth; past 90 it is the truth turned by a
    half turn about the board's centre normal: yaw - pi, and (x, y) -> (-x, -y)."""
    d = flight(9, 7, 0.0)
    R = matrix_from_euler_zyx(0.03, -0.02, yaw) @ R_B_C_DOWN
    p = np.array([0.03, -0.02, -0.9])
    tex, size = texture(9, 7)
    img = render(tex, size, d["cam"], p, R, np.random.default_rng(7))
    res = track_frames(Frames([img]), d["cam"], d["ref"])
    est = estimate_tracks(res.tracks, d["cam"], res.reference)
    assert est.pose_ok.all()
    turned = abs(yaw) > np.pi / 2
    want_yaw = yaw - np.pi if turned else yaw
    want_p = p * [-1.0, -1.0, 1.0] if turned else p
    assert abs(np.angle(np.exp(1j * (est.euler_zyx[0, 2] - want_yaw)))) < 0.02
    assert np.linalg.norm(est.p_w_b[0] - want_p) < 0.01


def board_video_with_a_blank_frame(tmp_path: Path, n: int, blank: int) -> Path:
    """``tmp_path/v.avi``: the first ``n`` frames of the 9 x 7 chessboard flight, frame ``blank``
    replaced by the floor alone, beside its ``cam.yaml`` and ``board.yaml``."""
    from vislog.io.config.calibration import write_camera_yaml

    d = flight(9, 7, 0.0)
    images = d["images"][:n]
    images[blank] = np.full_like(images[blank], 200)  # the floor only
    video = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480), False)
    for img in images:
        w.write(img)
    w.release()
    write_camera_yaml(tmp_path / "cam.yaml", d["cam"])
    (tmp_path / "board.yaml").write_text(
        f"distance_m: 1.0\nchessboard: {{cols: 9, rows: 7, square_m: {SQUARE_M}}}\n"
    )
    return video


def test_a_frame_without_the_board_is_a_row_with_nan(tmp_path: Path) -> None:
    """A photo without the target: its row, status too_few_points, NaN numbers; exit 0."""
    from vislog.io.tables import read_table

    video = board_video_with_a_blank_frame(tmp_path, 6, 3)
    out = tmp_path / "est.csv"
    res = CliRunner().invoke(
        app,
        ["estimate", str(video), "--calib", str(tmp_path / "cam.yaml"),
         "--reference", str(tmp_path / "board.yaml"), "-o", str(out)],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    t = read_table(out)
    assert len(t["frame"]) == 6
    status = np.asarray(t["pose_status"]).astype(str)
    assert status[3] == "too_few_points" and (np.delete(status, 3) == "ok").all()
    assert np.isnan(np.asarray(t["x_m"], float)[3])


@pytest.mark.parametrize(
    ("board", "field"),
    [
        ("{cols: 9, square_m: 0.04}", "chessboard.rows"),
        ("{cols: 9, rows: 1, square_m: 0.04}", "chessboard.rows"),
        ("{cols: 9, rows: 6, square_m: -1}", "chessboard.square_m"),
        ("{cols: 9.5, rows: 6, square_m: 0.04}", "chessboard.cols"),
        ("{cols: 9, rows: 6, square_m: 0.04, squares: 3}", "'squares'"),
    ],
)
def test_a_bad_chessboard_is_one_line_naming_the_field(
    tmp_path: Path, board: str, field: str
) -> None:
    (tmp_path / "board.yaml").write_text(f"distance_m: 1.0\nchessboard: {board}\n")
    from vislog.io.config.calibration import write_camera_yaml

    write_camera_yaml(tmp_path / "cam.yaml", camera_60deg())
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0.0,0,0,1.0,1.0\n")
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "t.csv"), "--reference", str(tmp_path / "board.yaml"),
              "--calib", str(tmp_path / "cam.yaml")],
    )  # fmt: skip
    err = res.stderr.strip().splitlines()
    assert res.exit_code == 1, res.stderr
    assert len(err) == 1 and err[0].startswith("vislog: error:") and field in err[0], err
    assert "Traceback" not in res.stderr
