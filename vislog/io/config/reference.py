"""Reference-image description (``reference.yaml``) -> :class:`vislog.data.Reference`.

Format (``docs/log-format.md``)::

    distance_m: 2.0              # d0: distance of the reference camera c0 to the pad plane, m
    normal_c0: [0.0, 0.0, 1.0]   # unit pad normal in c0, camera toward pad (default)
    features:                    # pixel position of each feature in the reference image
      - {id: 0, u_px: 320.4, v_px: 198.2}
    image: pad_reference.png     # optional; relative to this file
    p_w_c0_m: [0.0, 0.0, -2.0]   # optional; position of c0 in the pad frame w (NED), m
    R_w_c0: [[...], [...], [...]]  # optional (rows), or q_w_c0: [qw, qx, qy, qz]
    camera_mount:                # optional: R_b_c (rows) or q_b_c (wxyz), p_b_c_m
      R_b_c: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
      p_b_c_m: [0.0, 0.0, 0.0]
    mount: down                  # optional shorthand instead of camera_mount: down | paper

Defaults follow the project conventions: ``R_b_c = R_B_C_DOWN``, ``R_w_c0 = R_b_c`` (body level,
yaw 0) and ``p_w_c0 = (0, 0, -d0)``.

Instead of ``features`` (pixels of a stored image) a reference may give the pad's geometry, one of::

    pad_points:                  # metric points on the pad plane z = 0 of w (NED), >= 4
      - {id: 0, x_m: 0.75, y_m: -0.5}
    board:                       # fiducial markers (vislog.geometry.board's layout convention)
      dictionary: DICT_APRILTAG_36h11   # or family: tagStandard41h12 (AprilTag 3)
      size_m: 1.0                # optional: side of the square pad; default the markers' bounds
      markers:
        - {id: 0, x_m: 0.0, y_m: 0.0, size_m: 0.5}   # centre (north, east) and black-square side
    gridboard:                   # OpenCV's aruco GridBoard (gridboard_board), as a board
      {dictionary: DICT_6X6_250, markers_x: 5, markers_y: 7, marker_length_m: 0.04,
       separation_m: 0.01}
    apriltag:                    # a grid of AprilTag 3 tags (apriltag_board), as a board
      {family: tagStandard41h12, tags_x: 4, tags_y: 3, tag_size_m: 0.05, spacing_m: 0.02}
    charuco:                     # OpenCV's CharucoBoard (vislog.geometry.board.Charuco)
      {squares_x: 5, squares_y: 7, square_m: 0.04, marker_m: 0.02, dictionary: DICT_6X6_250}
    chessboard:                  # OpenCV's chessboard (vislog.geometry.board.Chessboard)
      cols: 9                    # inner corners per row, and per column; corner (r, c) is
      rows: 6                    # feature r * cols + c (OpenCV's order)
      square_m: 0.025
    circlegrid:                  # OpenCV's findCirclesGrid target (vislog.geometry.circlegrid)
      {cols: 4, rows: 11, spacing_m: 0.02, asymmetric: true}

``c0`` is then placed by :func:`vislog.geometry.board.place_c0` (unless ``R_w_c0``/``p_w_c0_m``
are given, which must agree with ``normal_c0``/``distance_m``) and the reference points ``x0``
are the projections of the pad points (``Reference.xy_c0``); marker corner ``c`` of marker ``id``
is feature ``4 id + c``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vislog.data import Reference
from vislog.errors import ConfigError
from vislog.geometry.board import (
    Board,
    Charuco,
    Chessboard,
    CustomDictionary,
    Family,
    is_apriltag3,
    place_c0,
    project_pad_points,
)
from vislog.geometry.frames import N_W_LEVEL, R_B_C_DOWN, R_B_C_PAPER
from vislog.geometry.so3 import matrix_from_quat_wxyz
from vislog.io.atomic import atomic_output
from vislog.io.config.targets import (
    apriltag_target,
    charuco_target,
    chessboard_target,
    circlegrid_target,
    dictionary_value,
    family_value,
    gridboard_board,
    gridboard_target,
    kalibr_target,
)
from vislog.io.config.targets import integer_value as _integer
from vislog.io.config.targets import number_value as _number

__all__ = [
    "KNOWN_KEYS",
    "board_reference_yaml",
    "charuco_reference_yaml",
    "chessboard_reference_yaml",
    "gridboard_board",
    "load_reference",
    "reference_from_mapping",
    "write_reference_yaml",
]

KNOWN_KEYS = (
    "distance_m",
    "normal_c0",
    "features",
    "image",
    "p_w_c0_m",
    "R_w_c0",
    "q_w_c0",
    "camera_mount",
    "mount",
    "pad_points",
    "board",
    "gridboard",
    "chessboard",
    "charuco",
    "apriltag",
    "circlegrid",
)
_GEOMETRY_KEYS = (
    "pad_points", "board", "gridboard", "apriltag", "chessboard", "charuco", "circlegrid",
)  # fmt: skip
_MIN_POINTS = 4
_MOUNTS = {"down": R_B_C_DOWN, "paper": R_B_C_PAPER}


def _vector(where: str, key: str, value: Any, n: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"reference {where}: {key} must be a list of {n} finite numbers")
    return arr


def _rotation(where: str, key_R: str, key_q: str, d: Mapping[str, Any]) -> np.ndarray | None:
    if key_R in d and key_q in d:
        raise ConfigError(f"reference {where}: give either {key_R} or {key_q}, not both")
    if key_R in d:
        try:
            R = np.asarray(d[key_R], dtype=np.float64)
        except (TypeError, ValueError):
            R = np.zeros(0)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ConfigError(f"reference {where}: {key_R} must be 3 rows of 3 numbers")
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ConfigError(f"reference {where}: {key_R} is not a rotation matrix")
        return R
    if key_q in d:
        q = _vector(where, key_q, d[key_q], 4)
        if np.linalg.norm(q) < 1e-9:
            raise ConfigError(f"reference {where}: {key_q} must be a non-zero [qw, qx, qy, qz]")
        return matrix_from_quat_wxyz(q)
    return None


def _features(where: str, doc: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``features`` as ids ``(M,)`` and pixels ``(M, 2)``."""
    feats = doc.get("features", [])
    if feats is None:
        feats = []
    if not isinstance(feats, list):
        raise ConfigError(f"reference {where}: features must be a list of {{id, u_px, v_px}}")
    ids = np.zeros(len(feats), dtype=np.int64)
    uv = np.zeros((len(feats), 2))
    for i, f in enumerate(feats):
        if not isinstance(f, Mapping) or not {"id", "u_px", "v_px"} <= set(f):
            raise ConfigError(f"reference {where}: features[{i}] must have keys id, u_px, v_px")
        try:
            fid = f["id"]
            if isinstance(fid, bool) or float(fid) != int(fid):
                raise ValueError
            ids[i] = int(fid)
            uv[i] = (float(f["u_px"]), float(f["v_px"]))
        except (TypeError, ValueError):
            raise ConfigError(
                f"reference {where}: features[{i}] needs an integer id and numeric u_px, v_px"
            ) from None
        if not np.all(np.isfinite(uv[i])):
            raise ConfigError(f"reference {where}: features[{i}] has a non-finite u_px/v_px")
    uniq, counts = np.unique(ids, return_counts=True)
    if np.any(counts > 1):
        raise ConfigError(
            f"reference {where}: features: id {int(uniq[counts > 1][0])} appears more than once"
        )
    return ids, uv


def _entries(where: str, key: str, value: Any, keys: tuple[str, ...]) -> list[Mapping[str, Any]]:
    shape = "{" + ", ".join(keys) + "}"
    if not isinstance(value, list):
        raise ConfigError(f"reference {where}: {key} must be a list of {shape}")
    for i, e in enumerate(value):
        if not isinstance(e, Mapping) or set(e) != set(keys):
            raise ConfigError(f"reference {where}: {key}[{i}] must have exactly the keys {shape}")
    return value


def _pad_points(where: str, value: Any) -> tuple[np.ndarray, np.ndarray]:
    pts = _entries(where, "pad_points", value, ("id", "x_m", "y_m"))
    ids = np.array([_integer(where, f"pad_points[{i}].id", p["id"]) for i, p in enumerate(pts)])
    xy = np.array(
        [[_number(where, f"pad_points[{i}].{k}", p[k]) for k in ("x_m", "y_m")]
         for i, p in enumerate(pts)]
    ).reshape(-1, 2)  # fmt: skip
    return ids.astype(np.int64).reshape(-1), xy


def _board(where: str, value: Any, base_dir: Path | None) -> Board:
    if (
        not isinstance(value, Mapping)
        or "markers" not in value
        or (("dictionary" in value) == ("family" in value))
    ):
        raise ConfigError(
            f"reference {where}: board must be a mapping with dictionary (OpenCV) or family "
            "(AprilTag 3), and markers (and optionally size_m)"
        )
    bad = [str(k) for k in value if k not in ("dictionary", "family", "markers", "size_m")]
    if bad:
        raise ConfigError(
            f"reference {where}: board: unknown key {bad[0]!r}; known: dictionary or family, "
            "markers, size_m"
        )
    if "family" in value:
        family = family_value(where, "board.family", value["family"])
    else:
        family = dictionary_value(where, "board.dictionary", value["dictionary"], base_dir)
    marks = _entries(where, "board.markers", value["markers"], ("id", "x_m", "y_m", "size_m"))
    if not marks:
        raise ConfigError(f"reference {where}: board.markers is empty; list at least one marker")
    ids = [_integer(where, f"board.markers[{i}].id", m["id"]) for i, m in enumerate(marks)]
    cols = {
        k: [_number(where, f"board.markers[{i}].{k}", m[k]) for i, m in enumerate(marks)]
        for k in ("x_m", "y_m", "size_m")
    }
    size = _number(where, "board.size_m", value["size_m"]) if "size_m" in value else 0.0
    if "size_m" in value and size <= 0:
        raise ConfigError(f"reference {where}: board.size_m must be a positive number of metres")
    try:
        return Board(
            dictionary=family,
            marker_ids=np.array(ids, dtype=np.int64),
            centres_m=np.stack([cols["x_m"], cols["y_m"]], axis=1),
            sizes_m=np.array(cols["size_m"]),
            pad_size_m=size,
        )
    except ValueError as err:
        raise ConfigError(f"reference {where}: board: {err}") from None


def _geometry(
    where: str, doc: Mapping[str, Any], base_dir: Path | None
) -> tuple[np.ndarray, dict[str, Any]]:
    """Feature ids ``(M,)`` and the Reference's geometry fields from ``pad_points``/``board``/
    ``chessboard``; a dictionary file is relative to ``base_dir``."""
    kinds = ("features", *_GEOMETRY_KEYS)
    given = [k for k in kinds if k in doc]
    if len(given) > 1:
        raise ConfigError(
            f"reference {where}: give only one of {', '.join(kinds)} (got {' and '.join(given)})"
        )
    board = chess = charuco = circles = None
    if "board" in doc:
        board = _board(where, doc["board"], base_dir)
        ids = board.feature_ids().ravel()
        xy = board.corners_m().reshape(-1, 2)
    elif "gridboard" in doc or "apriltag" in doc:
        if "gridboard" in doc:
            board = gridboard_target(where, doc["gridboard"], base_dir)
        else:
            board = apriltag_target(where, doc["apriltag"])
        ids = board.feature_ids().ravel()
        xy = board.corners_m().reshape(-1, 2)
    elif "chessboard" in doc:
        chess = chessboard_target(where, doc["chessboard"])
        ids, xy = chess.feature_ids(), chess.corners_m()
    elif "charuco" in doc:
        charuco = charuco_target(where, doc["charuco"], base_dir)
        ids, xy = charuco.feature_ids(), charuco.corners_m()
    elif "circlegrid" in doc:
        circles = circlegrid_target(where, doc["circlegrid"])
        ids, xy = circles.feature_ids(), circles.corners_m()
    else:
        ids, xy = _pad_points(where, doc["pad_points"])
        uniq, counts = np.unique(ids, return_counts=True)
        if np.any(counts > 1):
            raise ConfigError(
                f"reference {where}: pad_points: id {int(uniq[counts > 1][0])} appears more "
                "than once"
            )
    if ids.size < _MIN_POINTS:
        raise ConfigError(
            f"reference {where}: pad_points has {ids.size} points; the homography needs at "
            f"least {_MIN_POINTS}"
        )
    geometry = {"pad_xy_m": xy, "board": board, "chessboard": chess, "charuco": charuco}
    return ids, {**geometry, "circlegrid": circles}


def _place_c0(
    where: str,
    doc: Mapping[str, Any],
    d0: float,
    normal: np.ndarray,
    R_w_c0: np.ndarray | None,
    p_w_c0: np.ndarray | None,
    R_b_c: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose of ``c0`` for a geometry reference (``place_c0`` unless given), checked
    against ``distance_m`` and ``normal_c0``; returns ``R_w_c0, p_w_c0, normal_c0``."""
    R_placed, p_placed = place_c0(d0, normal, R_b_c)
    if R_w_c0 is None:
        R_w_c0 = R_placed
    n_seen = R_w_c0.T @ N_W_LEVEL
    if "normal_c0" not in doc:
        normal = n_seen
    elif not np.allclose(n_seen, normal / np.linalg.norm(normal), atol=1e-6):
        raise ConfigError(
            f"reference {where}: normal_c0 disagrees with R_w_c0 (the pad normal in c0 is "
            f"R_w_c0^T (0, 0, 1) = {np.round(n_seen, 6).tolist()}); give one of them"
        )
    if p_w_c0 is None:
        p_w_c0 = p_placed
    elif abs(-float(p_w_c0[2]) - d0) > 1e-6 * max(1.0, d0):
        raise ConfigError(
            f"reference {where}: p_w_c0_m is {-float(p_w_c0[2]):g} m above the pad but "
            f"distance_m is {d0:g} m; make them agree"
        )
    return R_w_c0, p_w_c0, normal


def reference_from_mapping(
    doc: Any, *, where: str = "<mapping>", base_dir: Path | None = None
) -> Reference:
    """Build a :class:`Reference` from a parsed ``reference.yaml`` mapping.

    ``where`` names the source in error messages; ``image`` is resolved against ``base_dir``.
    A mapping with ``target_type`` is a Kalibr target YAML
    (:func:`vislog.io.config.targets.kalibr_target`).
    """
    if not isinstance(doc, Mapping):
        raise ConfigError(f"reference {where} must be a YAML mapping with at least distance_m")
    if "target_type" in doc:  # a Kalibr target YAML, as Kalibr writes it
        doc = kalibr_target(where, doc)
    unknown = [str(k) for k in doc if k not in KNOWN_KEYS]
    if unknown:
        raise ConfigError(
            f"reference {where}: unknown key {unknown[0]!r}; known keys: {', '.join(KNOWN_KEYS)}"
        )
    if "distance_m" not in doc:
        raise ConfigError(
            f"reference {where}: missing key distance_m (d0, the distance of the "
            "reference camera to the pad plane in m)"
        )
    try:
        d0 = float(doc["distance_m"])
    except (TypeError, ValueError):
        d0 = float("nan")
    if not np.isfinite(d0) or d0 <= 0:
        raise ConfigError(f"reference {where}: distance_m must be a positive number of metres")
    normal = _vector(where, "normal_c0", doc.get("normal_c0", [0.0, 0.0, 1.0]), 3)
    if np.linalg.norm(normal) < 1e-9:
        raise ConfigError(f"reference {where}: normal_c0 must be a non-zero vector")
    ids, uv = _features(where, doc)
    p_w_c0 = _vector(where, "p_w_c0_m", doc["p_w_c0_m"], 3) if "p_w_c0_m" in doc else None
    R_w_c0 = _rotation(where, "R_w_c0", "q_w_c0", doc)
    R_b_c = R_B_C_DOWN.copy()
    p_b_c = np.zeros(3)
    if "mount" in doc and "camera_mount" in doc:
        raise ConfigError(f"reference {where}: give either mount or camera_mount, not both")
    if "mount" in doc:
        name = str(doc["mount"]).strip().lower()
        if name not in _MOUNTS:
            raise ConfigError(f"reference {where}: mount must be 'down' or 'paper', got {name!r}")
        R_b_c = _MOUNTS[name].copy()
    if "camera_mount" in doc:
        cm = doc["camera_mount"]
        if not isinstance(cm, Mapping):
            raise ConfigError(f"reference {where}: camera_mount must be a mapping")
        bad = [str(k) for k in cm if k not in ("R_b_c", "q_b_c", "p_b_c_m")]
        if bad:
            raise ConfigError(
                f"reference {where}: camera_mount: unknown key {bad[0]!r}; known: R_b_c, q_b_c, "
                "p_b_c_m"
            )
        R = _rotation(
            where,
            "camera_mount.R_b_c",
            "camera_mount.q_b_c",
            {f"camera_mount.{k}": v for k, v in cm.items()},
        )
        if R is not None:
            R_b_c = R
        if "p_b_c_m" in cm:
            p_b_c = _vector(where, "camera_mount.p_b_c_m", cm["p_b_c_m"], 3)
    image_path: str | None = None
    if doc.get("image") is not None:
        img = Path(str(doc["image"]))
        if not img.is_absolute() and base_dir is not None:
            img = base_dir / img
        image_path = str(img)
    geometry: dict[str, Any] = {}
    if any(k in doc for k in _GEOMETRY_KEYS):
        ids, geometry = _geometry(where, doc, base_dir)
        uv = np.zeros((0, 2))
        R_w_c0, p_w_c0, normal = _place_c0(where, doc, d0, normal, R_w_c0, p_w_c0, R_b_c)
        try:
            geometry["xy_c0"] = project_pad_points(geometry["pad_xy_m"], R_w_c0, p_w_c0)
        except ValueError:
            raise ConfigError(
                f"reference {where}: a pad point is not in front of the reference camera c0; "
                "check normal_c0 / R_w_c0"
            ) from None
    try:
        return Reference(
            distance_m=d0,
            normal_c0=normal,
            feature_ids=ids,
            uv_px=uv,
            **geometry,
            R_w_c0=R_w_c0,
            p_w_c0=p_w_c0,
            R_b_c=R_b_c,
            p_b_c=p_b_c,
            image_path=image_path,
        )
    except ValueError as err:
        raise ConfigError(f"reference {where}: {err}") from None


def load_reference(path: str | os.PathLike[str]) -> Reference:
    """Load ``reference.yaml`` (module docstring) into a :class:`Reference`.

    Raises
    ------
    ConfigError
        Missing or unparsable file, missing ``distance_m``, a malformed or unknown key (the
        message names it).
    """
    import yaml

    p = Path(path)
    if not p.exists():
        raise ConfigError(f"reference file {p} does not exist; check the path")
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot read reference file {p}: {err}") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"reference file {p} is not valid YAML{at}") from None
    return reference_from_mapping(doc, where=str(p), base_dir=p.parent)


def _flow(values: Any) -> str:
    return "[" + ", ".join(repr(float(x)) for x in np.asarray(values).ravel()) + "]"


def _rows(R: np.ndarray) -> str:
    return "[" + ", ".join(_flow(r) for r in R) + "]"


def write_reference_yaml(
    path: str | os.PathLike[str], reference: Reference, image: str | None = None
) -> None:
    """Write ``reference`` as ``reference.yaml`` (atomically; floats round-trip exactly).

    Parameters
    ----------
    path : str or PathLike
        Output file.
    reference : Reference
        Written with every pose key explicit (``p_w_c0_m``, ``R_w_c0``, ``camera_mount``).
    image : str, optional
        Value of the ``image`` key. Default: ``reference.image_path`` relative to the output's
        directory (absolute when that is impossible); no key when neither is set.
    """
    assert reference.R_w_c0 is not None and reference.p_w_c0 is not None
    lines = [
        f"distance_m: {float(reference.distance_m)!r}",
        f"normal_c0: {_flow(reference.normal_c0)}",
    ]
    if reference.feature_ids.size:
        lines.append("features:")
        for fid, (u, v) in zip(reference.feature_ids, reference.uv_px, strict=True):
            lines.append(f"  - {{id: {int(fid)}, u_px: {float(u)!r}, v_px: {float(v)!r}}}")
    else:
        lines.append("features: []")
    if image is None and reference.image_path is not None:
        out_dir = Path(path).resolve().parent if str(path) != "-" else Path.cwd()
        try:
            image = os.path.relpath(Path(reference.image_path).resolve(), out_dir)
        except ValueError:
            image = str(Path(reference.image_path).resolve())
    if image is not None:
        import json

        lines.append(f"image: {json.dumps(image)}")
    lines += [
        f"p_w_c0_m: {_flow(reference.p_w_c0)}",
        f"R_w_c0: {_rows(reference.R_w_c0)}",
        "camera_mount:",
        f"  R_b_c: {_rows(reference.R_b_c)}",
        f"  p_b_c_m: {_flow(reference.p_b_c)}",
    ]
    with atomic_output(path, binary=False) as fh:
        fh.write("\n".join(lines) + "\n")


def _dictionary_ref(family: Family, yaml_dir: Path | None) -> str:
    """A family as a YAML value: its name, or a dictionary file's path (JSON-quoted) relative to
    ``yaml_dir`` (absolute when there is none or no relative path)."""
    if not isinstance(family, CustomDictionary):
        return str(family)
    import json

    src = Path(family.source).resolve()
    if yaml_dir is None:
        return json.dumps(str(src))
    try:
        return json.dumps(os.path.relpath(src, Path(yaml_dir).resolve()))
    except ValueError:
        return json.dumps(str(src))


def board_reference_yaml(
    board: Board,
    *,
    distance_m: float = 2.0,
    normal_c0: Any = (0.0, 0.0, 1.0),
    comment: str | None = None,
    yaml_dir: Path | None = None,
) -> str:
    """``reference.yaml`` text of a board reference (``board:`` with every marker).

    Parameters
    ----------
    board : Board
        Written with its ``size_m`` and every marker (floats round-trip exactly).
    distance_m, normal_c0
        ``d0`` and the pad normal in ``c0`` (``docs/conventions.md``, "Pads and boards").
    comment : str, optional
        A first ``#`` line.
    yaml_dir : Path, optional
        The folder the text is written to: a dictionary file is named relative to it.
    """
    lines = [f"# {comment}"] if comment else []
    lines += [
        f"distance_m: {float(distance_m)!r}",
        f"normal_c0: {_flow(normal_c0)}",
        "board:",
        f"  {'family' if is_apriltag3(board.dictionary) else 'dictionary'}: "
        f"{_dictionary_ref(board.dictionary, yaml_dir)}",
        f"  size_m: {float(board.pad_size_m)!r}",
        "  markers:",
    ]
    for mid, (x, y), s in zip(board.marker_ids, board.centres_m, board.sizes_m, strict=True):
        lines.append(
            f"    - {{id: {int(mid)}, x_m: {float(x)!r}, y_m: {float(y)!r}, size_m: {float(s)!r}}}"
        )
    return "\n".join(lines) + "\n"


def chessboard_reference_yaml(
    board: Chessboard, *, distance_m: float = 2.0, comment: str | None = None
) -> str:
    """``reference.yaml`` text of a chessboard reference (``chessboard:``, ``normal_c0`` up)."""
    lines = [f"# {comment}"] if comment else []
    lines += [
        f"distance_m: {float(distance_m)!r}",
        "normal_c0: [0.0, 0.0, 1.0]",
        "chessboard:",
        f"  cols: {int(board.cols)}",
        f"  rows: {int(board.rows)}",
        f"  square_m: {float(board.square_m)!r}",
        f"  row_spacing_m: {float(board.row_spacing_m)!r}",
    ]
    return "\n".join(lines) + "\n"


def charuco_reference_yaml(
    board: Charuco,
    *,
    distance_m: float = 2.0,
    comment: str | None = None,
    yaml_dir: Path | None = None,
) -> str:
    """``reference.yaml`` text of a ChArUco reference (``charuco:``, ``normal_c0`` up); a
    dictionary file is named relative to ``yaml_dir``."""
    lines = [f"# {comment}"] if comment else []
    lines += [
        f"distance_m: {float(distance_m)!r}",
        "normal_c0: [0.0, 0.0, 1.0]",
        "charuco:",
        f"  squares_x: {int(board.squares_x)}",
        f"  squares_y: {int(board.squares_y)}",
        f"  square_m: {float(board.square_m)!r}",
        f"  marker_m: {float(board.marker_m)!r}",
        f"  dictionary: {_dictionary_ref(board.dictionary, yaml_dir)}",
        f"  legacy: {'true' if board.legacy else 'false'}",
    ]
    return "\n".join(lines) + "\n"
