"""Rolling shutter on rendered video of a fast pass: the corrected poses against the uncorrected.

A 640x480 camera (480 rows, 30 us line delay: a 14.4 ms readout) passes 2.5 m over the printed
board pad at 5 m/s east, 60 frames/s; the renderer reads each row at its own time
(``CameraRenderer.render_frame``, ``line_delay_s``) and adds 2 grey levels of read noise. The
frames go through ``vislog estimate`` as photos (``--fps 60``) twice: with a calibration that
says the line delay and with one that does not. Truth: the rendering's camera pose at each
frame's stamp (row 0's time). The issue's bar: corrected RMS error <= 0.5x uncorrected.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest
from _board_scenes import camera_60deg
from _cli import CliRunner

from vislog.cli.main import app
from vislog.geometry.board import pad_layout
from vislog.geometry.frames import R_B_C_DOWN
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.config.reference import board_reference_yaml
from vislog.io.outputs.degradations import Degradations, constant_twist
from vislog.io.outputs.simulation import CameraRenderer, board_texture
from vislog.io.tables import read_table
from vislog.sim.pad import board_pad

H_M, V_MPS, FPS, TAU = 2.5, 5.0, 60.0, 30e-6


@pytest.fixture(scope="module")
def rs_pass(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    board = pad_layout("nested", 1.2, "DICT_4X4_50").board
    cam = camera_60deg()
    renderer = CameraRenderer(
        cam, board_pad(board), texture_px=2048, texture=board_texture(board, 2048)
    )
    rng = np.random.default_rng(11)
    t = np.arange(13) / FPS
    y = -0.5 + V_MPS * t  # 1 m east across the pad
    root = tmp_path_factory.mktemp("rs")
    (root / "frames").mkdir()
    deg = Degradations(line_delay_s=TAU, read_noise_dn=2.0)
    for i, yi in enumerate(y):
        pose = constant_twist(
            np.array([0.0, yi, -H_M]), R_B_C_DOWN, np.array([0.0, V_MPS, 0.0]), np.zeros(3)
        )
        cv2.imwrite(str(root / "frames" / f"f{i:02d}.png"), renderer.render_frame(pose, deg, rng))
    (root / "pad.yaml").write_text(board_reference_yaml(board))
    write_camera_yaml(root / "global.yaml", cam)
    write_camera_yaml(root / "rolling.yaml", dataclasses.replace(cam, line_delay_s=TAU))
    return {"root": root, "p": np.column_stack([np.zeros_like(y), y, np.full_like(y, -H_M)])}


def _position_errors(rs_pass: dict, calib: str) -> np.ndarray:
    root: Path = rs_pass["root"]  # type: ignore[assignment]
    out = root / f"est_{calib}.csv"
    res = CliRunner().invoke(
        app,
        ["estimate", str(root / "frames"), "--fps", str(FPS), "--calib", str(root / calib),
         "--reference", str(root / "pad.yaml"), "-o", str(out)],
    )  # fmt: skip
    assert res.exit_code == 0, res.stderr
    est = read_table(out)
    assert (est["pose_status"] == "ok").all()
    p = np.column_stack([est["x_m"], est["y_m"], est["z_m"]])
    return np.linalg.norm(p - rs_pass["p"], axis=1)


def test_corrected_error_is_at_most_half_the_uncorrected(rs_pass: dict) -> None:
    raw = _position_errors(rs_pass, "global.yaml")
    fixed = _position_errors(rs_pass, "rolling.yaml")
    rms_raw, rms_fixed = np.sqrt(np.mean(raw**2)), np.sqrt(np.mean(fixed**2))
    # uncorrected, the pose is about mid-readout's: 5 m/s x 7.2 ms = 3.6 cm behind, and skewed
    assert rms_raw > 0.02
    assert rms_fixed <= 0.5 * rms_raw, (rms_fixed, rms_raw)
