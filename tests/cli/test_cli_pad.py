"""``vislog pad``: page size, detection of the printed markers by OpenCV, the YAML, bad input."""

from __future__ import annotations

import re
import shutil
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from _cli import CliRunner

from vislog.cli.main import app
from vislog.geometry.board import DICTIONARIES
from vislog.io.config.reference import load_reference

PT_PER_M = 72 / 0.0254


def _pad(tmp_path: Path, name: str, *args: str) -> Path:
    out = tmp_path / name
    res = CliRunner().invoke(app, ["pad", str(out), *args])
    assert res.exit_code == 0, res.stderr
    return out


@pytest.mark.parametrize("size", [0.3, 1.0, 1.75])
def test_pdf_mediabox_is_the_pad_size(tmp_path: Path, size: float) -> None:
    out = _pad(tmp_path, "pad.pdf", "--dictionary", "DICT_APRILTAG_36h11", "--size-m", str(size))
    data = out.read_bytes()
    assert data.startswith(b"%PDF-")
    boxes = re.findall(rb"/MediaBox\s*\[\s*([-\d.\s]+)\]", data)
    assert len(boxes) == 1
    x0, y0, x1, y1 = map(float, boxes[0].split())
    assert (x0, y0) == (0.0, 0.0)
    assert x1 == pytest.approx(size * PT_PER_M, abs=1e-6)
    assert y1 == pytest.approx(size * PT_PER_M, abs=1e-6)
    # the xref offsets point at the objects (a reader can open the file)
    xref = int(re.findall(rb"startxref\s+(\d+)", data)[-1])
    assert data[xref : xref + 4] == b"xref"
    for off in re.findall(rb"(\d{10}) 00000 n", data):
        assert re.match(rb"\d+ 0 obj", data[int(off) :])
    # the content stream inflates and draws the label
    stream = re.search(rb"stream\n(.*)\nendstream", data, re.S)
    assert stream is not None
    assert b"mm) Tj" in zlib.decompress(stream.group(1))


def test_svg_size_in_mm(tmp_path: Path) -> None:
    out = _pad(tmp_path, "pad.svg", "--dictionary", "DICT_4X4_50", "--size-m", "0.8")
    text = out.read_text()
    m = re.search(r'<svg[^>]*width="([\d.]+)mm" height="([\d.]+)mm"', text)
    assert m is not None
    assert float(m.group(1)) == pytest.approx(800.0) and float(m.group(2)) == pytest.approx(800.0)
    assert "mm</text>" in text


def _detect(png: Path, dictionary: str | cv2.aruco.Dictionary) -> tuple[dict[int, np.ndarray], int]:
    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    assert img is not None and img.shape[0] == img.shape[1]
    border = 40  # white surround, as the pad lies on a lighter floor
    big = cv2.copyMakeBorder(img, border, border, border, border, cv2.BORDER_CONSTANT, value=255)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    if isinstance(dictionary, str):
        dictionary = cv2.aruco.getPredefinedDictionary(DICTIONARIES[dictionary][0])
    det = cv2.aruco.ArucoDetector(dictionary, params)
    corners, ids, _ = det.detectMarkers(big)
    assert ids is not None
    return {
        int(i): c.reshape(4, 2) - border for i, c in zip(ids.ravel(), corners, strict=True)
    }, img.shape[0]


@pytest.mark.parametrize(
    ("dictionary", "layout", "size", "dpi"),
    [
        ("DICT_APRILTAG_36h11", "nested", 0.5, 100),
        ("DICT_4X4_50", "nested", 0.4, 120),
        ("DICT_ARUCO_MIP_36h12", "grid", 0.6, 60),
        ("DICT_APRILTAG_16h5", "grid", 0.3, 150),
    ],
)
def test_png_detected_at_the_yaml_positions(
    tmp_path: Path, dictionary: str, layout: str, size: float, dpi: int
) -> None:
    out = _pad(
        tmp_path, "pad.png", "--dictionary", dictionary, "--size-m", str(size),
        "--layout", layout, "--dpi", str(dpi),
    )  # fmt: skip
    ref = load_reference(tmp_path / "pad.yaml")  # the reference file as written
    assert ref.board is not None and ref.board.dictionary == dictionary
    assert ref.board.pad_size_m == size
    found, n = _detect(out, dictionary)
    assert n == round(size / 0.0254 * dpi)
    assert set(found) == set(ref.board.marker_ids.tolist())
    k = n / size  # px per m
    for mid, corners_w in zip(ref.board.marker_ids, ref.board.corners_m(), strict=True):
        # pad frame (north x, east y) -> page pixel (u right = east, v down = south)
        u = (corners_w[:, 1] + size / 2) * k - 0.5
        v = (size / 2 - corners_w[:, 0]) * k - 0.5
        err = np.abs(found[int(mid)] - np.stack([u, v], axis=1)).max()
        assert err < 1.0, (mid, err)
    # the PNG records its pixels per metre for printing at true size
    data = out.read_bytes()
    i = data.index(b"pHYs")
    ppm_x, ppm_y, unit = [
        *np.frombuffer(data[i + 4 : i + 13], dtype=">u4", count=2).tolist(),
        data[i + 12],
    ]
    assert unit == 1 and ppm_x == ppm_y == round(k)


TUTORIAL_DICT = (
    Path(__file__).parents[1] / "data" / "photos" / "opencv_gridboard" / "tutorial_dict.yml"
)


def _cv_tutorial_dict() -> cv2.aruco.Dictionary:
    fs = cv2.FileStorage(str(TUTORIAL_DICT), cv2.FILE_STORAGE_READ)
    dic = cv2.aruco.Dictionary()
    assert dic.readDictionary(fs.root())
    return dic


def test_a_dictionary_file_prints_markers_opencv_finds_and_a_yaml_naming_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--dictionary tutorial_dict.yml`` (OpenCV's tutorial file, read by OpenCV's own
    readDictionary for the detector): every marker found at the YAML's positions, and the YAML
    names the file relative to itself."""
    shutil.copy(TUTORIAL_DICT, tmp_path)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    res = CliRunner().invoke(
        app, ["pad", "out/pad.png", "--dictionary", "tutorial_dict.yml", "--size-m", "0.5",
              "--layout", "grid", "--dpi", "100"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    assert 'dictionary: "../tutorial_dict.yml"' in (tmp_path / "out" / "pad.yaml").read_text()
    ref = load_reference(tmp_path / "out" / "pad.yaml")
    assert ref.board is not None
    found, n = _detect(tmp_path / "out" / "pad.png", _cv_tutorial_dict())
    assert set(found) == set(range(16))
    k = n / 0.5
    for mid, corners_w in zip(ref.board.marker_ids, ref.board.corners_m(), strict=True):
        uv = np.stack([(corners_w[:, 1] + 0.25) * k - 0.5, (0.25 - corners_w[:, 0]) * k - 0.5], 1)
        assert np.abs(found[int(mid)] - uv).max() < 1.0, mid


def test_a_charuco_of_a_dictionary_file_is_found_by_opencv(tmp_path: Path) -> None:
    out = _pad(tmp_path, "ch.png", "--charuco", "5x7", *CHARUCO[:4], "--dictionary",
               str(TUTORIAL_DICT), "--dpi", "150")  # fmt: skip
    ref = load_reference(tmp_path / "ch.yaml")
    board = cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, _cv_tutorial_dict())
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    _, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(img)
    assert ids is not None and sorted(ids.ravel().tolist()) == ref.feature_ids.tolist()


@pytest.mark.parametrize("charuco", [False, True])
def test_a_bad_dictionary_file_is_one_line_naming_it(tmp_path: Path, charuco: bool) -> None:
    bad = tmp_path / "mine.yml"
    bad.write_text('%YAML:1.0\n---\nnmarkers: 2\nmarkersize: 4\nmarker_0: "0101"\n')
    args = ["--charuco", "5x7", *CHARUCO[:4]] if charuco else ["--size-m", "1"]
    res = CliRunner().invoke(app, ["pad", str(tmp_path / "p.pdf"), *args, "--dictionary", str(bad)])
    assert res.exit_code == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: dictionary file "), lines
    assert str(bad) in lines[0] and "marker_0 must be 16 characters" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.yml"]


def test_a_dictionary_file_too_small_for_the_layout_is_one_line(tmp_path: Path) -> None:
    small = tmp_path / "small.yml"
    small.write_text('%YAML:1.0\n---\nnmarkers: 2\nmarkersize: 3\nmarker_0: "100110000"\n'
                     'marker_1: "111000110"\n')  # fmt: skip
    res = CliRunner().invoke(
        app, ["pad", str(tmp_path / "p.pdf"), "--dictionary", str(small), "--size-m", "1",
              "--layout", "grid"],
    )  # fmt: skip
    assert res.exit_code == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: --layout grid"), lines
    assert "marker id 2 is not in" in lines[0] and "needs more markers" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.yml"]


def test_yaml_reference_matches_the_board(tmp_path: Path) -> None:
    _pad(tmp_path, "p.svg", "--dictionary", "DICT_5X5_100", "--size-m", "1.2", "--distance-m", "3")
    ref = load_reference(tmp_path / "p.yaml")
    assert ref.distance_m == 3.0
    assert ref.board is not None
    assert ref.feature_ids.size == 4 * ref.board.marker_ids.size
    np.testing.assert_allclose(ref.normal_c0, [0, 0, 1])
    # every marker within the page, none overlapping (Board checks), the ruler is not a marker
    assert np.max(np.abs(ref.board.corners_m())) <= 0.6


@pytest.mark.parametrize(
    ("args", "code", "pattern"),
    [
        (["pad.png", "--dictionary", "DICT_APRILTAG_36h12", "--size-m", "1"], 2,
         r"unknown dictionary 'DICT_APRILTAG_36h12'; closest: DICT_APRILTAG_36h11"),
        (["pad.pdf", "--dictionary", "DICT_4X4_50", "--size-m", "0"], 2,
         "--size-m must be a positive number"),
        (["pad.pdf", "--dictionary", "DICT_4X4_50", "--size-m", "-2"], 2,
         "--size-m must be a positive number"),
        (["pad.jpg", "--dictionary", "DICT_4X4_50", "--size-m", "1"], 2,
         r"unknown output format '.jpg'; name it .png, .pdf or .svg"),
        (["pad.pdf", "--dictionary", "DICT_4X4_50", "--size-m", "1", "--layout", "ring"], 2,
         "--layout 'ring': expected one of nested, grid"),
        (["pad.png", "--dictionary", "DICT_4X4_50", "--size-m", "5", "--dpi", "600"], 2,
         "px PNG; choose a --dpi"),
        (["afile/pad.pdf", "--dictionary", "DICT_4X4_50", "--size-m", "1"], 1, "afile"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str], code: int, pattern: str
) -> None:
    monkeypatch.chdir(tmp_path)
    if args[0].startswith("afile/"):  # an output under a regular file
        (tmp_path / "afile").write_text("a regular file, not a directory\n")
    res = CliRunner().invoke(app, ["pad", *args])
    assert res.exit_code == code, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: "), res.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert [p.name for p in tmp_path.iterdir() if p.name != "afile"] == []  # nothing written


def test_help_has_examples() -> None:
    res = CliRunner().invoke(app, ["pad", "--help"])
    assert res.exit_code == 0
    assert "vislog pad pad.pdf --dictionary DICT_APRILTAG_36h11" in res.stdout


def test_estimate_takes_the_written_yaml(tmp_path: Path) -> None:
    """A descent over the pad's corners (pixels projected from known poses, 0.3 px noise) is
    estimated with the written pad.yaml as it is; the poses match the truth."""
    import csv
    import io

    from vislog.data import TrackLog
    from vislog.geometry.camera import CameraModel
    from vislog.geometry.so3 import matrix_from_euler_zyx
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.logs.tracks_csv import write_tracks_csv
    from vislog.testing import project_points

    _pad(tmp_path, "pad.pdf", "--dictionary", "DICT_APRILTAG_36h11", "--size-m", "1.2")
    board = load_reference(tmp_path / "pad.yaml").board
    assert board is not None
    pts = np.concatenate([board.corners_m().reshape(-1, 2), np.zeros((4 * 13, 1))], axis=1)
    ids = board.feature_ids().ravel()
    f = 320 / np.tan(np.radians(30))  # 640x480, 60 degrees
    cam = CameraModel(K=[[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]], width=640, height=480)
    F = 40
    h = np.linspace(8.0, 1.0, F)
    p = np.stack([0.3 * np.sin(h), -0.2 * np.cos(h), -h], axis=1)
    R = matrix_from_euler_zyx(0.05 * np.sin(h), -0.04 * np.cos(h), 0.3 + 0.05 * h)
    uv, _, Z = project_points(cam, p, R, pts)
    uv = uv + np.random.default_rng(0).normal(0.0, 0.3, uv.shape)
    seen = cam.in_image(uv) & (Z > 0)
    fr = np.broadcast_to(np.arange(F)[:, None], seen.shape)
    tracks = TrackLog(
        t_ns=(fr[seen] * 33_000_000).astype(np.int64),
        frame=fr[seen],
        feature_id=np.broadcast_to(ids, seen.shape)[seen],
        u_px=uv[..., 0][seen],
        v_px=uv[..., 1][seen],
    )
    write_tracks_csv(tmp_path / "tracks.csv", tracks)
    write_camera_yaml(tmp_path / "cam.yaml", cam)
    res = CliRunner().invoke(
        app,
        ["estimate", str(tmp_path / "tracks.csv"), "--calib", str(tmp_path / "cam.yaml"),
         "--reference", str(tmp_path / "pad.yaml"), "-o", "-"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert len(rows) == F and all(r["pose_status"] == "ok" for r in rows)
    est = np.array([[float(r[c]) for c in ("x_m", "y_m", "z_m")] for r in rows])
    err = np.linalg.norm(est - p, axis=1)
    # The per-frame OpenCV peer on the same pixels: solvePnP (IPPE) with the YAML's corners.
    peer = np.zeros(F)
    for i in range(F):
        ok, rvec, tvec = cv2.solvePnP(
            pts[seen[i]], uv[i][seen[i]], cam.K, None, flags=cv2.SOLVEPNP_IPPE
        )
        assert ok
        R_c_w = cv2.Rodrigues(rvec)[0]
        peer[i] = np.linalg.norm(-R_c_w.T @ tvec.ravel() - p[i])  # camera at the body origin
    for part in (h > 4.5, h <= 4.5):  # far (tilt and translation nearly ambiguous) and near
        rms, rms_peer = np.sqrt(np.mean(err[part] ** 2)), np.sqrt(np.mean(peer[part] ** 2))
        assert rms <= 1.1 * rms_peer, (rms, rms_peer)


def test_missing_output_directories_are_created(tmp_path: Path) -> None:
    """One rule for every command (docs/cli.md): an output's missing parents are created."""
    out = tmp_path / "a" / "b" / "pad.svg"
    res = CliRunner().invoke(app, ["pad", "-o", str(out), "--dictionary", "DICT_4X4_50",
                                   "--size-m", "1", "--quiet"])  # fmt: skip
    assert res.exit_code == 0, res.stderr
    assert out.read_text().lstrip().startswith("<") and out.with_suffix(".yaml").is_file()


@pytest.mark.parametrize(
    ("family", "args"),
    [
        ("tagStandard41h12", ["--layout", "grid"]),
        ("tagCircle21h7", []),
        ("tagStandard52h13", ["--layout", "grid"]),
        ("tagCustom48h12", ["--nested"]),
    ],
)
def test_apriltag3_pads_are_decoded_by_the_library_at_the_yaml_positions(
    tmp_path: Path, family: str, args: list[str]
) -> None:
    from vislog.io.tags import apriltag_detector

    out = _pad(tmp_path, "pad.png", "--family", family, "--size-m", "0.5", "--dpi", "100", *args)
    ref = load_reference(tmp_path / "pad.yaml")
    assert ref.board is not None and ref.board.dictionary == family
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    border = 40
    found = {
        d.tag_id: d.corners[[3, 2, 1, 0]] - 0.5 - border  # the library's BL, BR, TR, TL
        for d in apriltag_detector(family).detect(np.pad(img, border, constant_values=255))
    }
    assert set(found) == set(ref.board.marker_ids.tolist())
    k = img.shape[0] / 0.5
    for mid, corners_w in zip(ref.board.marker_ids, ref.board.corners_m(), strict=True):
        u = (corners_w[:, 1] + 0.25) * k - 0.5
        v = (0.25 - corners_w[:, 0]) * k - 0.5
        assert np.abs(found[int(mid)] - np.stack([u, v], axis=1)).max() < 1.0, mid


def test_nested_needs_the_family_with_an_empty_centre(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app, ["pad", str(tmp_path / "p.pdf"), "--nested", "--family", "tagStandard41h12",
              "--size-m", "1"],
    )  # fmt: skip
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--nested needs --dictionary tagCustom48h12" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_a_printed_chessboard_is_found_by_opencv_at_the_yaml_corners(tmp_path: Path) -> None:
    out = _pad(tmp_path, "cb.png", "--chessboard", "9x6", "--square-m", "0.03", "--dpi", "100")
    ref = load_reference(tmp_path / "cb.yaml")
    assert ref.chessboard is not None and (ref.chessboard.cols, ref.chessboard.rows) == (9, 6)
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    ok, corners = cv2.findChessboardCorners(img, (9, 6))
    assert ok
    found = corners.reshape(-1, 2)
    S = (9 + 3) * 0.03  # the page: the board's 10 squares and a margin of one each side
    k = img.shape[0] / S
    u = (ref.pad_xy_m[:, 1] + S / 2) * k - 0.5
    v = (S / 2 - ref.pad_xy_m[:, 0]) * k - 0.5
    # OpenCV's order from the printed top-left inner corner (cols + rows odd), within a pixel
    assert np.abs(found - np.stack([u, v], axis=1)).max() < 1.0


def test_chessboard_bad_input_is_one_line(tmp_path: Path) -> None:
    for args in (["--chessboard", "9x1", "--square-m", "0.03"], ["--chessboard", "9x6"],
                 ["--chessboard", "9x6", "--square-m", "0.03", "--size-m", "1"]):  # fmt: skip
        res = CliRunner().invoke(app, ["pad", str(tmp_path / "cb.pdf"), *args])
        assert res.exit_code == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vislog: error: "), lines
    assert list(tmp_path.iterdir()) == []


CHARUCO = ["--square-m", "0.04", "--marker-m", "0.02", "--dictionary", "DICT_6X6_250"]


def _cv_charuco(sx: int, sy: int, legacy: bool) -> cv2.aruco.CharucoBoard:
    dic = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    board = cv2.aruco.CharucoBoard((sx, sy), 0.04, 0.02, dic)
    board.setLegacyPattern(legacy)
    return board


@pytest.mark.parametrize(("sx", "sy", "legacy"), [(5, 7, False), (6, 4, False), (6, 4, True)])
def test_a_printed_charuco_is_found_by_opencv_at_the_yaml_corners(
    tmp_path: Path, sx: int, sy: int, legacy: bool
) -> None:
    """OpenCV's CharucoDetector finds every ChArUco corner of the PNG, with its id, within a
    pixel of where the YAML's corners fall on the page; and the page's board is, pixel for
    pixel up to the edges' rounding, what ``CharucoBoard.generateImage`` draws."""
    extra = ["--charuco-legacy"] if legacy else []
    out = _pad(tmp_path, "ch.png", "--charuco", f"{sx}x{sy}", *CHARUCO, "--dpi", "150", *extra)
    ref = load_reference(tmp_path / "ch.yaml")
    assert ref.charuco is not None and ref.charuco.legacy is legacy
    assert (ref.charuco.squares_x, ref.charuco.squares_y) == (sx, sy)
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    board = _cv_charuco(sx, sy, legacy)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(img)
    assert ids is not None and sorted(ids.ravel().tolist()) == ref.feature_ids.tolist()
    S = max((sx + 2) * 0.04, (sy + 4) * 0.04)  # the page: a margin of a square, two below
    k = img.shape[0] / S
    want = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    xy = np.array([want[int(i)] for i in ids.ravel()])
    uv = np.stack([(xy[:, 1] + S / 2) * k - 0.5, (S / 2 - xy[:, 0]) * k - 0.5], axis=1)
    assert np.abs(corners.reshape(-1, 2) - uv).max() < 1.0
    # the board drawn by OpenCV at the page's scale, laid where the page puts it
    W, H = round(sx * 0.04 * k), round(sy * 0.04 * k)
    drawn = board.generateImage((W, H), marginSize=0)
    u0, v0 = round((S - sx * 0.04) / 2 * k), round((S - sy * 0.04) / 2 * k)
    assert (img[v0 : v0 + H, u0 : u0 + W] != drawn).mean() < 0.01


def test_a_printed_charuco_pdf_and_svg_are_the_true_size(tmp_path: Path) -> None:
    pdf = _pad(tmp_path, "ch.pdf", "--charuco", "5x7", *CHARUCO).read_bytes()
    box = re.findall(rb"/MediaBox\s*\[\s*([-\d.\s]+)\]", pdf)[0].split()
    assert float(box[2]) == pytest.approx(11 * 0.04 * PT_PER_M, abs=1e-6)  # 7 + 4 squares
    svg = _pad(tmp_path, "ch.svg", "--charuco", "5x7", *CHARUCO).read_text()
    m = re.search(r'<svg[^>]*width="([\d.]+)mm" height="([\d.]+)mm"', svg)
    assert m is not None
    assert float(m[1]) == pytest.approx(440.0) and float(m[2]) == pytest.approx(440.0)


@pytest.mark.parametrize(
    ("args", "code", "field"),
    [
        (["--charuco", "5x7", *CHARUCO[:2], "--marker-m", "0.04", *CHARUCO[4:]], 1, "marker_m"),
        (["--charuco", "5x7", *CHARUCO[:4], "--dictionary", "DICT_9X9_1"], 2, "--dictionary"),
        (["--charuco", "5x7", *CHARUCO[:4], "--dictionary", "tagStandard41h12"], 2, "--dictionary"),
        (["--charuco", "20x20", *CHARUCO[:4], "--dictionary", "DICT_4X4_50"], 1, "markers"),
        (["--charuco", "5x", *CHARUCO], 2, "--charuco"),
        (["--charuco", "5x7", *CHARUCO[:2], *CHARUCO[4:]], 2, "--marker-m"),
        (["--charuco", "5x7", *CHARUCO[:4]], 2, "--dictionary"),
        (["--charuco", "5x7", *CHARUCO, "--size-m", "1"], 2, "--size-m"),
        (["--dictionary", "DICT_4X4_50", "--size-m", "1", "--marker-m", "0.02"], 2, "--charuco"),
    ],
)
def test_charuco_bad_input_is_one_line(
    tmp_path: Path, args: list[str], code: int, field: str
) -> None:
    """A board that contradicts itself is bad input (exit 1), a malformed, unknown or incomplete
    option a usage error (exit 2, as --chessboard's; an unknown dictionary as for a pad of
    markers); one line naming the field; nothing written."""
    res = CliRunner().invoke(app, ["pad", str(tmp_path / "ch.pdf"), *args])
    assert res.exit_code == code, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: ") and field in lines[0], lines
    assert list(tmp_path.iterdir()) == []
