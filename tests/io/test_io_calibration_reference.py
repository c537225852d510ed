"""Calibration files (ROS, OpenCV FileStorage YAML/XML, Kalibr, Foxglove) and reference.yaml."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from _io_fixtures import make_reference

from vislog.errors import ConfigError
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_quat_wxyz, rot_z
from vislog.io.config.calibration import load_calibration, write_camera_yaml
from vislog.io.config.reference import load_reference, write_reference_yaml

K = np.array([[612.5, 0.0, 318.25], [0.0, 611.0, 241.75], [0.0, 0.0, 1.0]])
D5 = np.array([-0.21, 0.07, 0.0012, -0.0008, -0.011])


def _same_camera(a: CameraModel, b: CameraModel) -> None:
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_array_equal(a.D, b.D)
    assert (a.model, a.width, a.height) == (b.model, b.width, b.height)


@pytest.mark.parametrize("ext", ["yaml", "xml"])
@pytest.mark.parametrize(
    ("k_key", "d_key"),
    [("camera_matrix", "distortion_coefficients"), ("cameraMatrix", "distCoeffs"), ("K", "D")],
)
def test_opencv_filestorage(tmp_path: Path, ext: str, k_key: str, d_key: str) -> None:
    path = tmp_path / f"cam.{ext}"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write(k_key, K)
    fs.write(d_key, D5.reshape(1, 5))
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    cam = load_calibration(path)
    _same_camera(cam, CameraModel(K=K, D=D5, model="plumb_bob", width=640, height=480))


def test_opencv_yaml_1_0_header_and_model_name(tmp_path: Path) -> None:
    # OpenCV 4 writes "%YAML:1.0" (OpenCV 5 writes "%YAML 1.2"); both must load.
    text = (
        "%YAML:1.0\n---\nimage_width: 800\nimage_height: 600\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        f"   data: [ {', '.join(repr(float(x)) for x in K.ravel())} ]\n"
        "distortion_model: equidistant\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n"
        "   data: [ 0.1, -0.02, 0.003, -0.0004 ]\n"
    )
    (tmp_path / "c.yaml").write_text(text)
    cam = load_calibration(tmp_path / "c.yaml")
    _same_camera(
        cam,
        CameraModel(
            K=K, D=[0.1, -0.02, 0.003, -0.0004], model="equidistant", width=800, height=600
        ),
    )


def test_opencv_distortion_matches_cv2_projection(tmp_path: Path) -> None:
    """The coefficients keep OpenCV's order: vislog's projection equals cv2.projectPoints."""
    path = tmp_path / "cam.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", D5.reshape(1, 5))
    fs.release()
    cam = load_calibration(path)
    X = np.random.default_rng(0).uniform([-0.5, -0.4, 1.5], [0.5, 0.4, 3.0], (30, 3))
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, D5)
    np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-9)


def test_ros_camera_info_yaml(tmp_path: Path) -> None:
    text = (
        "image_width: 640\nimage_height: 480\ncamera_name: down_cam\n"
        f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: {K.ravel().tolist()}\n"
        "distortion_model: plumb_bob\n"
        f"distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: {D5.tolist()}\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
        "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [612.5, 0, 318.25, 0, 0, 611, 241.75, 0, 0, 0, 1, 0]\n"
    )
    (tmp_path / "ros.yaml").write_text(text)
    _same_camera(
        load_calibration(tmp_path / "ros.yaml"),
        CameraModel(K=K, D=D5, model="plumb_bob", width=640, height=480),
    )


@pytest.mark.parametrize(
    ("model", "coeffs", "expect"),
    [
        ("radtan", [-0.28, 0.07, 0.0002, 0.00002], "plumb_bob"),
        ("equidistant", [0.01, -0.003, 0.0007, -0.0001], "equidistant"),
    ],
)
def test_kalibr_camchain(tmp_path: Path, model: str, coeffs: list[float], expect: str) -> None:
    text = (
        "cam0:\n  T_cam_imu:\n  - [1, 0, 0, 0]\n  - [0, 1, 0, 0]\n  - [0, 0, 1, 0]\n  - [0, 0, 0, 1]\n"
        "  camera_model: pinhole\n"
        f"  distortion_coeffs: {coeffs}\n  distortion_model: {model}\n"
        "  intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
        "  resolution: [752, 480]\n  rostopic: /cam0/image_raw\n"
    )
    (tmp_path / "camchain.yaml").write_text(text)
    cam = load_calibration(tmp_path / "camchain.yaml")
    Kk = np.array([[458.654, 0, 367.215], [0, 457.296, 248.375], [0, 0, 1]])
    _same_camera(cam, CameraModel(K=Kk, D=coeffs, model=expect, width=752, height=480))


def test_foxglove_json(tmp_path: Path) -> None:
    doc = {
        "timestamp": {"sec": 0, "nsec": 0},
        "frame_id": "cam",
        "width": 640,
        "height": 480,
        "distortion_model": "kannala_brandt",
        "D": [0.1, 0.01, 0.001, 0.0001],
        "K": K.ravel().tolist(),
        "R": np.eye(3).ravel().tolist(),
        "P": np.c_[K, np.zeros(3)].ravel().tolist(),
    }
    (tmp_path / "c.json").write_text(json.dumps(doc))
    cam = load_calibration(tmp_path / "c.json")
    _same_camera(cam, CameraModel(K=K, D=doc["D"], model="equidistant", width=640, height=480))


@pytest.mark.parametrize("model", ["plumb_bob", "rational_polynomial", "equidistant"])
def test_write_camera_yaml_round_trip(tmp_path: Path, model: str) -> None:
    n = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}[model]
    D = np.random.default_rng(n).normal(0, 0.1, n)
    cam = CameraModel(K=K, D=D, model=model, width=1280, height=720)
    write_camera_yaml(tmp_path / "c.yaml", cam)
    _same_camera(load_calibration(tmp_path / "c.yaml"), cam)
    # The ROS file is also readable by OpenCV (an independent parser).
    fs = cv2.FileStorage(str(tmp_path / "c.yaml"), cv2.FILE_STORAGE_READ)
    assert fs.getNode("image_width").real() == 1280
    fs.release()


def test_write_camera_without_distortion_projects_identically(tmp_path: Path) -> None:
    cam = CameraModel.pinhole(500.0, 640, 480)
    write_camera_yaml(tmp_path / "c.yaml", cam)
    back = load_calibration(tmp_path / "c.yaml")
    np.testing.assert_array_equal(back.K, cam.K)
    X = np.array([[0.3, -0.2, 2.0], [-1.0, 0.5, 3.0]])
    np.testing.assert_array_equal(back.project(X), cam.project(X))


def test_calibration_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_calibration(tmp_path / "missing.yaml")
    (tmp_path / "empty.yaml").write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_calibration(tmp_path / "empty.yaml")
    (tmp_path / "nok.yaml").write_text("image_width: 640\nfoo: 1\n")
    with pytest.raises(
        ConfigError, match=r"nok.yaml: no camera matrix .*found keys: image_width, foo"
    ):
        load_calibration(tmp_path / "nok.yaml")
    (tmp_path / "unc.json").write_text(json.dumps({"K": [0] * 9, "D": []}))
    with pytest.raises(ConfigError, match=r"unc.json.*K\[0\] == 0 marks an uncalibrated camera"):
        load_calibration(tmp_path / "unc.json")
    (tmp_path / "omni.yaml").write_text("cam0:\n  camera_model: omni\n  intrinsics: [1, 2, 3, 4]\n")
    with pytest.raises(ConfigError, match="camera_model 'omni' is not supported"):
        load_calibration(tmp_path / "omni.yaml")
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="not a text"):
        load_calibration(tmp_path / "bin.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="not a mapping"):
        load_calibration(tmp_path / "list.yaml")
    fs = cv2.FileStorage(str(tmp_path / "cv.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("something_else", K)
    fs.release()
    with pytest.raises(ConfigError, match=r"cv.yaml \(OpenCV FileStorage\): no camera matrix"):
        load_calibration(tmp_path / "cv.yaml")


# ------------------------------------------------------------------------------ reference


def test_reference_minimal_defaults(tmp_path: Path) -> None:
    (tmp_path / "ref.yaml").write_text(
        "distance_m: 2.0\nfeatures:\n  - {id: 0, u_px: 320.4, v_px: 198.2}\n"
        "  - {id: 5, u_px: 100.0, v_px: 50.5}\n"
    )
    ref = load_reference(tmp_path / "ref.yaml")
    assert ref.distance_m == 2.0
    np.testing.assert_array_equal(ref.normal_c0, [0, 0, 1])
    assert ref.feature_ids.tolist() == [0, 5]
    np.testing.assert_array_equal(ref.uv_px, [[320.4, 198.2], [100.0, 50.5]])
    np.testing.assert_array_equal(ref.R_b_c, R_B_C_DOWN)
    np.testing.assert_array_equal(ref.R_w_c0, R_B_C_DOWN)  # conventions: R_w_c0 = R_b_c
    np.testing.assert_array_equal(ref.p_w_c0, [0, 0, -2.0])  # conventions: (0, 0, -d0)
    assert ref.image_path is None


def test_reference_every_optional_key(tmp_path: Path) -> None:
    sub = tmp_path / "pad"
    sub.mkdir()
    q = np.array([np.cos(0.2), 0.0, 0.0, np.sin(0.2)])  # yaw 0.4 rad
    (sub / "ref.yaml").write_text(
        "distance_m: 3.5\nnormal_c0: [0.0, 0.1, 0.995]\nfeatures: []\nimage: img/pad.png\n"
        "p_w_c0_m: [0.5, -0.25, -3.4]\n"
        f"q_w_c0: {q.tolist()}\n"
        "camera_mount: {q_b_c: [1, 0, 0, 0], p_b_c_m: [0.1, 0.0, 0.05]}\n"
    )
    ref = load_reference(sub / "ref.yaml")
    np.testing.assert_allclose(ref.R_w_c0, rot_z(0.4), atol=1e-15)
    np.testing.assert_array_equal(ref.R_b_c, np.eye(3))
    np.testing.assert_array_equal(ref.p_b_c, [0.1, 0.0, 0.05])
    np.testing.assert_array_equal(ref.p_w_c0, [0.5, -0.25, -3.4])
    np.testing.assert_allclose(ref.normal_c0, np.array([0, 0.1, 0.995]) / np.hypot(0.1, 0.995))
    assert ref.image_path == str(sub / "img" / "pad.png")  # relative to the YAML file


@pytest.mark.parametrize(("mount", "R"), [("down", R_B_C_DOWN), ("paper", np.eye(3))])
def test_reference_mount_shorthand(tmp_path: Path, mount: str, R: np.ndarray) -> None:
    (tmp_path / "r.yaml").write_text(f"distance_m: 1.0\nmount: {mount}\n")
    ref = load_reference(tmp_path / "r.yaml")
    np.testing.assert_array_equal(ref.R_b_c, R)
    np.testing.assert_array_equal(ref.R_w_c0, R)


def test_reference_rotation_matrix_keys(tmp_path: Path) -> None:
    R = matrix_from_quat_wxyz([0.9, 0.1, -0.2, 0.3])
    (tmp_path / "r.yaml").write_text(
        f"distance_m: 1.0\nR_w_c0: {R.tolist()}\ncamera_mount:\n  R_b_c: {R.T.tolist()}\n"
    )
    ref = load_reference(tmp_path / "r.yaml")
    np.testing.assert_array_equal(ref.R_w_c0, R)
    np.testing.assert_array_equal(ref.R_b_c, R.T)


def test_reference_write_load_equality(tmp_path: Path) -> None:
    ref = make_reference(np.random.default_rng(7), 9)
    img = tmp_path / "images" / "pad_reference.png"
    img.parent.mkdir()
    img.write_bytes(b"png")
    ref = dataclasses.replace(ref, image_path=str(img))
    out = tmp_path / "cfg" / "reference.yaml"
    out.parent.mkdir()
    write_reference_yaml(out, ref)
    back = load_reference(out)
    for k in ("feature_ids", "uv_px", "R_w_c0", "p_w_c0", "R_b_c", "p_b_c"):
        np.testing.assert_array_equal(getattr(back, k), getattr(ref, k), err_msg=k)
    assert back.distance_m == ref.distance_m
    np.testing.assert_allclose(back.normal_c0, ref.normal_c0, rtol=0, atol=1e-16)
    assert Path(back.image_path or "").resolve() == img.resolve()
    assert 'image: "../images/pad_reference.png"' in out.read_text()


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("normal_c0: [0, 0, 1]\n", "missing key distance_m"),
        ("distance_m: -1\n", "distance_m must be a positive number"),
        ("distance_m: 1\ndistance: 2\n", "unknown key 'distance'"),
        ("distance_m: 1\nnormal_c0: [0, 1]\n", "normal_c0 must be a list of 3 finite numbers"),
        (
            "distance_m: 1\nfeatures:\n  - {id: 0, u_px: 1}\n",
            r"features\[0\] must have keys id, u_px, v_px",
        ),
        (
            "distance_m: 1\nfeatures:\n  - {id: 0, u_px: 1, v_px: 2}\n  - {id: 0, u_px: 3, v_px: 4}\n",
            "id 0 appears more than once",
        ),
        ("distance_m: 1\nfeatures:\n  - {id: a, u_px: 1, v_px: 2}\n", "integer id"),
        (
            "distance_m: 1\nR_w_c0: [[1, 0, 0], [0, 1, 0], [0, 0, 2]]\n",
            "R_w_c0 is not a rotation matrix",
        ),
        ("distance_m: 1\nR_w_c0: [[1, 0, 0], [0, 1, 0]]\n", "R_w_c0 must be 3 rows of 3 numbers"),
        ("distance_m: 1\nq_w_c0: [0, 0, 0, 0]\n", "q_w_c0 must be a non-zero"),
        (
            "distance_m: 1\nR_w_c0: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nq_w_c0: [1, 0, 0, 0]\n",
            "either R_w_c0 or q_w_c0",
        ),
        ("distance_m: 1\nmount: sideways\n", "mount must be 'down' or 'paper'"),
        ("distance_m: 1\ncamera_mount: {p_b_c: [0, 0, 0]}\n", "camera_mount: unknown key 'p_b_c'"),
        (
            "distance_m: 1\ncamera_mount: {p_b_c_m: [0, 0]}\n",
            "camera_mount.p_b_c_m must be a list of 3",
        ),
        ("distance_m: 1\np_w_c0_m: [0, 0, x]\n", "p_w_c0_m must be a list of 3"),
        ("distance_m: [1\n", "not valid YAML at line"),
        ("- 1\n", "must be a YAML mapping"),
    ],
)
def test_reference_errors_name_the_key(tmp_path: Path, text: str, pattern: str) -> None:
    (tmp_path / "r.yaml").write_text(text)
    with pytest.raises(ConfigError, match=pattern):
        load_reference(tmp_path / "r.yaml")


def test_reference_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_reference(tmp_path / "nope.yaml")
