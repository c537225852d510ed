"""The board front end at altitude: a pad with markers of three sizes, seen in a descent from 7 m.

Truth: the rendering poses. Peer: what a user would write per frame, OpenCV's default
``ArucoDetector`` then ``solvePnP`` (``SOLVEPNP_IPPE``) on every board marker it decodes. Where
the middle markers are a few pixels wide (cells of about 1.5 px at 6-7 m), they must still be
used: with the large marker alone, four coplanar corners 20 px apart, the pose is nearly
two-fold ambiguous and off by a metre.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
import yaml
from _board_scenes import Frames, camera_60deg, render

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.board import DICTIONARIES, Board, PadLayout
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.video.pipeline import track_frames
from vislog.viz.pad_page import pad_page, render_png

SIZE_M = 1.2
DICT = "DICT_APRILTAG_36h11"


def three_size_board() -> Board:
    """One large marker (0.36 m) at the centre, four middle ones (0.16 m) at the pad's
    diagonals, four small ones (0.07 m) on the centre lines."""
    centres = [[0.0, 0.0]] + [[0.4 * a, 0.4 * b] for a in (-1, 1) for b in (-1, 1)]
    centres += [[0.3, 0.0], [0.0, 0.3], [-0.3, 0.0], [0.0, -0.3]]
    sizes = [0.36] + [0.16] * 4 + [0.07] * 4
    return Board(
        dictionary=DICT, marker_ids=np.arange(9), centres_m=np.array(centres),
        sizes_m=np.array(sizes), pad_size_m=SIZE_M,
    )  # fmt: skip


@pytest.fixture(scope="module")
def descent() -> dict[str, object]:
    board = three_size_board()
    lay = PadLayout(board=board, ruler_x_m=0.0, ruler_y_m=np.zeros(2), ruler_room_m=0.0)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 200), np.uint8), 0)
    ref = reference_from_mapping(yaml.safe_load(board_reference_yaml(board)))
    cam = camera_60deg()
    n = 80
    s = np.linspace(0.0, 1.0, n)
    h = 7.0 * 0.08**s  # 7 m -> 0.56 m, geometric
    P = np.column_stack([0.2 * np.sin(3 * s) * h / 7, -0.15 * np.cos(2 * s) * h / 7, -h])
    R = matrix_from_euler_zyx(0.03 * np.sin(5 * s), -0.02 * np.cos(4 * s), 0.4 * s) @ R_B_C_DOWN
    rng = np.random.default_rng(3)
    images = [render(tex, SIZE_M, cam, p, r, rng) for p, r in zip(P, R, strict=True)]
    return {"ref": ref, "cam": cam, "P": P, "h": h, "images": images}


def _peer(d: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: camera positions (F, 3) (NaN without a pose) and markers decoded (F,)."""
    ref, cam = d["ref"], d["cam"]
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARIES[DICT][0]))
    out = np.full((len(d["images"]), 3), np.nan)
    count = np.zeros(len(d["images"]), dtype=int)
    for f, img in enumerate(d["images"]):
        corners, ids, _ = det.detectMarkers(img)
        obj, uv = [], []
        for c, i in zip(corners, [] if ids is None else ids.ravel(), strict=True):
            if 4 * int(i) in pos:
                obj += [[*pos[4 * int(i) + k], 0.0] for k in range(4)]
                uv += c.reshape(4, 2).tolist()
        count[f] = len(obj) // 4
        if obj:
            ok, rvec, tvec = cv2.solvePnP(
                np.array(obj), np.array(uv), cam.K, None, flags=cv2.SOLVEPNP_IPPE
            )
            if ok:
                out[f] = -cv2.Rodrigues(rvec)[0].T @ tvec.ravel()
    return out, count


@pytest.fixture(scope="module")
def tracked(descent: dict) -> object:
    return track_frames(Frames(descent["images"]), descent["cam"], descent["ref"])


def _band_rms(err: np.ndarray, h: np.ndarray) -> dict[int, float]:
    """RMS of ``err`` in each 1 m band of height (7 m, the first frame, in the last)."""
    return {
        lo: float(np.sqrt(np.mean(err[(h >= lo) & (h < lo + 1)] ** 2)))
        for lo in range(8)
        if ((h >= lo) & (h < lo + 1)).any()
    }


def test_weighting_corners_by_their_sigma_lowers_the_error_at_altitude(
    descent: dict, tracked: object
) -> None:
    """The same tracks estimated with their ``sigma_px`` (weights 1/sigma²) and without (the
    unweighted refinement): over the 27 frames above 3 m, where middle and small markers
    with cells of 1-3 px join the large one, the weighted position error is lower (measured
    0.181 m against 0.189 m RMS, 5%, lower in 18 of the 27 frames; asserted: lower, and lower
    in most of those frames), and at no height above the per-frame OpenCV route."""
    tr = tracked.tracks
    assert tr.sigma_px is not None and np.isfinite(tr.sigma_px[tr.feature_id >= 0]).mean() > 0.99
    P, h = descent["P"], descent["h"]
    w = estimate_tracks(tr, descent["cam"], tracked.reference)
    u = estimate_tracks(dataclasses.replace(tr, sigma_px=None), descent["cam"], tracked.reference)
    assert w.pose_ok.all() and u.pose_ok.all()
    ew = np.linalg.norm(w.p_w_b - P, axis=1)
    eu = np.linalg.norm(u.p_w_b - P, axis=1)
    high = h >= 3.0
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    assert rms(ew[high]) < rms(eu[high]), (rms(ew[high]), rms(eu[high]))
    assert np.mean(ew[high] < eu[high]) > 0.5
    peer = _band_rms(np.linalg.norm(_peer(descent)[0] - P, axis=1), h)
    for lo, r in _band_rms(ew, h).items():
        assert r <= peer[lo], (lo, r, peer[lo])


def test_no_height_where_vislog_is_worse_than_the_opencv_route(
    descent: dict, tracked: object
) -> None:
    res = tracked
    est = estimate_tracks(res.tracks, descent["cam"], res.reference)
    assert est.pose_ok.all()
    P, h = descent["P"], descent["h"]
    err = np.linalg.norm(est.p_w_b - P, axis=1)  # the camera is at the body origin
    peer, peer_markers = _peer(descent)
    perr = np.linalg.norm(peer - P, axis=1)
    assert np.isfinite(perr).all()
    tr = res.tracks
    markers = np.array([np.unique(tr.feature_id[tr.frame == f] // 4).size for f in range(len(h))])
    # At 6-7 m vislog uses at least every marker OpenCV decodes, and more than the large one.
    high = h >= 6.0
    assert np.all(markers[high] >= np.minimum(peer_markers[high], 9)), (markers, peer_markers)
    assert np.all(markers[high] >= 3)
    for lo in range(8):  # 1 m bands, 7 m (the first frame) in the last
        band = (h >= lo) & (h < lo + 1)
        if not band.any():
            continue
        rms, rms_peer = np.sqrt(np.mean(err[band] ** 2)), np.sqrt(np.mean(perr[band] ** 2))
        assert rms <= rms_peer, (lo, rms, rms_peer)
