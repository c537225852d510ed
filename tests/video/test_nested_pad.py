"""The nested pad of ``vislog pad --nested``: one pad from 20 m down to 0.2 m.

Rendered from the pad's own PNG and reference YAML (``vislog pad`` as a user runs it). Far,
only the large tag is decoded (the nested ones are a fraction of a pixel a cell); near, the
large tag's corners are out of the image and the nested tags alone give the pose. Truth: the
rendering poses.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import Frames, camera_60deg, render
from _cli import CliRunner

from vislog.cli.main import app
from vislog.estimation.pipeline import estimate_tracks
from vislog.estimation.square_flip import LATERAL_STD_FRACTION
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import load_reference
from vislog.video.pipeline import track_frames

SIZE_M = 1.2
HEIGHTS = np.array([20.0, 16.0, 12.0, 8.0, 5.0, 3.0, 1.5, 0.8, 0.5, 0.3, 0.2])


@pytest.fixture(scope="module")
def descent(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("nested")
    res = CliRunner().invoke(
        app, ["pad", str(d / "pad.png"), "--nested", "--size-m", str(SIZE_M), "--dpi", "150"]
    )
    assert res.exit_code == 0, res.stderr
    ref = load_reference(d / "pad.yaml")
    tex = cv2.imread(str(d / "pad.png"), cv2.IMREAD_GRAYSCALE)
    cam = camera_60deg()
    rng = np.random.default_rng(2)
    centre = ref.board.centres_m[0]  # the tags' common centre
    P = np.array([[centre[0] + 0.02 * h, centre[1] + 0.01 * h, -h] for h in HEIGHTS])
    R = [matrix_from_euler_zyx(0.02, -0.03, 0.3 * i) @ R_B_C_DOWN for i in range(HEIGHTS.size)]
    images = [
        render(tex, SIZE_M, cam, p, r, rng, noise_grey=1.5) for p, r in zip(P, R, strict=True)
    ]
    return {"dir": d, "ref": ref, "cam": cam, "P": P, "images": images}


def test_far_only_the_large_tag_near_only_the_nested_ones(descent: dict) -> None:
    ref, cam = descent["ref"], descent["cam"]
    res = track_frames(Frames(descent["images"]), cam, ref)
    tr = res.tracks
    est = estimate_tracks(tr, cam, res.reference)
    far, near = HEIGHTS >= 12, HEIGHTS <= 0.3
    # one tag alone is one square (far, and at 0.2 m the innermost tag): its two poses are
    # chosen between by the documented rules (vislog.estimation.square_flip) where its corners
    # fix the pose, or the row says ambiguous_pose; every frame with more tags is ok
    square = est.n_features == 4
    assert square[far].all(), est.n_features
    assert set(est.pose_status[square].tolist()) <= {"ok", "ambiguous_pose"}, est.pose_status
    assert est.pose_ok[~square].all(), est.pose_status
    seen = [set((tr.feature_id[tr.frame == f] // 4).tolist()) for f in range(HEIGHTS.size)]
    assert all(s == {0} for s, k in zip(seen, far, strict=True) if k), seen
    assert all(0 not in s and s for s, k in zip(seen, near, strict=True) if k), seen
    # every tag serves somewhere between
    assert set().union(*seen) == {0, 1, 2}
    P = descent["P"]
    rng_true = np.linalg.norm(P, axis=1)
    # far, four corners of a tag 18-30 px wide (about 0.05 px each here) fix the range to about
    # 2 %, and the tilt (the lateral position) only where the tag is seen well off the normal:
    # an ok single square is within 4 LATERAL_STD_FRACTION (3 %) of the range laterally, the
    # bound of its precision rule (before it, 1.26 m off at 16 m with status ok)
    err = est.p_w_b - P
    lateral = np.hypot(err[:, 0], err[:, 1])
    ok_square = square & est.pose_ok
    assert np.all(lateral[ok_square] <= 4 * LATERAL_STD_FRACTION * rng_true[ok_square]), lateral
    rng_err = np.abs(np.linalg.norm(est.p_w_b, axis=1) - rng_true) / rng_true
    assert np.all(rng_err[far & est.pose_ok] < 0.02), rng_err
    # near, the nested tags fill the view: within 1 % of the height
    low = (HEIGHTS <= 5) & est.pose_ok
    assert np.all(np.linalg.norm(err[low], axis=1) < 0.01 * HEIGHTS[low]), err
    assert low.sum() >= 6


def test_vislog_estimate_takes_the_printed_pads_yaml(descent: dict, tmp_path: Path) -> None:
    """The frames as photos, ``vislog estimate DIR --reference pad.yaml`` as written."""
    from vislog.io.config.calibration import write_camera_yaml

    frames = tmp_path / "frames"
    frames.mkdir()
    low = np.flatnonzero(HEIGHTS <= 5)
    for k, f in enumerate(low):
        cv2.imwrite(str(frames / f"{k:03d}.png"), descent["images"][f])
    write_camera_yaml(tmp_path / "cam.yaml", descent["cam"])
    res = CliRunner().invoke(
        app,
        ["estimate", str(frames), "--fps", "10", "--calib", str(tmp_path / "cam.yaml"),
         "--reference", str(descent["dir"] / "pad.yaml"), "-o", "-"],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert len(rows) == low.size
    # the frames with two or more tags are ok; one tag alone (0.2 m) may be ambiguous_pose
    several = np.array([int(r["n_features"]) > 4 for r in rows])
    ok = np.array([r["pose_status"] == "ok" for r in rows])
    assert ok[several].all() and several.sum() >= low.size - 1, rows
    assert {r["pose_status"] for r in rows} <= {"ok", "ambiguous_pose"}
    est = np.array([[float(r[c] or "nan") for c in ("x_m", "y_m", "z_m")] for r in rows])
    err = np.linalg.norm(est - descent["P"][low], axis=1)
    assert np.all(err[ok] < 0.01 * HEIGHTS[low][ok]), err
