"""Photos and image sequences through ``vislog estimate`` and ``vislog track``.

The frames are a rendered descent over the printed pad (``_board_scenes``), written by the test
in the EuRoC/ASL layout (PNG, ``data.csv``) and the TUM RGB-D layout (JPEG, ``rgb.txt``). Truth:
the rendering poses and the stamps the test wrote. Decoding is checked against pillow, an
independent codec.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from _board_scenes import Frames, board_texture, camera_60deg, descent, render
from _cli import CliRunner
from PIL import Image

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.config.reference import reference_from_mapping
from vislog.io.logs.mcap import read_log
from vislog.io.recording.image_sequence import list_image_sequence
from vislog.io.tables import read_table
from vislog.video.image_frames import ImageSequenceFrames
from vislog.video.pipeline import track_frames

SIZE_M = 1.2
T0_NS = 1403636579763555584


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    tex, text = board_texture("DICT_4X4_50", SIZE_M)
    cam = camera_60deg()
    P, R = descent(24)
    keep = slice(4, 24)  # 5 m down to 0.4 m: the whole pad in view
    rng = np.random.default_rng(3)
    images = [render(tex, SIZE_M, cam, p, r, rng) for p, r in zip(P[keep], R[keep], strict=True)]
    root = tmp_path_factory.mktemp("photos")
    (root / "pad.yaml").write_text(text)
    write_camera_yaml(root / "cam.yaml", cam)
    ref = reference_from_mapping(yaml.safe_load(text))
    return {"P": P[keep], "images": images, "root": root, "cam": cam, "ref": ref}


def _args(root: Path) -> list[str]:
    return ["--calib", str(root / "cam.yaml"), "--reference", str(root / "pad.yaml")]


def _euroc(root: Path, images: list[np.ndarray]) -> tuple[Path, np.ndarray]:
    t = T0_NS + np.arange(len(images)) * 50_000_000
    cam0 = root / "mav0" / "cam0"
    (cam0 / "data").mkdir(parents=True, exist_ok=True)
    for v, img in zip(t, images, strict=True):
        cv2.imwrite(str(cam0 / "data" / f"{v}.png"), img)
    (cam0 / "data.csv").write_text(
        "#timestamp [ns],filename\n" + "".join(f"{v},{v}.png\n" for v in t)
    )
    return cam0, t


def test_estimate_euroc_cam0(scene: dict, tmp_path: Path) -> None:
    cam0, t = _euroc(tmp_path, scene["images"])
    out = tmp_path / "est.csv"
    res = CliRunner().invoke(app, ["estimate", str(cam0), *_args(scene["root"]), "-o", str(out)])
    assert res.exit_code == 0, res.stderr
    est = read_table(out)
    # t_s is float seconds: at 1.4e9 s a float64 resolves 0.24 us
    assert np.abs(est["t_s"] - t * 1e-9).max() < 1e-6
    assert (est["pose_status"] == "ok").all()
    p = np.column_stack([est["x_m"], est["y_m"], est["z_m"]])
    # PNG is lossless: the files give exactly what the same frames give from memory
    mem = track_frames(Frames(scene["images"], fps=20.0), scene["cam"], scene["ref"])
    ref = estimate_tracks(mem.tracks, scene["cam"], mem.reference)
    assert np.allclose(p, ref.p_w_b, rtol=0, atol=1e-6)  # the CSV's 6+ significant digits
    # and in frame order: each frame's pose is its own rendering's (within 3 % of the height)
    err = np.linalg.norm(p - scene["P"], axis=1)
    assert np.all(err < 0.03 * -scene["P"][:, 2])
    # 20 Hz stamps: velocities are computed; their status is not time_unknown
    assert not (est["velocity_status"] == "time_unknown").any()


def test_track_tum_jpegs_and_frame_numbers(scene: dict, tmp_path: Path) -> None:
    stamps = [f"1305031102.{175304 + 33_333 * i:06d}" for i in range(len(scene["images"]))]
    (tmp_path / "rgb").mkdir()
    for s, img in zip(stamps, scene["images"], strict=True):
        Image.fromarray(img).save(tmp_path / "rgb" / f"{s}.jpg", quality=90)
    (tmp_path / "rgb.txt").write_text(
        "# timestamp filename\n" + "".join(f"{s} rgb/{s}.jpg\n" for s in stamps)
    )
    out = tmp_path / "tracks.csv"
    res = CliRunner().invoke(
        app, ["track", str(tmp_path / "rgb"), *_args(scene["root"]), "-o", str(out)]
    )
    assert res.exit_code == 0, res.stderr
    tracks = read_table(out)
    t_s = np.unique(tracks["t_s"])
    assert np.abs(t_s - np.array([int(s.replace(".", "")) * 1e-6 for s in stamps])).max() < 1e-6
    assert (tracks["feature_id"] >= 0).all()  # the pad is found in every JPEG
    # the same JPEGs with names that say nothing: frames numbered, velocities time_unknown
    (tmp_path / "plain").mkdir()
    for i, s in enumerate(stamps):
        (tmp_path / "plain" / f"img_{i}.jpg").write_bytes(
            (tmp_path / "rgb" / f"{s}.jpg").read_bytes()
        )
    est = tmp_path / "est.csv"
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "plain" / "*.jpg"), *_args(scene["root"]), "-o", str(est)]
    )
    assert res.exit_code == 0, res.stderr
    assert "frame times unknown" in res.stderr
    table = read_table(est)
    assert np.allclose(table["t_s"], np.arange(len(stamps)), rtol=0, atol=1e-9)  # frame numbers
    assert (table["velocity_status"] == "time_unknown").all() and np.isnan(table["vx_mps"]).all()
    assert (table["pose_status"] == "ok").all()
    # vislog track records it in the log's metadata
    log = tmp_path / "plain.mcap"
    res = CliRunner().invoke(
        app, ["track", str(tmp_path / "plain"), *_args(scene["root"]), "-o", str(log)]
    )
    assert res.exit_code == 0, res.stderr
    meta = read_log(log).metadata["vislog"]
    assert meta["time_source"] == "unknown" and meta["source_images"] == str(tmp_path / "plain")
    # with --fps the velocities are back
    res = CliRunner().invoke(
        app,
        ["estimate", str(tmp_path / "plain"), "--fps", "30", *_args(scene["root"]), "-o", str(est)],
    )
    assert res.exit_code == 0, res.stderr
    table = read_table(est)
    assert (
        np.allclose(np.diff(table["t_s"]), 1 / 30) and (table["velocity_status"] == "ok").sum() > 0
    )


def test_undecodable_file_and_empty_folder_are_status_rows(scene: dict, tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    for i, img in enumerate(scene["images"][:3]):
        cv2.imwrite(str(folder / f"f{i}.png"), img)
    (folder / "f1.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")  # frame 1: damaged
    est = tmp_path / "est.csv"
    res = CliRunner().invoke(
        app, ["estimate", str(folder), "--fps", "10", *_args(scene["root"]), "-o", str(est)]
    )
    assert res.exit_code == 0, res.stderr
    assert "Traceback" not in res.stderr and "f1.png" in res.stderr
    table = read_table(est)
    assert table["frame"].tolist() == [0, 1, 2]
    assert table["pose_status"].tolist() == ["ok", "image_decode_failed", "ok"]
    assert np.isnan(table["x_m"][1])
    (tmp_path / "empty").mkdir()
    for argv in (
        ["estimate", str(tmp_path / "empty"), *_args(scene["root"]), "-o", str(est)],
        ["estimate", str(folder / "f1.png"), *_args(scene["root"]), "-o", str(est)],
    ):
        res = CliRunner().invoke(app, argv)
        assert res.exit_code == 0, res.stderr
        table = read_table(est)
        assert table["pose_status"].tolist() == ["image_decode_failed"]
        assert np.isnan(table["x_m"]).all()


def test_a_photo_without_the_target_is_a_row_with_nan(scene: dict, tmp_path: Path) -> None:
    """A photo of the bare floor beside one of the pad: its row says too_few_points, NaN; alone,
    it is still a row (exit 0) and a warning that the target was found in none."""
    folder = tmp_path / "seq"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), scene["images"][0])
    floor = np.clip(190 + np.random.default_rng(1).normal(0, 3, (480, 640)), 0, 255)
    cv2.imwrite(str(folder / "b.png"), floor.astype(np.uint8))
    est = tmp_path / "est.csv"
    for src, statuses in (
        (folder, ["ok", "too_few_points"]),
        (folder / "b.png", ["too_few_points"]),
    ):
        res = CliRunner().invoke(app, ["estimate", str(src), *_args(scene["root"]), "-o", str(est)])
        assert res.exit_code == 0, res.stderr
        assert "Traceback" not in res.stderr
        table = read_table(est)
        assert table["pose_status"].tolist() == statuses
        last = len(statuses) - 1
        for col in ("x_m", "y_m", "z_m", "qw", "roll_rad", "d_m"):
            assert np.isnan(table[col][last]), col
        assert ("found in none of the photos" in res.stderr) == (len(statuses) == 1)


def test_fps_with_an_input_that_is_not_photos_is_a_usage_error(scene: dict) -> None:
    res = CliRunner().invoke(app, ["estimate", str(scene["root"] / "cam.yaml"), "--fps", "5"])
    assert res.exit_code == 2 and "--fps applies to images" in res.stderr


def test_decoded_frames_equal_pillows(scene: dict, tmp_path: Path) -> None:
    img = scene["images"][0]
    cv2.imwrite(str(tmp_path / "a.png"), img)
    Image.fromarray(np.dstack([img, img // 2, 255 - img])).save(tmp_path / "b.png")  # RGB
    Image.fromarray(img).save(tmp_path / "c.jpg", quality=80)
    frames = list(ImageSequenceFrames(list_image_sequence(str(tmp_path))).frames())
    assert [f[0] for f in frames] == [0, 1, 2]
    png = np.asarray(Image.open(tmp_path / "a.png"))
    assert np.array_equal(frames[0][2], png)
    rgb = np.asarray(Image.open(tmp_path / "b.png")).astype(np.float64)
    luma = rgb @ [0.299, 0.587, 0.114]  # BT.601, the decoder's documented weights
    assert np.abs(frames[1][2] - luma).max() <= 1.0  # rounding only
    jpg = np.asarray(Image.open(tmp_path / "c.jpg").convert("L")).astype(np.int64)
    # the two libjpeg builds' inverse DCTs may differ by one grey level, never more
    assert np.abs(frames[2][2].astype(np.int64) - jpg).max() <= 1
