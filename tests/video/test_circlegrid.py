"""Circle grids (``circlegrid:``, Kalibr's ``target_type: circlegrid``) on rendered frames.

Truth: the rendering. A grid of black discs is drawn at its layout (Kalibr's
``GridCalibrationTargetCirclegrid``, OpenCV's calibration sample: circle ``r cols + c`` at
``(c s, r s)`` or, asymmetric, ``((2 c + r % 2) s, r s)``, x along a row, y down the print) and
seen by the 60-degree camera turning through a full turn above it, a radian a frame, so that
``findCirclesGrid`` returns the symmetric grid's centres in all four of its orders (its own,
reversed, and the two mirrored ones). Every frame must give the true labelling (each centre
within 0.5 px of its projection: a wrong label is off by a spacing, 37 px or more) and the pose
within 1 % of the range and 1 degree (the other photo and board tests' bound: several dozen
centres to a tenth of a pixel fix it far better).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import Frames, camera_60deg, render

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import angle_between_rotations, matrix_from_euler_zyx
from vislog.io.config.reference import load_reference
from vislog.video.pipeline import track_frames

PAGE_M = 0.5
YAWS = np.array([0.0, 1.0, 2.0, 3.0, -2.3, -1.3, -0.3])  # a full turn, a radian a frame


def _layout(cols: int, rows: int, s: float, asym: bool) -> np.ndarray:
    """The circle centres in w (north, east), centred: independent of vislog's CircleGrid."""
    r, c = np.divmod(np.arange(cols * rows), cols)
    x_cv, y_cv = ((2 * c + r % 2) if asym else c) * s, r * s
    return np.stack([y_cv.max() / 2 - y_cv, x_cv - x_cv.max() / 2], axis=1)


def _page(xy: np.ndarray, radius_m: float, px: int = 1500) -> np.ndarray:
    img = np.full((px, px), 255, np.uint8)
    k = px / PAGE_M
    for x, y in xy:  # pad (north, east) -> page pixel (u east, v south), 1/16 px
        u, v = (y + PAGE_M / 2) * k - 0.5, (PAGE_M / 2 - x) * k - 0.5
        cv2.circle(img, (round(16 * u), round(16 * v)), round(16 * radius_m * k), 0, -1,
                   lineType=cv2.LINE_AA, shift=4)  # fmt: skip
    return img


@pytest.mark.parametrize(
    ("cols", "rows", "spacing", "asym"), [(6, 5, 0.03, False), (4, 11, 0.02, True)]
)
def test_a_kalibr_circlegrid_gives_the_true_labels_and_pose_through_a_full_turn(
    tmp_path: Path, cols: int, rows: int, spacing: float, asym: bool
) -> None:
    (tmp_path / "target.yaml").write_text(
        f"target_type: 'circlegrid'\ntargetCols: {cols}\ntargetRows: {rows}\n"
        f"spacingMeters: {spacing}\nasymmetricGrid: {'True' if asym else 'False'}\n"
    )  # as Kalibr's docs write it
    ref = load_reference(tmp_path / "target.yaml")
    xy = _layout(cols, rows, spacing, asym)
    np.testing.assert_allclose(ref.pad_xy_m, xy, atol=1e-12)
    tex = _page(xy, 0.3 * spacing)
    cam = camera_60deg()
    rng = np.random.default_rng(5)
    P, R, images = [], [], []
    for k, yaw in enumerate(YAWS):
        p = np.array([0.01 * np.cos(k), 0.01 * np.sin(k), -0.45 - 0.02 * k])
        Rk = matrix_from_euler_zyx(0.08 * np.sin(k), -0.06 * np.cos(k), yaw) @ R_B_C_DOWN
        P.append(p)
        R.append(Rk)
        images.append(render(tex, PAGE_M, cam, p, Rk, rng))
    res = track_frames(Frames(images), cam, ref)
    assert (res.status == "ok").all(), res.status
    t = res.tracks
    for k in range(len(YAWS)):
        sel = t.frame == k
        assert sel.sum() == cols * rows
        X = np.column_stack([xy[t.feature_id[sel]], np.zeros(sel.sum())])
        Xc = (X - P[k]) @ R[k]  # in the camera (rows)
        uv = Xc[:, :2] / Xc[:, 2:] * cam.fx + cam.K[:2, 2]
        err = np.abs(np.column_stack([t.u_px[sel], t.v_px[sel]]) - uv).max()
        assert err < 0.5, (k, err)
    est = estimate_tracks(t, cam, res.reference)
    assert est.pose_ok.all()
    for k in range(len(YAWS)):
        dp = np.linalg.norm(est.p_w_b[k] - P[k])
        ang = np.degrees(angle_between_rotations(est.R_w_b[k] @ R_B_C_DOWN, R[k]))
        assert dp < 0.01 * np.linalg.norm(P[k]) and ang < 1.0, (k, dp, ang)


@pytest.mark.parametrize(
    ("text", "field", "code"),
    [
        ("targetCols: 5\ntargetRows: 5\nspacingMeters: 0.02\nasymmetricGrid: False\n",
         "90 degrees", 1),
        ("targetCols: 4\ntargetRows: 10\nspacingMeters: 0.02\nasymmetricGrid: True\n",
         "odd number of rows", 1),
        ("targetCols: 4\ntargetRows: 11\nspacingMeters: 0\nasymmetricGrid: True\n",
         "spacingMeters", 1),
        ("targetCols: 4\ntargetRows: 11\nspacingMeters: 0.02\n", "asymmetricGrid is missing", 1),
        ("targetCols: 4\ntargetRows: 11\nspacingMeters: 0.02\nasymmetricGrid: maybe\n",
         "asymmetricGrid must be True or False", 1),
    ],
)  # fmt: skip
def test_a_bad_kalibr_circlegrid_is_one_line_naming_the_field(
    tmp_path: Path, text: str, field: str, code: int
) -> None:
    from _cli import CliRunner

    from vislog.cli.main import app
    from vislog.io.config.calibration import write_camera_yaml

    (tmp_path / "target.yaml").write_text("target_type: 'circlegrid'\n" + text)
    write_camera_yaml(tmp_path / "cam.yaml", camera_60deg())
    (tmp_path / "t.csv").write_text("t_s,frame,feature_id,u_px,v_px\n0.0,0,0,1.0,1.0\n")
    res = CliRunner().invoke(
        app, ["estimate", str(tmp_path / "t.csv"), "--reference", str(tmp_path / "target.yaml"),
              "--calib", str(tmp_path / "cam.yaml")],
    )  # fmt: skip
    err = res.stderr.strip().splitlines()
    assert res.exit_code == code, res.stderr
    assert len(err) == 1 and err[0].startswith("vislog: error:") and field in err[0], err


def test_a_circlegrid_reference_reads_as_the_kalibr_file() -> None:
    from vislog.io.config.reference import reference_from_mapping

    ref = reference_from_mapping(
        {"distance_m": 1.0,
         "circlegrid": {"cols": 4, "rows": 11, "spacing_m": 0.02, "asymmetric": True}}
    )  # fmt: skip
    assert ref.circlegrid is not None and ref.circlegrid.asymmetric
    np.testing.assert_allclose(ref.pad_xy_m, _layout(4, 11, 0.02, True), atol=1e-12)
