"""The rolling shutter's line delay in calibration files (vislog.io.config.calibration).

Files as their own tools write them: ROS camera_info YAML by hand (its layout), OpenCV
FileStorage by ``cv2.FileStorage`` itself, a Kalibr camchain with the ``line_delay`` key that
``kalibr_calibrate_rs_cameras`` adds to ``cam0``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from vislog.errors import ConfigError
from vislog.geometry.camera import CameraModel
from vislog.io.config.calibration import load_calibration, write_camera_yaml

ROS = """image_width: 640
image_height: 480
camera_name: cam
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
"""

KALIBR = """cam0:
  camera_model: pinhole
  intrinsics: [458.654, 457.296, 367.215, 248.375]
  distortion_model: radtan
  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
  line_delay: 2.947e-05
"""


def test_ros_yaml_kalibr_and_filestorage_carry_it(tmp_path: Path) -> None:
    (tmp_path / "ros.yaml").write_text(ROS + "line_delay_s: 3.0e-05\n")
    assert load_calibration(tmp_path / "ros.yaml").line_delay_s == 3.0e-05
    (tmp_path / "plain.yaml").write_text(ROS)
    assert load_calibration(tmp_path / "plain.yaml").line_delay_s == 0.0  # a global shutter
    (tmp_path / "camchain.yaml").write_text(KALIBR)
    cam = load_calibration(tmp_path / "camchain.yaml")
    assert cam.line_delay_s == 2.947e-05 and cam.width == 752
    for suffix in (".yaml", ".xml"):
        path = tmp_path / f"opencv{suffix}"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("camera_matrix", np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]]))
        fs.write("distortion_coefficients", np.zeros((1, 5)))
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("line_delay_s", 1.5e-05)
        fs.release()
        assert load_calibration(path).line_delay_s == 1.5e-05


def test_written_and_read_back(tmp_path: Path) -> None:
    cam = CameraModel(K=[[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]], width=640, height=480,
                      line_delay_s=3.3e-05)  # fmt: skip
    write_camera_yaml(tmp_path / "cam.yaml", cam)
    assert load_calibration(tmp_path / "cam.yaml").line_delay_s == 3.3e-05
    write_camera_yaml(tmp_path / "gs.yaml", CameraModel(K=cam.K, width=640, height=480))
    assert "line_delay" not in (tmp_path / "gs.yaml").read_text()


@pytest.mark.parametrize("value", ["30", "-1.0e-05", "fast", "true"])
def test_a_bad_line_delay_is_one_line_naming_the_key(tmp_path: Path, value: str) -> None:
    (tmp_path / "bad.yaml").write_text(ROS + f"line_delay_s: {value}\n")
    with pytest.raises(ConfigError, match=r"line_delay_s .* seconds per row"):
        load_calibration(tmp_path / "bad.yaml")
