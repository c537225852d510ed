"""One square alone: a rendered descent where at altitude only the pad's large marker decodes.

Four coplanar corners that subtend a few degrees fit two poses (the two IPPE solutions), and
with exactly four points the linear pose takes whichever the noise favours. vislog chooses
between them by the data, the previous frame's pose and the reference normal where the four
corners fix the pose well enough, or gives the status ``ambiguous_pose``
(:mod:`vislog.estimation.square_flip`). The oracle: OpenCV's ``solvePnPGeneric(SOLVEPNP_IPPE)``
on the same four corners gives both solutions and, through ``projectPoints``'s Jacobian, their
precision; the one nearer the rendering's truth is the right one. No row with status ``ok`` may
be nearer the wrong one or outside the lateral bound. (Before the choice, 11 of this descent's
23 single-square frames were the wrong one, 9-22 degrees off, with status ``ok``; before the
precision rule, 18 were ``ok`` and 0.11-0.86 m off at 3.5-6.6 m.)
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml
from _board_scenes import Frames, camera_60deg, ippe_pair, render

from vislog.estimation.pipeline import estimate_track_batches, estimate_tracks
from vislog.estimation.square_flip import LATERAL_STD_FRACTION, NOISE_FLOOR_PX
from vislog.estimation.stacking import frame_starts, slice_tracks, sort_tracks, with_velocities
from vislog.geometry.board import Board, PadLayout
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import angle_between_rotations, matrix_from_euler_zyx
from vislog.io.config.reference import board_reference_yaml, reference_from_mapping
from vislog.video.pipeline import track_frames
from vislog.viz.pad_page import pad_page, render_png

SIZE_M = 1.0
DICT = "DICT_APRILTAG_36h11"


def large_and_small() -> Board:
    """A large marker (0.30 m) at the centre, four small ones (0.05 m) at the corners: from
    above about 3 m only the large one decodes."""
    centres = [[0.0, 0.0]] + [[0.35 * a, 0.35 * b] for a in (-1, 1) for b in (-1, 1)]
    return Board(
        dictionary=DICT, marker_ids=np.arange(5), centres_m=np.array(centres),
        sizes_m=np.array([0.30] + [0.05] * 4), pad_size_m=SIZE_M,
    )  # fmt: skip


@pytest.fixture(scope="module")
def descent() -> dict[str, object]:
    board = large_and_small()
    lay = PadLayout(board=board, ruler_x_m=0.0, ruler_y_m=np.zeros(2), ruler_room_m=0.0)
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 200), np.uint8), 0)
    ref = reference_from_mapping(yaml.safe_load(board_reference_yaml(board)))
    cam = camera_60deg()
    n = 60
    s = np.linspace(0.0, 1.0, n)
    h = 7.0 * (1.2 / 7.0) ** s  # 7 m -> 1.2 m, geometric
    # the pad off the optical axis (about 7 degrees at 7 m), so that the two poses differ
    P = np.column_stack([0.7 * h / 7 + 0.05 * np.sin(4 * s), -0.5 * h / 7, -h])
    R = matrix_from_euler_zyx(0.03 * np.sin(5 * s), -0.02 * np.cos(4 * s), 0.3 * s) @ R_B_C_DOWN
    rng = np.random.default_rng(5)
    images = [render(tex, SIZE_M, cam, p, r, rng) for p, r in zip(P, R, strict=True)]
    res = track_frames(Frames(images), cam, ref)
    est = estimate_tracks(res.tracks, cam, res.reference)
    return {"ref": res.reference, "cam": cam, "P": P, "R": R, "h": h, "res": res, "est": est}


def _ippe_pair(d: dict, f: int, noise_px: float) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's two IPPE solutions (camera attitudes R_w_c, (2, 3, 3)) from frame f's corners,
    and their lateral standard deviations at ``noise_px`` (m; :func:`ippe_pair`)."""
    tr, ref = d["res"].tracks, d["ref"]
    sel = tr.frame == f
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    obj = np.array([pos[int(i)] for i in tr.feature_id[sel]])
    return ippe_pair(obj, np.column_stack([tr.u_px[sel], tr.v_px[sel]]), d["cam"].K, noise_px)


def test_one_square_is_chosen_right_or_said_ambiguous(descent: dict) -> None:
    """Every ``ok`` single square is nearer the right solution and within ``4 ·
    LATERAL_STD_FRACTION`` of the range laterally; a frame whose solutions OpenCV's Jacobian
    puts above ``LATERAL_STD_FRACTION`` of the range at the noise floor is ``ambiguous_pose``
    (vislog's noise is at least the floor). Here every one is: the marker, 24-47 px wide about
    7° off the axis, leaves its tilt to 2-3 % of the range at 0.1 px."""
    est, R_true, P = descent["est"], descent["R"], descent["P"]
    frames = est.frame
    n_feat = est.n_features
    square = n_feat == 4
    assert square.sum() >= 10, n_feat  # the scene: the large marker alone at altitude
    assert (n_feat > 4).any()  # and the small ones lower down
    status = est.pose_status
    assert set(status[square].tolist()) <= {"ok", "ambiguous_pose"}
    R_w_c = est.R_w_b @ R_B_C_DOWN
    refused = 0
    for k in np.flatnonzero(square):
        f = int(frames[k])
        pair, lat_std = _ippe_pair(descent, f, NOISE_FLOOR_PX)
        rng_m = float(np.linalg.norm(P[f]))
        if lat_std.max() > LATERAL_STD_FRACTION * rng_m:
            assert status[k] == "ambiguous_pose", (f, lat_std, rng_m)
            refused += 1
        if status[k] == "ok":
            err = angle_between_rotations(pair, R_true[f][None])
            right, wrong = pair[np.argmin(err)], pair[np.argmax(err)]
            to_right = angle_between_rotations(R_w_c[k], right)
            assert to_right <= angle_between_rotations(R_w_c[k], wrong), f
            lateral = np.hypot(*(est.p_w_b[k, :2] - P[f, :2]))
            assert lateral <= 4 * LATERAL_STD_FRACTION * rng_m, (f, lateral, rng_m)
        else:
            assert np.isnan(est.p_w_b[k]).all() and np.isnan(est.q_w_b[k]).all()
    assert refused >= 10  # the oracle's precision does refuse them here


def test_the_choice_does_not_depend_on_the_chunks(descent: dict) -> None:
    """Chunks of 5 frames, and batches of 5 frames as the front end streams them (a chunk's
    first frame takes the previous chunk's last pose)."""
    est = descent["est"]
    small = estimate_tracks(descent["res"].tracks, descent["cam"], descent["ref"], chunk_frames=5)
    assert (small.pose_status == est.pose_status).all()
    np.testing.assert_allclose(small.p_w_b, est.p_w_b, atol=1e-9)
    tracks = sort_tracks(with_velocities(descent["res"].tracks))
    b = frame_starts(tracks.frame)
    batches = [
        slice_tracks(tracks, int(b[i]), int(b[min(i + 5, b.size - 1)]))
        for i in range(0, b.size - 1, 5)
    ]
    streamed = estimate_track_batches(
        iter(batches), descent["cam"], descent["ref"], independent_batches=True
    )
    assert (streamed.pose_status == est.pose_status).all()
    np.testing.assert_allclose(streamed.p_w_b, est.p_w_b, atol=1e-9)
