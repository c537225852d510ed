"""Camera calibration files -> :class:`vislog.geometry.camera.CameraModel`.

:func:`load_calibration` recognises, by content:

1. ROS ``camera_info`` YAML (``camera_calibration_parsers``): ``image_width, image_height,
   camera_matrix{rows,cols,data}, distortion_model, distortion_coefficients{data}``; the
   documented input format and what :func:`write_camera_yaml` writes.
2. OpenCV ``cv2.FileStorage`` YAML (``%YAML:1.0`` from OpenCV 4, ``%YAML 1.2`` from OpenCV 5)
   or XML, keys ``camera_matrix|cameraMatrix|K``, ``distortion_coefficients|distCoeffs|D``,
   ``image_width``, ``image_height``, optional ``distortion_model``. Without a model name, 4, 5
   coefficients mean ``plumb_bob`` and 8 ``rational_polynomial``.
3. Kalibr camchain YAML: ``cam0: {camera_model: pinhole, intrinsics: [fu, fv, pu, pv],
   distortion_model: radtan|equidistant, distortion_coeffs, resolution: [w, h]}``.
4. Foxglove ``CameraCalibration`` JSON (``K[9], D, distortion_model, width, height``); also any
   JSON/YAML mapping with the ROS 2 field names ``k, d, width, height``.

A file without a camera matrix, or with ``K[0] == 0`` (ROS/Foxglove: uncalibrated), is a
:class:`vislog.errors.ConfigError` naming the file.

**Rolling shutter.** Any of the formats may carry the line delay, seconds per image row
(:data:`LINE_DELAY_KEYS`): ``line_delay_s`` (vislog's key, in ROS/OpenCV YAML and XML;
:func:`write_camera_yaml` writes it when non-zero) or ``line_delay`` (what Kalibr's
``kalibr_calibrate_rs_cameras`` writes into ``cam0`` of a camchain). Without one the camera has a
global shutter; a value that is not a number in ``[0, 0.001)`` s is a ConfigError naming the key.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vislog.errors import ConfigError, printable
from vislog.geometry.camera import CameraModel
from vislog.io.atomic import atomic_output

__all__ = ["LINE_DELAY_KEYS", "load_calibration", "write_camera_yaml"]

#: Keys of the rolling shutter's line delay, s per row (module docstring), in lookup order.
LINE_DELAY_KEYS = ("line_delay_s", "line_delay")

_K_KEYS = ("camera_matrix", "cameraMatrix", "K", "k")
_D_KEYS = ("distortion_coefficients", "distCoeffs", "D", "d")


def _model_from_size(n: int) -> str:
    return {0: "none", 4: "plumb_bob", 5: "plumb_bob", 8: "rational_polynomial"}.get(n, "plumb_bob")


def _build(
    path: Path,
    fmt: str,
    K: Any,
    D: Any,
    model: str | None,
    width: Any,
    height: Any,
    line_delay: Any = None,
) -> CameraModel:
    try:
        K_arr = np.asarray(K, dtype=np.float64).ravel()
        D_arr = np.zeros(0) if D is None else np.asarray(D, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ConfigError(f"calibration {path} ({fmt}): K and D must be lists of numbers") from None
    if K_arr.size != 9:
        raise ConfigError(
            f"calibration {path} ({fmt}): the camera matrix has {K_arr.size} values, expected 9 "
            "(3x3, row-major)"
        )
    if K_arr[0] == 0:
        raise ConfigError(
            f"calibration {path} ({fmt}): K[0] == 0 marks an uncalibrated camera; calibrate it "
            "first (e.g. with ROS camera_calibration or OpenCV calibrateCamera)"
        )
    if model is None or not str(model).strip():
        model = _model_from_size(D_arr.size)
    try:
        w = int(width) if width is not None else 0
        h = int(height) if height is not None else 0
    except (TypeError, ValueError) as err:
        raise ConfigError(f"calibration {path} ({fmt}): {err}") from None
    delay = _line_delay(path, fmt, line_delay)
    try:
        return CameraModel(
            K=K_arr.reshape(3, 3), D=D_arr, model=str(model), width=w, height=h,
            line_delay_s=delay,
        )  # fmt: skip
    except (TypeError, ValueError) as err:
        raise ConfigError(f"calibration {path} ({fmt}): {err}") from None


def _line_delay(path: Path, fmt: str, value: Any) -> float:
    """The rolling shutter's line delay (s per row; :data:`LINE_DELAY_KEYS`), 0 without one."""
    if value is None:
        return 0.0
    try:
        delay = float(value)
    except (TypeError, ValueError):
        delay = float("nan")
    if isinstance(value, bool) or not (np.isfinite(delay) and 0.0 <= delay < 1e-3):
        raise ConfigError(
            f"calibration {path} ({fmt}): line_delay_s {value!r} is not a line delay in "
            "seconds per row (0 <= value < 0.001, e.g. 3.0e-05 for 30 us); fix the key"
        )
    return delay


def _first(d: Mapping[str, Any], keys: tuple[str, ...]) -> Any:
    for k in keys:
        if k in d:
            return d[k]
    return None


def _ros_matrix(value: Any) -> Any:
    """``{rows, cols, data}`` (ROS) or a plain list."""
    if isinstance(value, Mapping):
        return value.get("data")
    return value


def _from_mapping(path: Path, d: Mapping[str, Any]) -> CameraModel:
    if "cam0" in d:
        return _from_kalibr(path, d["cam0"])
    K = _first(d, _K_KEYS)
    if K is None:
        raise ConfigError(
            f"calibration {path}: no camera matrix found (looked for camera_matrix, cameraMatrix, "
            f"K, k and a Kalibr cam0); found keys: {', '.join(map(str, d)) or '(none)'}"
        )
    fmt = "ROS camera_info YAML" if "camera_matrix" in d else "calibration mapping"
    D = _ros_matrix(_first(d, _D_KEYS))
    model = d.get("distortion_model")
    if model is None and "camera_matrix" in d:
        model = "plumb_bob"  # camera_calibration_parsers' default
    width = d.get("image_width", d.get("width"))
    height = d.get("image_height", d.get("height"))
    delay = _first(d, LINE_DELAY_KEYS)
    return _build(path, fmt, _ros_matrix(K), D, model, width, height, delay)


def _from_kalibr(path: Path, cam: Any) -> CameraModel:
    fmt = "Kalibr camchain"
    if not isinstance(cam, Mapping):
        raise ConfigError(f"calibration {path} ({fmt}): cam0 must be a mapping")
    cm = str(cam.get("camera_model", "pinhole"))
    if cm != "pinhole":
        raise ConfigError(
            f"calibration {path} ({fmt}): camera_model {cm!r} is not supported; only pinhole "
            "(with radtan or equidistant distortion)"
        )
    intr = cam.get("intrinsics")
    if not isinstance(intr, list | tuple) or len(intr) != 4:
        raise ConfigError(f"calibration {path} ({fmt}): cam0.intrinsics must be [fu, fv, pu, pv]")
    fu, fv, pu, pv = (float(x) for x in intr)
    K = [[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]]
    res = cam.get("resolution") or [0, 0]
    if not isinstance(res, list | tuple) or len(res) != 2:
        raise ConfigError(f"calibration {path} ({fmt}): cam0.resolution must be [width, height]")
    return _build(
        path, fmt, K, cam.get("distortion_coeffs"), cam.get("distortion_model"), res[0], res[1],
        _first(cam, LINE_DELAY_KEYS),
    )  # fmt: skip


def _fs_values(node: Any) -> list[float] | None:
    """Numbers of a FileStorage node: an opencv-matrix, a sequence or a ROS ``{data: [...]}``."""
    if node is None or node.isNone():
        return None
    mat = node.mat()
    if mat is not None:
        return [float(x) for x in np.asarray(mat, dtype=np.float64).ravel()]
    if node.isSeq():
        return [node.at(i).real() for i in range(node.size())]
    if node.isMap():
        return _fs_values(node.getNode("data"))
    if node.isReal() or node.isInt():
        return [node.real()]
    return None


def _from_filestorage(path: Path) -> CameraModel:
    import cv2

    fmt = "OpenCV FileStorage"
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as err:  # OpenCV 5 raises SystemError on some bad YAML
        first = str(err).strip().splitlines()[-1] if str(err).strip() else "parse error"
        raise ConfigError(f"calibration {path} ({fmt}) cannot be parsed: {first}") from None
    try:
        if not fs.isOpened():
            raise ConfigError(f"calibration {path} ({fmt}) cannot be opened")
        K = None
        for key in _K_KEYS:
            K = _fs_values(fs.getNode(key))
            if K is not None:
                break
        if K is None:
            keys = list(fs.root().keys())
            raise ConfigError(
                f"calibration {path} ({fmt}): no camera matrix (camera_matrix, cameraMatrix or K); "
                f"found keys: {', '.join(keys) or '(none)'}"
            )
        D = None
        for key in _D_KEYS:
            D = _fs_values(fs.getNode(key))
            if D is not None:
                break
        model_node = fs.getNode("distortion_model")
        model = None if model_node.isNone() else model_node.string()
        w = fs.getNode("image_width")
        h = fs.getNode("image_height")
        width = None if w.isNone() else int(w.real())
        height = None if h.isNone() else int(h.real())
        delay = None
        for key in LINE_DELAY_KEYS:
            node = fs.getNode(key)
            if not node.isNone():
                delay = node.real() if node.isReal() or node.isInt() else node.string()
                break
    except (cv2.error, SystemError, ValueError, OverflowError) as err:  # a damaged node
        first = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        raise ConfigError(
            f"calibration {path} ({fmt}) has a malformed value: {printable(first)}; "
            "check the camera_matrix and distortion_coefficients nodes"
        ) from None
    finally:
        fs.release()
    return _build(path, fmt, K, D, model, width, height, delay)


def load_calibration(path: str | os.PathLike[str]) -> CameraModel:
    """Load a camera calibration, detecting the format from the content.

    Parameters
    ----------
    path : str or PathLike
        ROS camera_info YAML, OpenCV FileStorage YAML/XML, Kalibr camchain YAML or Foxglove
        CameraCalibration JSON (module docstring).

    Returns
    -------
    CameraModel
        ``K`` (3, 3) in px, ``D`` in OpenCV order, ``model`` in vislog's names
        (``radtan -> plumb_bob``, ``kannala_brandt -> equidistant``), image size (0 if absent).

    Raises
    ------
    ConfigError
        Missing/unreadable file, no camera matrix, ``K[0] == 0``, unsupported model.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"calibration file {p} does not exist; check the path")
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"cannot read calibration file {p}: {err.strerror}") from None
    if not raw.strip():
        raise ConfigError(f"calibration file {p} is empty")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"calibration file {p} is not a text (YAML/XML/JSON) file") from None
    head = text.lstrip()
    if head.startswith("{"):
        import orjson

        try:
            doc = orjson.loads(raw)
        except orjson.JSONDecodeError as err:
            raise ConfigError(f"calibration {p} is not valid JSON: {err}") from None
        if not isinstance(doc, Mapping):
            raise ConfigError(f"calibration {p}: expected a JSON object")
        return _checked(p, doc)
    if head.startswith(("%YAML", "<?xml", "<opencv_storage")) or "!!opencv-matrix" in text:
        return _from_filestorage(p)
    import yaml

    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError:
        # Possibly a FileStorage file without a %YAML directive.
        return _from_filestorage(p)
    if not isinstance(doc, Mapping):
        raise ConfigError(
            f"calibration file {p} is not a mapping of keys; expected ROS camera_info YAML, "
            "OpenCV FileStorage, Kalibr camchain or Foxglove CameraCalibration JSON"
        )
    return _checked(p, doc)


def _checked(path: Path, doc: Mapping[str, Any]) -> CameraModel:
    """:func:`_from_mapping`, with a value of the wrong type anywhere (a damaged or hand-edited
    file: a string where a number belongs, a nested list) as one :class:`ConfigError`."""
    try:
        return _from_mapping(path, doc)
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as err:
        raise ConfigError(
            f"calibration {path} has a malformed value ({printable(str(err)) or type(err).__name__}); "
            "check it against the ROS camera_info, OpenCV, Kalibr or Foxglove format"
        ) from None


def _flow(values: Any) -> str:
    return "[" + ", ".join(repr(float(x)) for x in np.asarray(values).ravel()) + "]"


def write_camera_yaml(path: str | os.PathLike[str], camera: CameraModel) -> None:
    """Write ``camera`` as ROS camera_info YAML (atomically; floats round-trip exactly).

    A camera without distortion (``model == "none"``) is written as ``plumb_bob`` with five
    zero coefficients, which ROS tools understand and which projects identically.
    """
    model = camera.model
    D = camera.D
    if model == "none":
        model, D = "plumb_bob", np.zeros(5)
    P = np.zeros((3, 4))
    P[:, :3] = camera.K
    text = (
        f"image_width: {int(camera.width)}\n"
        f"image_height: {int(camera.height)}\n"
        "camera_name: vislog\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        f"  data: {_flow(camera.K)}\n"
        f"distortion_model: {model}\n"
        f"distortion_coefficients:\n  rows: 1\n  cols: {D.size}\n  data: {_flow(D)}\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n"
        f"  data: {_flow(np.eye(3))}\n"
        "projection_matrix:\n  rows: 3\n  cols: 4\n"
        f"  data: {_flow(P)}\n"
    )
    if camera.line_delay_s:
        text += f"line_delay_s: {camera.line_delay_s!r}\n"
    with atomic_output(path, binary=False) as fh:
        fh.write(text)
