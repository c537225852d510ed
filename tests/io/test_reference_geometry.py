"""``reference.yaml`` from pad geometry (``pad_points``, ``board``): parsing, errors, estimates."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from _cli import CliRunner

from vislog.cli.main import app
from vislog.errors import ConfigError
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.io.config.reference import load_reference
from vislog.io.logs.mcap import read_log
from vislog.sim.pad import default_pad

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data" / "landing.mcap"

BOARD = {
    "dictionary": "DICT_APRILTAG_36h11",
    "markers": [
        {"id": 0, "x_m": 0.0, "y_m": 0.0, "size_m": 0.6},
        {"id": 5, "x_m": 0.6, "y_m": -0.6, "size_m": 0.3},
        {"id": 9, "x_m": -0.6, "y_m": 0.6, "size_m": 0.3},
    ],
}


def _write(tmp_path: Path, doc: dict[str, object], name: str = "ref.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return p


def test_board_reference_points_equal_cv2_projection(tmp_path: Path) -> None:
    doc = {"distance_m": 3.0, "normal_c0": [0.05, -0.1, 1.0], "board": BOARD}
    ref = load_reference(_write(tmp_path, doc))
    assert ref.board is not None
    np.testing.assert_array_equal(ref.feature_ids, [0, 1, 2, 3, 20, 21, 22, 23, 36, 37, 38, 39])
    # independent: object points by the pinned convention, written out by hand
    obj = []
    for m in BOARD["markers"]:
        x, y, s = m["x_m"], m["y_m"], m["size_m"] / 2  # type: ignore[index]
        obj += [(x + s, y - s, 0), (x + s, y + s, 0), (x - s, y + s, 0), (x - s, y - s, 0)]
    R_c_w = ref.R_w_c0.T  # type: ignore[union-attr]
    rvec, _ = cv2.Rodrigues(R_c_w)
    tvec = -R_c_w @ ref.p_w_c0
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    D = np.array([-0.2, 0.05, 0.001, -0.002, 0.0])
    uv, _ = cv2.projectPoints(np.array(obj, dtype=float), rvec, tvec, K, D)
    cam = CameraModel(K=K, D=D, model="plumb_bob", width=640, height=480)
    np.testing.assert_allclose(ref.with_pixels(cam).uv_px, uv.reshape(-1, 2), atol=1e-8)
    # without distortion the normalized points are the pixels through K
    uv0, _ = cv2.projectPoints(np.array(obj, dtype=float), rvec, tvec, K, np.zeros(5))
    np.testing.assert_allclose(ref.xy_c0 * 500.0 + [320, 240], uv0.reshape(-1, 2), atol=1e-9)  # type: ignore[operator]
    np.testing.assert_allclose(ref.R_w_c0.T @ [0, 0, 1], ref.normal_c0, atol=1e-12)  # type: ignore[union-attr]
    assert np.isnan(ref.uv_px).all()  # pixels unknown until a calibration is known


def test_board_seen_from_c0_is_upright(tmp_path: Path) -> None:
    ref = load_reference(_write(tmp_path, {"distance_m": 2.0, "board": BOARD}))
    np.testing.assert_allclose(ref.R_w_c0, R_B_C_DOWN)
    xy = ref.xy_c0
    assert xy is not None
    tl, tr, br, bl = xy[:4]
    assert tl[0] < tr[0] and tl[1] < bl[1]  # TL is left of TR and above BL
    assert br[0] > bl[0] and br[1] > tr[1]
    # marker 5 lies north-west (x > 0, y < 0): up and left of marker 0 in the image
    c5 = xy[4:8].mean(axis=0)
    assert c5[0] < 0 and c5[1] < 0


def test_pad_points_reference_gives_the_same_estimates(tmp_path: Path) -> None:
    log_ref = read_log(SAMPLE).reference
    assert log_ref is not None
    pad = default_pad()
    pos = {int(i): p for i, p in zip(pad.feature_ids, pad.points_w, strict=True)}
    doc = {
        "distance_m": float(log_ref.distance_m),
        "pad_points": [
            {"id": int(i), "x_m": float(pos[int(i)][0]), "y_m": float(pos[int(i)][1])}
            for i in log_ref.feature_ids
        ],
    }
    ref_path = _write(tmp_path, doc)
    runner = CliRunner()
    outs = []
    for extra in ([], ["--reference", str(ref_path)]):
        res = runner.invoke(app, ["estimate", str(SAMPLE), "-o", "-", *extra])
        assert res.exit_code == 0, res.stderr
        rows = list(csv.DictReader(io.StringIO(res.stdout)))
        outs.append(rows)
    a, b = outs
    assert len(a) == len(b) > 600
    assert [r["pose_status"] for r in a] == [r["pose_status"] for r in b]
    cols = ["x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "vx_mps", "vy_mps", "vz_mps", "d_m"]
    A = np.array([[float(r[c]) for c in cols] for r in a])
    B = np.array([[float(r[c]) for c in cols] for r in b])
    np.testing.assert_allclose(A, B, atol=1e-9, rtol=0)


def test_pad_points_round_trip_values(tmp_path: Path) -> None:
    pts = [
        {"id": 10 + i, "x_m": x, "y_m": y}
        for i, (x, y) in enumerate([(1, 0), (0, 1), (-1, 0), (0, -1)])
    ]
    ref = load_reference(_write(tmp_path, {"distance_m": 4.0, "pad_points": pts}))
    np.testing.assert_array_equal(ref.feature_ids, [10, 11, 12, 13])
    np.testing.assert_allclose(
        ref.xy_c0, [[0, -0.25], [0.25, 0], [0, 0.25], [-0.25, 0]], atol=1e-15
    )
    np.testing.assert_allclose(ref.pad_xy_m, [[1, 0], [0, 1], [-1, 0], [0, -1]])


_M = [{"id": 1, "x_m": 0.0, "y_m": 0.0, "size_m": 0.5}]
_P4 = [{"id": i, "x_m": float(i), "y_m": 0.0} for i in range(4)]


@pytest.mark.parametrize(
    ("doc", "pattern"),
    [
        ({"board": {"dictionary": "DICT_APRILTAG_36h1", "markers": _M}},
         r"unknown dictionary 'DICT_APRILTAG_36h1'; closest: DICT_APRILTAG_36h11"),
        ({"board": {"dictionary": "DICT_APRILTAG_16h5", "markers": [{**_M[0], "id": 30}]}},
         r"marker id 30 is not in DICT_APRILTAG_16h5 \(ids 0..29\)"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": [_M[0], {**_M[0], "x_m": 2.0}]}},
         "marker id 1 appears more than once"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": [_M[0], {**_M[0], "id": 2, "y_m": 0.3}]}},
         "markers 1 and 2 overlap"),
        ({"board": {"dictionary": "DICT_4X4_50", "size_m": 0.8, "markers": [{**_M[0], "x_m": 0.2}]}},
         r"marker 1 reaches beyond the 0.8 m pad"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": _M}, "features": []},
         "give only one of features, pad_points, board"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": _M}, "pad_points": _P4},
         "give only one of features, pad_points, board"),
        ({"pad_points": _P4[:3]}, "pad_points has 3 points; the homography needs at least 4"),
        ({"pad_points": [*_P4[:3], {**_P4[3], "id": 0}]}, "pad_points: id 0 appears more than once"),
        ({"pad_points": [{"id": 0, "x_m": 1.0}]}, r"pad_points\[0\] must have exactly the keys"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": []}}, "board.markers is empty"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": _M, "size": 1}}, "board: unknown key 'size'"),
        ({"board": {"dictionary": "DICT_4X4_50", "markers": [{**_M[0], "size_m": "big"}]}},
         r"board.markers\[0\].size_m must be a finite number"),
        ({"pad_points": _P4, "normal_c0": [0, 1, 0]}, "not in front of the reference camera c0"),
        ({"pad_points": _P4, "p_w_c0_m": [0, 0, -3.0]}, "p_w_c0_m is 3 m above the pad but distance_m is 2 m"),
        ({"pad_points": _P4, "normal_c0": [0, 0.1, 1], "R_w_c0": R_B_C_DOWN.tolist()},
         "normal_c0 disagrees with R_w_c0"),
    ],
)  # fmt: skip
def test_geometry_reference_errors(tmp_path: Path, doc: dict[str, object], pattern: str) -> None:
    p = _write(tmp_path, {"distance_m": 2.0, **doc})
    with pytest.raises(ConfigError, match=pattern):
        load_reference(p)


def test_cli_bad_board_is_one_line_exit_1(tmp_path: Path) -> None:
    ref = _write(
        tmp_path, {"distance_m": 2.0, "board": {"dictionary": "DICT_5X5_51", "markers": _M}}
    )
    res = CliRunner().invoke(app, ["estimate", str(SAMPLE), "--reference", str(ref), "-o", "-"])
    assert res.exit_code == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("vislog: error: reference ")
    assert "unknown dictionary 'DICT_5X5_51'; closest: DICT_5X5_50" in lines[0]
