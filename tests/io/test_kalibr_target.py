"""A Kalibr target YAML passed straight to --reference (Kalibr's ConfigReader.py keys)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _cli import CliRunner

from vislog.cli.main import app
from vislog.geometry.camera import CameraModel
from vislog.io.config.reference import load_reference

# as kalibr_create_target_pdf's users write it (strings quoted, floats with a dot)
CHECKERBOARD = """target_type: 'checkerboard' #gridtype
targetCols: 7               #number of internal chessboard corners
targetRows: 6               #number of internal chessboard corners
rowSpacingMeters: 0.06      #size of one chessboard square [m]
colSpacingMeters: 0.05      #size of one chessboard square [m]
"""


def test_a_kalibr_checkerboard_is_a_chessboard_in_opencvs_order(tmp_path: Path) -> None:
    (tmp_path / "checkerboard.yaml").write_text(CHECKERBOARD)
    ref = load_reference(tmp_path / "checkerboard.yaml")
    assert ref.chessboard is not None
    assert (ref.chessboard.cols, ref.chessboard.rows) == (7, 6)  # inner corners, as Kalibr
    xy = ref.pad_xy_m.reshape(6, 7, 2)  # row by row, left to right (cv::findChessboardCorners)
    # along a row: east by colSpacingMeters; down the board: south by rowSpacingMeters
    np.testing.assert_allclose(np.diff(xy[..., 1], axis=1), 0.05, atol=1e-12)
    np.testing.assert_allclose(np.diff(xy[..., 0], axis=0), -0.06, atol=1e-12)
    np.testing.assert_allclose(xy.reshape(-1, 2).mean(axis=0), 0.0, atol=1e-12)  # centred
    assert ref.distance_m > 0 and ref.xy_c0 is not None


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (CHECKERBOARD.replace("targetRows: 6 ", "# no rows "), "targetRows"),
        (CHECKERBOARD.replace("colSpacingMeters: 0.05", "colSpacingMeters: -0.05"),
         "colSpacingMeters"),
        ("target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\n", "tagSpacing"),
        ("target_type: 'hexgrid'\n", "target_type"),
    ],
)  # fmt: skip
def test_a_bad_kalibr_target_is_one_line_naming_the_field(
    tmp_path: Path, text: str, field: str
) -> None:
    from vislog.io.config.calibration import write_camera_yaml

    (tmp_path / "target.yaml").write_text(text)
    cam = CameraModel(K=[[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]], width=640, height=480)
    write_camera_yaml(tmp_path / "cam.yaml", cam)
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0.0,0,0,1.0,1.0\n")
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "t.csv"), "--reference", str(tmp_path / "target.yaml"),
              "--calib", str(tmp_path / "cam.yaml")],
    )  # fmt: skip
    err = res.stderr.strip().splitlines()
    assert res.exit_code == 1, res.stderr
    assert len(err) == 1 and err[0].startswith("vislog: error:") and field in err[0], err
