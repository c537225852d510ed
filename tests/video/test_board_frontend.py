"""The board front end (vislog.video.board_frontend) on rendered flights over a printed pad.

Truth: the board corners projected from the rendering poses. Tolerances: OpenCV's subpixel
corner refinement on a 0.7 px blurred, 2 grey-level noisy image is good to a few tenths of a
pixel; a half-pixel convention error would put the median at >= 0.5 px and a wrong corner order
or id scheme errors of a marker's size, so median < 0.5 px and max < 2 px (half the marker's
side for markers with cells under 2 px, which are kept too) separate them.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from _board_scenes import Frames, board_texture, camera_60deg, descent, render
from _cli import CliRunner

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.board import DICTIONARIES
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import reference_from_mapping
from vislog.video.board_frontend import BoardConfig, BoardTracker
from vislog.video.frontend import FrontEndConfig
from vislog.video.pipeline import track_frames

SIZE_M = 1.2


@pytest.fixture(scope="module", params=["DICT_APRILTAG_36h11", "DICT_4X4_50"])
def flight(request: pytest.FixtureRequest) -> dict[str, object]:
    tex, text = board_texture(request.param, SIZE_M)
    cam = camera_60deg()
    P, R = descent()
    rng = np.random.default_rng(1)
    images = [render(tex, SIZE_M, cam, p, r, rng) for p, r in zip(P, R, strict=True)]
    ref = reference_from_mapping(yaml.safe_load(text))
    return {
        "dict": request.param,
        "text": text,
        "cam": cam,
        "P": P,
        "R": R,
        "images": images,
        "ref": ref,
    }


def _truth(flight: dict, frame: np.ndarray, fid: np.ndarray) -> np.ndarray:
    ref = flight["ref"]
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    cam = flight["cam"]
    out = np.empty((fid.size, 2))
    for k, (f, i) in enumerate(zip(frame, fid, strict=True)):
        X = np.array([*pos[int(i)], 0.0])
        Xc = (X - flight["P"][f]) @ flight["R"][f]
        out[k] = cam.pixel_from_normalized(Xc[:2] / Xc[2])
    return out


def _errors(flight: dict, tracks) -> np.ndarray:  # type: ignore[no-untyped-def]
    ok = tracks.feature_id >= 0
    uv = np.column_stack([tracks.u_px[ok], tracks.v_px[ok]])
    return np.linalg.norm(uv - _truth(flight, tracks.frame[ok], tracks.feature_id[ok]), axis=1)


def _assert_corner_errors(
    flight: dict, frame: np.ndarray, fid: np.ndarray, err: np.ndarray
) -> None:
    """Median < 0.5 px; markers with cells of 2 px or more within 2 px; the smaller ones (kept:
    every marker that decodes) within half their side, where a wrong corner order or id is off
    by a whole side or more."""
    assert np.median(err) < 0.5, np.median(err)
    base = fid - fid % 4
    corners = np.stack([_truth(flight, frame, base + k) for k in range(4)])  # (4, n, 2)
    side = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=2).mean(axis=0)
    big = side >= 2.0 * (DICTIONARIES[flight["dict"]][2] + 2)
    assert err[big].max() < 2.0, (err[big].max(), side[big][np.argmax(err[big])])
    assert np.all(err[~big] < side[~big] / 2), np.max(err[~big] / side[~big])


def test_corners_match_truth_at_every_height(flight: dict) -> None:
    res = track_frames(Frames(flight["images"]), flight["cam"], flight["ref"])
    assert (res.status == "ok").all()
    tr = res.tracks
    ok = tr.feature_id >= 0
    _assert_corner_errors(flight, tr.frame[ok], tr.feature_id[ok], _errors(flight, tr))
    tr = res.tracks
    h = -flight["P"][:, 2]
    markers = {f: set((tr.feature_id[tr.frame == f] // 4).tolist()) for f in range(len(h))}
    assert {0, 1, 2, 3} <= markers[0]  # from 8 m the four large markers
    low = np.flatnonzero(h < 0.6)
    assert low.size and all(4 in markers[f] and not markers[f] & {0, 1, 2, 3} for f in low)
    # corner ids come in whole markers (4 id + 0..3)
    for f, ms in markers.items():
        assert np.isin(
            tr.feature_id[tr.frame == f], [4 * m + c for m in ms for c in range(4)]
        ).all()


def test_klt_between_detections(flight: dict) -> None:
    tracker = BoardTracker(
        flight["ref"].with_pixels(flight["cam"]), flight["cam"], FrontEndConfig(),
        BoardConfig(detect_every=3),
    )  # fmt: skip
    errs, detected, frames, fids = [], [], [], []
    for f, img in enumerate(flight["images"][:45]):
        ft = tracker.track(img)
        assert ft.status == 0
        detected.append(ft.detected)
        if not ft.detected:
            frames.append(np.full(ft.feature_id.size, f))
            fids.append(ft.feature_id)
        errs.append(
            np.linalg.norm(
                ft.uv_px - _truth(flight, np.full(ft.feature_id.size, f), ft.feature_id), axis=1
            )
        )
    assert detected == [f % 3 == 0 for f in range(45)]
    klt = np.concatenate([e for e, d in zip(errs, detected, strict=True) if not d])
    _assert_corner_errors(flight, np.concatenate(frames), np.concatenate(fids), klt)


def _peer_positions(flight: dict) -> np.ndarray:
    """What a user would write: ArucoDetector (default parameters) + solvePnP IPPE per frame."""
    ref, cam = flight["ref"], flight["cam"]
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    det = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(DICTIONARIES[flight["dict"]][0])
    )
    out = np.full((len(flight["images"]), 3), np.nan)
    for f, img in enumerate(flight["images"]):
        corners, ids, _ = det.detectMarkers(img)
        if ids is None:
            continue
        obj, uv = [], []
        for c, i in zip(corners, ids.ravel(), strict=True):
            if int(i) in set(ref.board.marker_ids.tolist()):
                obj += [[*pos[4 * int(i) + k], 0.0] for k in range(4)]
                uv += c.reshape(4, 2).tolist()
        if len(obj) >= 4:
            ok, rvec, tvec = cv2.solvePnP(
                np.array(obj), np.array(uv), cam.K, None, flags=cv2.SOLVEPNP_IPPE
            )
            if ok:
                out[f] = -cv2.Rodrigues(rvec)[0].T @ tvec.ravel()
    return out


def test_estimates_at_least_as_accurate_as_the_opencv_peer(flight: dict) -> None:
    res = track_frames(Frames(flight["images"]), flight["cam"], flight["ref"])
    est = estimate_tracks(res.tracks, flight["cam"], res.reference)
    assert est.pose_ok.all()
    p_true = flight["P"]  # camera at the body origin
    err = np.linalg.norm(est.p_w_b - p_true, axis=1)
    peer = np.linalg.norm(_peer_positions(flight) - p_true, axis=1)
    assert np.isfinite(peer).all()
    h = -p_true[:, 2]
    # the whole flight, and its high (tilt and translation nearly ambiguous) and low halves
    for part in (h > 0, h > 2.0, h <= 2.0):
        rms, rms_peer = np.sqrt(np.mean(err[part] ** 2)), np.sqrt(np.mean(peer[part] ** 2))
        assert rms <= rms_peer, (rms, rms_peer)  # at least as accurate, in every part


def test_cli_estimate_video_over_the_printed_pad(flight: dict, tmp_path: Path) -> None:
    from vislog.io.config.calibration import write_camera_yaml

    video = tmp_path / "flight.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480), False)
    assert w.isOpened()
    for img in flight["images"][::3]:
        w.write(img)
    w.release()
    (tmp_path / "pad.yaml").write_text(flight["text"])
    write_camera_yaml(tmp_path / "cam.yaml", flight["cam"])
    res = CliRunner().invoke(
        app,
        ["estimate", str(video), "--calib", str(tmp_path / "cam.yaml"),
         "--reference", str(tmp_path / "pad.yaml"), "-o", "-"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    rows = res.stdout.strip().splitlines()
    assert len(rows) == 1 + 30
    assert all(",ok," in r for r in rows[1:])


def test_cli_track_to_mcap_without_reference_image(flight: dict, tmp_path: Path) -> None:
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.logs.mcap import read_log

    video = tmp_path / "flight.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480), False)
    for img in flight["images"][:20]:
        w.write(img)
    w.release()
    (tmp_path / "pad.yaml").write_text(flight["text"])
    write_camera_yaml(tmp_path / "cam.yaml", flight["cam"])
    out = tmp_path / "t.mcap"
    runner = CliRunner()
    res = runner.invoke(
        app,
        ["track", str(video), "--calib", str(tmp_path / "cam.yaml"),
         "--reference", str(tmp_path / "pad.yaml"), "-o", str(out)],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    log = read_log(out)
    assert log.reference is not None
    # the log's reference pixels are the board's reference points through the calibration
    ref = flight["ref"].with_pixels(flight["cam"])
    idx = np.searchsorted(ref.feature_ids, log.reference.feature_ids)
    np.testing.assert_allclose(log.reference.uv_px, ref.uv_px[idx], atol=1e-9)
    res = runner.invoke(app, ["estimate", str(out), "-o", "-"])
    assert res.exit_code == 0, res.stderr
    assert all(",ok," in r for r in res.stdout.strip().splitlines()[1:])


def test_the_default_pad_works_from_ten_metres(flight: dict) -> None:
    """The default (nested) 1.2 m pad is laid out for a 640x480, 60 degree camera from 10 m
    (docs/cli.md, "vislog pad"): at 10 m every frame has a pose, from the four large markers."""
    s = np.linspace(0.0, 1.0, 6)
    p = np.column_stack([0.3 * s, -0.2 * s, np.full(6, -10.0)])
    R = matrix_from_euler_zyx(0.02 * s, -0.02 * s, 0.3 * s) @ R_B_C_DOWN
    tex, _ = board_texture(flight["dict"], SIZE_M)
    rng = np.random.default_rng(2)
    images = [render(tex, SIZE_M, flight["cam"], pi, Ri, rng) for pi, Ri in zip(p, R, strict=True)]
    res = track_frames(Frames(images), flight["cam"], flight["ref"])
    assert (res.status == "ok").all()
    seen = {int(i) // 4 for i in res.tracks.feature_id}
    assert {0, 1, 2, 3} <= seen, seen
    est = estimate_tracks(res.tracks, flight["cam"], res.reference)
    assert est.pose_ok.all()
    # At 10 m tilt and lateral translation are nearly ambiguous for a 1.2 m pad (decimetres of
    # error): at least as accurate as the per-frame OpenCV peer on the same frames.
    rms = np.sqrt(np.mean(np.sum((est.p_w_b - p) ** 2, axis=1)))
    peer = _peer_positions({**flight, "images": images})
    assert np.isfinite(peer).all()
    rms_peer = np.sqrt(np.mean(np.sum((peer - p) ** 2, axis=1)))
    assert rms <= rms_peer, (rms, rms_peer)


def test_cli_estimate_bag_over_the_printed_pad(flight: dict, tmp_path: Path) -> None:
    """``vislog estimate BAG --reference pad.yaml``: a rosbag2 (written by rosbags) of JPEG frames
    over the board with its CameraInfo; every frame has a pose, at least as accurate as the
    per-frame OpenCV peer on the same decoded frames."""
    import _flight_bags  # noqa: F401  (puts tests/io on the path for the bag writers)
    from _bag_fixtures import flight_messages, write_rosbag2
    from _flight_bags import jpeg

    from vislog.io.tables import read_table

    t0 = 1_700_000_000_000_000_000
    frames = flight["images"][::2]
    jpegs = [(t0 + k * 33_333_333, jpeg(img)) for k, img in enumerate(frames)]
    bag = write_rosbag2(tmp_path / "bag", flight_messages(jpegs, camera=flight["cam"]))
    (tmp_path / "pad.yaml").write_text(flight["text"])
    out = tmp_path / "est.csv"
    res = CliRunner().invoke(
        app, ["estimate", str(bag), "--reference", str(tmp_path / "pad.yaml"), "-o", str(out)]
    )
    assert res.exit_code == 0, res.stderr
    est = read_table(out)
    assert (est["pose_status"] == "ok").all() and len(est["frame"]) == len(frames)
    P = flight["P"][::2]
    p = np.column_stack([est[k] for k in ("x_m", "y_m", "z_m")])
    rms = np.sqrt(np.mean(np.sum((p - P) ** 2, axis=1)))
    decoded = [cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_GRAYSCALE) for _, b in jpegs]
    peer = _peer_positions({**flight, "images": decoded})
    rms_peer = np.sqrt(np.mean(np.sum((peer - P) ** 2, axis=1)))
    assert rms <= rms_peer, (rms, rms_peer)
