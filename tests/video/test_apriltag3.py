"""AprilTag 3 boards through the board front end and the estimator, against rendered truth.

Each family OpenCV lacks is printed as ``vislog pad`` prints (:func:`vislog.viz.pad_page`, the
tags drawn from the AprilTag library's own code table), described by an ``apriltag:`` grid in
``reference.yaml`` and rendered from poses of known truth whose yaw turns through a full circle
(the corner ids must follow the tag, not the image). Truth: the rendering poses and the
projections of the tags' corners. Peer: per frame, the AprilTag library's own detections then
OpenCV's ``solvePnP`` (IPPE) on every board tag.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml
from _board_scenes import Frames, camera_60deg, render
from _cli import CliRunner

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.board import PadLayout
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import reference_from_mapping
from vislog.io.tags import apriltag_detector
from vislog.video.pipeline import track_frames
from vislog.viz.pad_page import pad_page, render_png

FAMILIES = ["tagStandard41h12", "tagStandard52h13", "tagCircle21h7", "tagCustom48h12"]


def _reference(family: str) -> dict:
    return {
        "distance_m": 2.0,
        "apriltag": {"family": family, "tags_x": 3, "tags_y": 3, "tag_size_m": 0.15,
                     "spacing_m": 0.15, "ids": [7, 3, 11, 20, 1, 0, 5, 30, 9]},
    }  # fmt: skip


@pytest.fixture(scope="module", params=FAMILIES)
def scene(request: pytest.FixtureRequest) -> dict:
    family = request.param
    ref = reference_from_mapping(_reference(family))
    assert ref.board is not None
    lay = PadLayout(board=ref.board, ruler_x_m=0.0, ruler_y_m=np.zeros(2), ruler_room_m=0.0)
    # the page is the board's extent; laid centred on white paper a whole number of its
    # texels wider on each side (about 1 m), so that the paper's centre is the page's
    tex = cv2.imdecode(np.frombuffer(render_png(pad_page(lay), 100), np.uint8), 0)
    t = tex.shape[0]
    o = round(t * (1.0 / ref.board.pad_size_m - 1) / 2)
    paper = np.pad(tex, o, constant_values=255)
    pad_m = ref.board.pad_size_m * paper.shape[0] / t
    cam = camera_60deg()
    rng = np.random.default_rng(11)
    k = np.arange(8)
    P = np.column_stack([0.1 * np.sin(k), 0.1 * np.cos(k), -(1.6 + 0.25 * k)])
    R = [matrix_from_euler_zyx(-0.03, 0.04, 2 * np.pi * i / 8 + 0.2) @ R_B_C_DOWN for i in k]
    images = [
        render(paper, pad_m, cam, p, r, rng, noise_grey=1.5) for p, r in zip(P, R, strict=True)
    ]
    return {"family": family, "ref": ref, "cam": cam, "P": P, "R": R, "images": images}


def _truth_uv(scene: dict, frame: int, fid: np.ndarray) -> np.ndarray:
    ref, cam = scene["ref"], scene["cam"]
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    X = np.array([[*pos[int(i)], 0.0] for i in fid])
    R_c_w = scene["R"][frame].T
    Xc = X @ R_c_w.T - R_c_w @ scene["P"][frame]
    return Xc[:, :2] / Xc[:, 2:] * cam.fx + cam.K[:2, 2]


def test_every_tag_is_found_with_its_corners_where_the_truth_puts_them(scene: dict) -> None:
    res = track_frames(Frames(scene["images"]), scene["cam"], scene["ref"])
    tr = res.tracks
    for f in range(len(scene["images"])):
        m = tr.frame == f
        assert np.unique(tr.feature_id[m] // 4).size == 9, (scene["family"], f)
        err = np.column_stack([tr.u_px[m], tr.v_px[m]]) - _truth_uv(scene, f, tr.feature_id[m])
        # a wrong corner order is off by a tag side (> 30 px), the library's pixel-centre
        # convention unapplied by 0.5 px on both axes
        assert np.abs(err).max() < 0.5, (scene["family"], f, np.abs(err).max())
        assert np.all(np.abs(err.mean(axis=0)) < 0.1), (scene["family"], f, err.mean(axis=0))


def _peer(scene: dict) -> np.ndarray:
    """Per frame: the camera position from the library's corners and solvePnP IPPE."""
    ref, cam = scene["ref"], scene["cam"]
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    det = apriltag_detector(scene["family"])
    out = np.full((len(scene["images"]), 3), np.nan)
    for f, img in enumerate(scene["images"]):
        obj, uv = [], []
        for d in det.detect(img):
            if 4 * d.tag_id in pos:
                # the library's corners: BL, BR, TR, TL of the tag, pixel centres at +0.5
                for k, c in zip((3, 2, 1, 0), d.corners, strict=True):
                    obj.append([*pos[4 * d.tag_id + k], 0.0])
                    uv.append(c - 0.5)
        ok, rvec, tvec = cv2.solvePnP(
            np.array(obj), np.array(uv), cam.K, None, flags=cv2.SOLVEPNP_IPPE
        )
        assert ok
        out[f] = -cv2.Rodrigues(rvec)[0].T @ tvec.ravel()
    return out


def test_the_pose_is_at_least_as_good_as_the_per_frame_opencv_route(scene: dict) -> None:
    res = track_frames(Frames(scene["images"]), scene["cam"], scene["ref"])
    est = estimate_tracks(res.tracks, scene["cam"], res.reference)
    assert est.pose_ok.all()
    err = np.linalg.norm(est.p_w_b - scene["P"], axis=1)
    perr = np.linalg.norm(_peer(scene) - scene["P"], axis=1)
    assert np.sqrt(np.mean(err**2)) <= np.sqrt(np.mean(perr**2)), (err, perr)
    # and within 1 % of the range at every frame (the board spans 0.75 m at 1.6-3.4 m)
    assert np.all(err < 0.01 * -scene["P"][:, 2]), err


@pytest.mark.parametrize(
    ("entry", "field"),
    [
        ({"board": {"family": "tagStandard41h13", "markers": [
            {"id": 0, "x_m": 0.0, "y_m": 0.0, "size_m": 0.1}]}}, "board.family"),
        ({"apriltag": {"family": "tagFoo", "tags_x": 2, "tags_y": 2, "tag_size_m": 0.1,
                       "spacing_m": 0.1}}, "apriltag.family"),
        ({"apriltag": {"family": "DICT_4X4_50", "tags_x": 2, "tags_y": 2, "tag_size_m": 0.1,
                       "spacing_m": 0.1}}, "apriltag.family"),
        ({"apriltag": {"family": "tagStandard41h12", "tags_x": 2, "tags_y": 2,
                       "tag_size_m": 0.1, "spacing_m": 0.05}}, "spacing_m"),
        ({"apriltag": {"family": "tagStandard41h12", "tags_x": 2, "tag_size_m": 0.1,
                       "spacing_m": 0.1}}, "apriltag.tags_y"),
    ],
)  # fmt: skip
def test_a_bad_apriltag_board_is_one_line_naming_the_field(
    tmp_path: pytest.TempPathFactory, entry: dict, field: str
) -> None:
    from vislog.geometry.camera import CameraModel
    from vislog.io.config.calibration import write_camera_yaml

    (tmp_path / "ref.yaml").write_text(yaml.safe_dump({"distance_m": 2.0, **entry}))
    cam = CameraModel(K=[[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]], width=640, height=480)
    write_camera_yaml(tmp_path / "cam.yaml", cam)
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0.0,0,0,1.0,1.0\n")
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "t.csv"), "--reference", str(tmp_path / "ref.yaml"),
              "--calib", str(tmp_path / "cam.yaml")],
    )  # fmt: skip
    err = res.stderr.strip().splitlines()
    assert res.exit_code == 1, res.stderr
    assert len(err) == 1 and err[0].startswith("vislog: error:") and field in err[0], err
