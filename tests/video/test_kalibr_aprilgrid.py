"""A Kalibr AprilGrid, printed as Kalibr prints it, through ``--reference aprilgrid.yaml``.

Independent truth: the print is drawn here by the rule of Kalibr's ``kalibr_create_target_pdf``
(``generateAprilTag``: its own tag36h11 codes, bit ``6 i + j`` of the code black when clear, the
code matrix turned by 180°, a black border two cells wide, black squares of the gap's size at the
tags' corners; tags ``id = n_cols y + x`` from the bottom-left), and the corners' positions are
Kalibr's ``createGridPoints`` (``GridCalibrationTargetAprilgrid.cpp``: x right, y up, origin at
tag 0's outer corner). Rendered from poses of known truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from _board_scenes import Frames, camera_60deg, render

from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import load_reference
from vislog.video.pipeline import track_frames

# Kalibr's t36h11 codes 0-11 (kalibr_create_target_pdf, AprilTagCodes.t36h11)
KALIBR_36H11 = [
    0xD5D628584, 0xD97F18B49, 0xDD280910E, 0xE479E9C98, 0xEBCBCA822, 0xF31DAB3AC,
    0x056A5D085, 0x10652E1D4, 0x22B1DFEAD, 0x265AD0472, 0x34FE91B86, 0x3FF962CD5,
]  # fmt: skip
COLS, ROWS, TAG_M, SPACING = 4, 3, 0.08, 0.3
APRILGRID = f"""target_type: 'aprilgrid' #gridtype
tagCols: {COLS}               #number of apriltags
tagRows: {ROWS}               #number of apriltags
tagSize: {TAG_M}           #size of apriltag, edge to edge [m]
tagSpacing: {SPACING}          #ratio of space between tags to tagSize
"""
PX_PER_M = 4000.0


def kalibr_points() -> np.ndarray:
    """Kalibr's createGridPoints: ``(2 rows * 2 cols, 2)`` in its target frame (x right, y up)."""
    pts = []
    for r in range(2 * ROWS):
        for c in range(2 * COLS):
            pts.append(
                [(c // 2) * (1 + SPACING) * TAG_M + (c % 2) * TAG_M,
                 (r // 2) * (1 + SPACING) * TAG_M + (r % 2) * TAG_M]
            )  # fmt: skip
    return np.array(pts)


def kalibr_print() -> tuple[np.ndarray, float, np.ndarray]:
    """The print (grey, image rows down) covering a square of side L (m) centred on the grid;
    returns it, L and the grid's Kalibr coordinates of the square's centre."""
    W = COLS * TAG_M + (COLS - 1) * SPACING * TAG_M
    H = ROWS * TAG_M + (ROWS - 1) * SPACING * TAG_M
    L = max(W, H) + 4 * SPACING * TAG_M
    n = round(L * PX_PER_M)
    centre = np.array([W / 2, H / 2])
    img = np.full((n, n), 255, np.uint8)

    def fill(x: float, y: float, w: float, h: float) -> None:  # a rect in Kalibr's frame (m)
        u0, u1 = (np.array([x, x + w]) - centre[0] + L / 2) * PX_PER_M
        v0, v1 = (L / 2 - (np.array([y + h, y]) - centre[1])) * PX_PER_M
        img[round(v0) : round(v1), round(u0) : round(u1)] = 0

    bit, border = TAG_M / 10, 2 * TAG_M / 10
    gap = SPACING * TAG_M
    for y in range(ROWS):
        for x in range(COLS):
            code = KALIBR_36H11[COLS * y + x]
            px, py = x * (1 + SPACING) * TAG_M, y * (1 + SPACING) * TAG_M
            fill(px, py, TAG_M, border)
            fill(px, py + TAG_M - border, TAG_M, border)
            fill(px + TAG_M - border, py, border, TAG_M)
            fill(px, py, border, TAG_M)
            m = np.array([[0 if code & (1 << (6 * i + j)) else 1 for j in range(6)]
                          for i in range(6)])  # fmt: skip
            m = np.rot90(m, 2)
            for i in range(6):
                for j in range(6):
                    if m[i, j]:
                        fill(px + (j + 2) * bit, py + (1 + 6 - i) * bit, bit, bit)
            for cx, cy in ((px - gap, py - gap), (px + TAG_M, py - gap),
                           (px + TAG_M, py + TAG_M), (px - gap, py + TAG_M)):  # fmt: skip
                fill(cx, cy, gap, gap)
    return img, L, centre


@pytest.fixture(scope="module")
def grid(tmp_path_factory: pytest.TempPathFactory) -> dict:
    path = tmp_path_factory.mktemp("kalibr") / "aprilgrid.yaml"
    path.write_text(APRILGRID)
    ref = load_reference(path)
    tex, L, centre = kalibr_print()
    cam = camera_60deg()
    rng = np.random.default_rng(5)
    k = np.arange(6)
    P = np.column_stack([0.03 * np.sin(k), 0.02 * np.cos(k), -(0.55 + 0.1 * k)])
    R = [matrix_from_euler_zyx(0.05, -0.04, 1.1 * i) @ R_B_C_DOWN for i in k]
    images = [render(tex, L, cam, p, r, rng, noise_grey=1.5) for p, r in zip(P, R, strict=True)]
    return {"ref": ref, "cam": cam, "P": P, "R": R, "images": images, "centre": centre}


def test_vislogs_features_are_kalibrs_points(grid: dict) -> None:
    ref = grid["ref"]
    pts = kalibr_points()
    # Kalibr's frame -> w: north = y up the print, east = x, centred on the grid
    w = np.column_stack([pts[:, 1] - grid["centre"][1], pts[:, 0] - grid["centre"][0]])
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    for tag in range(COLS * ROWS):
        b = (tag // COLS) * 4 * COLS + (tag % COLS) * 2
        kalibr = [b + 2 * COLS, b + 2 * COLS + 1, b + 1, b]  # TL, TR, BR, BL of the tag
        for k, p in enumerate(kalibr):
            np.testing.assert_allclose(pos[4 * tag + k], w[p], atol=1e-12)


def test_kalibrs_print_gives_every_tag_and_the_true_pose(grid: dict) -> None:
    ref, cam = grid["ref"], grid["cam"]
    res = track_frames(Frames(grid["images"]), cam, ref)
    tr = res.tracks
    pos = dict(zip(ref.feature_ids.tolist(), ref.pad_xy_m, strict=True))
    found = [np.unique(tr.feature_id[tr.frame == f] // 4).size for f in range(6)]
    # Kalibr needs 4 tags a frame; the AprilTag 3 decoder finds nearly all of these
    assert min(found) >= 4 and sum(found) >= 0.9 * 6 * COLS * ROWS, found
    for f in range(len(grid["images"])):
        m = tr.frame == f
        X = np.array([[*pos[int(i)], 0.0] for i in tr.feature_id[m]])
        R_c_w = grid["R"][f].T
        Xc = X @ R_c_w.T - R_c_w @ grid["P"][f]
        uv = Xc[:, :2] / Xc[:, 2:] * cam.fx + cam.K[:2, 2]
        err = np.column_stack([tr.u_px[m], tr.v_px[m]]) - uv
        assert np.abs(err).max() < 0.5, (f, np.abs(err).max())  # a tag's side is > 60 px
    est = estimate_tracks(tr, cam, res.reference)
    assert est.pose_ok.all()
    err = np.linalg.norm(est.p_w_b - grid["P"], axis=1)
    assert np.all(err < 0.01 * -grid["P"][:, 2]), err  # 1 % of the range


@pytest.mark.parametrize(
    ("edit", "field"),
    [(("tagSpacing: 0.3", "tagSpacing: 0.1"), "tagSpacing"),
     (("tagRows: 3", "tagRows: 0"), "tagRows"),
     (("tagSize: 0.08", "tagSize: big"), "tagSize")],
)  # fmt: skip
def test_a_bad_aprilgrid_names_its_key(tmp_path: Path, edit: tuple[str, str], field: str) -> None:
    from vislog.errors import ConfigError

    text = APRILGRID.replace(*edit)
    assert text != APRILGRID
    (tmp_path / "g.yaml").write_text(text)
    assert yaml.safe_load(text)["target_type"] == "aprilgrid"
    with pytest.raises(ConfigError, match=field):
        load_reference(tmp_path / "g.yaml")
