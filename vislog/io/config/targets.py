"""Calibration targets of ``reference.yaml`` (``docs/log-format.md``, "Reference from pad geometry").

``gridboard:`` (OpenCV's GridBoard, as a :class:`~vislog.geometry.board.Board`), ``apriltag:``
(a grid of AprilTag 3 tags, as a Board), ``charuco:``,
``chessboard:`` and a Kalibr target YAML, parsed into the geometry types of
:mod:`vislog.geometry.board`; every bad value is a :class:`~vislog.errors.ConfigError` that
names its field. :mod:`vislog.io.config.reference` builds the reference from them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vislog.errors import ConfigError
from vislog.geometry.board import (
    APRILTAG3_FAMILIES,
    Board,
    Charuco,
    Chessboard,
    Family,
    is_apriltag3,
    marker_cells,
    marker_family,
)
from vislog.geometry.circlegrid import CircleGrid
from vislog.io.config.dictionary_file import is_dictionary_file, read_dictionary_file

__all__ = [
    "KALIBR_APRILGRID_FAMILY",
    "KALIBR_DISTANCE_M",
    "KALIBR_TARGET_KEYS",
    "apriltag_board",
    "apriltag_target",
    "charuco_target",
    "chessboard_target",
    "circlegrid_target",
    "dictionary_value",
    "family_value",
    "gridboard_board",
    "gridboard_target",
    "integer_value",
    "kalibr_aprilgrid",
    "kalibr_aprilgrid_board",
    "kalibr_target",
    "number_value",
]


def number_value(where: str, key: str, value: Any) -> float:
    try:
        if isinstance(value, bool):
            raise TypeError
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not np.isfinite(x):
        raise ConfigError(f"reference {where}: {key} must be a finite number")
    return x


def integer_value(where: str, key: str, value: Any) -> int:
    try:
        if isinstance(value, bool) or float(value) != int(value):
            raise ValueError
        return int(value)
    except (TypeError, ValueError):
        raise ConfigError(f"reference {where}: {key} must be an integer") from None


_GRIDBOARD_KEYS = ("dictionary", "markers_x", "markers_y", "marker_length_m", "separation_m")


def gridboard_board(
    dictionary: Family,
    markers_x: int,
    markers_y: int,
    marker_length_m: float,
    separation_m: float,
    ids: list[int] | None = None,
) -> Board:
    """OpenCV's ``cv2.aruco.GridBoard((markers_x, markers_y), marker_length_m, separation_m,
    dictionary, ids)`` as a :class:`~vislog.geometry.board.Board`.

    OpenCV's board frame has x along a row, y down the printed board, its origin at marker 0's
    top-left corner; marker ``k`` (ids row by row, default ``0 .. n - 1``) is in row
    ``k // markers_x`` and column ``k % markers_x`` with its top-left corner at
    ``(c (L + sep), r (L + sep))``. In ``w`` (north up the printed board, centred):
    ``x = h/2 - (r (L + sep) + L/2)``, ``y = c (L + sep) + L/2 - w/2`` with ``w``, ``h`` the
    board's extent, and the corners keep OpenCV's order TL, TR, BR, BL.

    Raises
    ------
    ValueError
        Counts below 1, a non-positive length, a negative separation, ids of the wrong count,
        or what :class:`~vislog.geometry.board.Board` refuses.
    """
    if markers_x < 1 or markers_y < 1:
        raise ValueError("markers_x and markers_y must be at least 1")
    if not marker_length_m > 0:
        raise ValueError("marker_length_m must be a positive number of metres")
    if not separation_m >= 0:
        raise ValueError("separation_m must be a non-negative number of metres")
    n = markers_x * markers_y
    marker_ids = np.arange(n) if ids is None else np.asarray(ids, dtype=np.int64)
    if marker_ids.size != n:
        raise ValueError(f"ids has {marker_ids.size} entries; the grid has {n} markers")
    r, c = np.divmod(np.arange(n), markers_x)
    pitch = marker_length_m + separation_m
    width = markers_x * marker_length_m + (markers_x - 1) * separation_m
    height = markers_y * marker_length_m + (markers_y - 1) * separation_m
    centres = np.stack(
        [
            height / 2 - (r * pitch + marker_length_m / 2),
            c * pitch + marker_length_m / 2 - width / 2,
        ],
        axis=1,
    )
    return Board(
        dictionary=dictionary, marker_ids=marker_ids, centres_m=centres,
        sizes_m=np.full(n, float(marker_length_m)),
    )  # fmt: skip


def family_value(where: str, key: str, value: Any) -> Family:
    """A canonical marker family (:func:`vislog.geometry.board.marker_family`), or a
    :class:`~vislog.errors.ConfigError` naming ``key``."""
    try:
        return marker_family(str(value))
    except ValueError as err:
        raise ConfigError(f"reference {where}: {key}: {err}") from None


def dictionary_value(where: str, key: str, value: Any, base_dir: Path | None) -> Family:
    """A ``dictionary`` value: a dictionary file (a name ending in ``.yml``/``.yaml``, relative
    to ``base_dir``, the reference YAML's folder; :mod:`vislog.io.config.dictionary_file`) read
    into a :class:`~vislog.geometry.board.CustomDictionary`, else :func:`family_value`.

    Raises
    ------
    ConfigError
        An unknown name, or a dictionary file that is missing or bad (naming ``key`` and the
        file).
    """
    if not is_dictionary_file(value):
        return family_value(where, key, value)
    path = Path(str(value).strip())
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        return read_dictionary_file(path)
    except ConfigError as err:
        raise ConfigError(f"reference {where}: {key}: {err}") from None


_APRILTAG_KEYS = ("family", "tags_x", "tags_y", "tag_size_m", "spacing_m")


def apriltag_board(
    family: str,
    tags_x: int,
    tags_y: int,
    tag_size_m: float,
    spacing_m: float,
    ids: list[int] | None = None,
) -> Board:
    """A grid of AprilTag 3 tags laid as OpenCV's GridBoard (:func:`gridboard_board`).

    ``tag_size_m`` is the side of each tag's detection square (AprilTag's tag size, the edge
    between its white and black border); ``spacing_m`` the gap between neighbouring squares, at
    least the part of two prints outside their squares (``tag_size (total_width /
    width_at_border - 1)``, :func:`vislog.geometry.board.marker_cells`). Tag ``k`` of ``ids``
    (default ``0 .. n - 1``) is in row ``k // tags_x`` from the top and column ``k % tags_x``
    from the left.

    Raises
    ------
    ValueError
        Not an AprilTag 3 family, prints that overlap, or what :func:`gridboard_board` refuses.
    """
    name = marker_family(family)
    if not is_apriltag3(name):
        raise ValueError(
            f"family {family!r} is not an AprilTag 3 family (for OpenCV's, use gridboard:)"
        )
    printed, border = marker_cells(name)
    need = tag_size_m * (printed / border - 1)
    if spacing_m < need * (1 - 1e-9):
        raise ValueError(
            f"spacing_m {spacing_m:g} is less than the {need:g} m that two {name} prints "
            "need between their squares"
        )
    return gridboard_board(name, tags_x, tags_y, tag_size_m, spacing_m, ids)


def _grid_mapping(where: str, kind: str, keys: tuple[str, ...], value: Any) -> None:
    """``value`` is a mapping with every one of ``keys`` (and optionally ``ids``), nothing else."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"reference {where}: {kind} must be a mapping with {', '.join(keys)}")
    bad = [str(k) for k in value if k not in (*keys, "ids")]
    if bad:
        raise ConfigError(
            f"reference {where}: {kind}: unknown key {bad[0]!r}; known: {', '.join(keys)}, ids"
        )
    for key in keys:
        if key not in value:
            raise ConfigError(f"reference {where}: {kind}.{key} is missing")


def _grid_numbers(
    where: str, kind: str, keys: tuple[str, ...], value: Any, noun: str
) -> tuple[int, int, float, float, list[int] | None]:
    """The counts along x and y (at least 1), the square's side (positive, m), the spacing
    (0 or more, m) and the optional ``ids`` list of a grid board, named by ``keys[1:]``."""
    kx, ky, ksize, ksep = keys[1:]
    nx = integer_value(where, f"{kind}.{kx}", value[kx])
    ny = integer_value(where, f"{kind}.{ky}", value[ky])
    size = number_value(where, f"{kind}.{ksize}", value[ksize])
    sep = number_value(where, f"{kind}.{ksep}", value[ksep])
    ids = None
    if "ids" in value:
        if not isinstance(value["ids"], list):
            raise ConfigError(f"reference {where}: {kind}.ids must be a list of {noun} ids")
        ids = [integer_value(where, f"{kind}.ids[{i}]", v) for i, v in enumerate(value["ids"])]
    for key, n in ((kx, nx), (ky, ny)):
        if n < 1:
            raise ConfigError(f"reference {where}: {kind}.{key} must be at least 1")
    if size <= 0:
        raise ConfigError(f"reference {where}: {kind}.{ksize} must be positive, m")
    if sep < 0:
        raise ConfigError(f"reference {where}: {kind}.{ksep} must be 0 or more, m")
    return nx, ny, size, sep, ids


def apriltag_target(where: str, value: Any) -> Board:
    """``apriltag: {family, tags_x, tags_y, tag_size_m, spacing_m[, ids]}``."""
    _grid_mapping(where, "apriltag", _APRILTAG_KEYS, value)
    family = family_value(where, "apriltag.family", value["family"])
    if not is_apriltag3(family):
        raise ConfigError(
            f"reference {where}: apriltag.family {family} is an OpenCV dictionary; expected "
            f"one of {', '.join(APRILTAG3_FAMILIES)} (or describe the board as gridboard:)"
        )
    nx, ny, size, sep, ids = _grid_numbers(where, "apriltag", _APRILTAG_KEYS, value, "tag")
    try:
        return apriltag_board(family, nx, ny, size, sep, ids)
    except ValueError as err:
        raise ConfigError(f"reference {where}: apriltag: {err}") from None


def gridboard_target(where: str, value: Any, base_dir: Path | None = None) -> Board:
    """``gridboard: {dictionary, markers_x, markers_y, marker_length_m, separation_m[, ids]}``;
    ``dictionary`` may name a dictionary file (:func:`dictionary_value`)."""
    _grid_mapping(where, "gridboard", _GRIDBOARD_KEYS, value)
    nx, ny, length, sep, ids = _grid_numbers(where, "gridboard", _GRIDBOARD_KEYS, value, "marker")
    dic = dictionary_value(where, "gridboard.dictionary", value["dictionary"], base_dir)
    try:
        return gridboard_board(dic, nx, ny, length, sep, ids)
    except ValueError as err:
        raise ConfigError(f"reference {where}: gridboard: {err}") from None


_CHARUCO_KEYS = ("squares_x", "squares_y", "square_m", "marker_m", "dictionary")


def charuco_target(where: str, value: Any, base_dir: Path | None = None) -> Charuco:
    """``charuco: {squares_x, squares_y, square_m, marker_m, dictionary[, legacy]}``;
    ``dictionary`` may name a dictionary file (:func:`dictionary_value`)."""
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"reference {where}: charuco must be a mapping with {', '.join(_CHARUCO_KEYS)}"
        )
    bad = [str(k) for k in value if k not in (*_CHARUCO_KEYS, "legacy")]
    if bad:
        raise ConfigError(
            f"reference {where}: charuco: unknown key {bad[0]!r}; known: "
            f"{', '.join(_CHARUCO_KEYS)}, legacy"
        )
    for key in _CHARUCO_KEYS:
        if key not in value:
            raise ConfigError(f"reference {where}: charuco.{key} is missing")
    legacy = value.get("legacy", False)
    if not isinstance(legacy, bool):
        raise ConfigError(f"reference {where}: charuco.legacy must be true or false")
    raw = value["dictionary"]
    dic = (
        dictionary_value(where, "charuco.dictionary", raw, base_dir)
        if is_dictionary_file(raw)
        else str(raw)
    )
    try:
        return Charuco(
            squares_x=integer_value(where, "charuco.squares_x", value["squares_x"]),
            squares_y=integer_value(where, "charuco.squares_y", value["squares_y"]),
            square_m=number_value(where, "charuco.square_m", value["square_m"]),
            marker_m=number_value(where, "charuco.marker_m", value["marker_m"]),
            dictionary=dic,
            legacy=legacy,
        )
    except ValueError as err:
        raise ConfigError(f"reference {where}: charuco: {err}") from None


_CHESSBOARD_KEYS = ("cols", "rows", "square_m", "row_spacing_m")


def _target_mapping(
    where: str, kind: str, keys: tuple[str, ...], value: Any, n_required: int, hint: str
) -> None:
    """``value`` is a mapping of ``keys`` only, with the first ``n_required`` of them; else a
    :class:`ConfigError` naming the key (``hint`` says what the required keys are)."""
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"reference {where}: {kind} must be a mapping with {', '.join(keys[:n_required])}"
        )
    bad = [str(k) for k in value if k not in keys]
    if bad:
        raise ConfigError(
            f"reference {where}: {kind}: unknown key {bad[0]!r}; known: {', '.join(keys)}"
        )
    for key in keys[:n_required]:
        if key not in value:
            raise ConfigError(f"reference {where}: {kind}.{key} is missing ({hint})")


def chessboard_target(where: str, value: Any) -> Chessboard:
    """``chessboard: {cols, rows, square_m}``; a missing, unknown or bad key names itself."""
    _target_mapping(
        where, "chessboard", _CHESSBOARD_KEYS, value, 3,
        "cols, rows: inner corners; square_m: the side of a square, m",
    )  # fmt: skip
    cols = integer_value(where, "chessboard.cols", value["cols"])
    rows = integer_value(where, "chessboard.rows", value["rows"])
    square = number_value(where, "chessboard.square_m", value["square_m"])
    for key, n in (("cols", cols), ("rows", rows)):
        if n < 2:
            raise ConfigError(
                f"reference {where}: chessboard.{key} must be at least 2 (it counts inner "
                "corners: a board of 10 x 7 squares is cols 9, rows 6)"
            )
    row = number_value(where, "chessboard.row_spacing_m", value.get("row_spacing_m", square))
    for key, x in (("square_m", square), ("row_spacing_m", row)):
        if x <= 0:
            raise ConfigError(f"reference {where}: chessboard.{key} must be a positive number")
    return Chessboard(cols=cols, rows=rows, square_m=square, row_spacing_m=row)


_CIRCLEGRID_KEYS = ("cols", "rows", "spacing_m", "asymmetric")


def circlegrid_target(where: str, value: Any) -> CircleGrid:
    """``circlegrid: {cols, rows, spacing_m[, asymmetric]}``; a missing, unknown or bad key
    names itself."""
    _target_mapping(
        where, "circlegrid", _CIRCLEGRID_KEYS, value, 3, "cols: circles a row, rows, spacing_m: m"
    )
    asym = value.get("asymmetric", False)
    if not isinstance(asym, bool):
        raise ConfigError(f"reference {where}: circlegrid.asymmetric must be true or false")
    cols = integer_value(where, "circlegrid.cols", value["cols"])
    rows = integer_value(where, "circlegrid.rows", value["rows"])
    spacing = number_value(where, "circlegrid.spacing_m", value["spacing_m"])
    try:
        return CircleGrid(cols=cols, rows=rows, spacing_m=spacing, asymmetric=asym)
    except ValueError as err:
        raise ConfigError(f"reference {where}: circlegrid: {err}") from None


#: The keys of a Kalibr target YAML, per ``target_type`` (Kalibr's ``ConfigReader.py``).
KALIBR_TARGET_KEYS = {
    "checkerboard": ("targetCols", "targetRows", "rowSpacingMeters", "colSpacingMeters"),
    "aprilgrid": ("tagCols", "tagRows", "tagSize", "tagSpacing"),
    "circlegrid": ("targetCols", "targetRows", "spacingMeters", "asymmetricGrid"),
}
#: ``distance_m`` of the reference made from a Kalibr target file (which has none), m.
KALIBR_DISTANCE_M = 1.0


#: Kalibr's AprilGrid tags as vislog decodes them (:data:`vislog.geometry.board.APRILTAG3_FAMILIES`).
KALIBR_APRILGRID_FAMILY = "tag36h11b2"


def kalibr_aprilgrid_board(cols: int, rows: int, tag_m: float, spacing: float) -> Board:
    """Kalibr's AprilGrid (``GridCalibrationTargetAprilgrid.cpp``) as a board of
    :data:`KALIBR_APRILGRID_FAMILY` tags.

    Kalibr's target frame has x right and y up on the print, its origin at the outer corner of
    tag 0, the bottom-left tag; tag ``id = r cols + c`` (row ``r`` from the bottom, column ``c``
    from the left) spans ``x`` from ``c (1 + spacing) tag_m``, ``y`` from
    ``r (1 + spacing) tag_m``, ``tag_m`` wide (``tagSize``: its black square, edge to edge;
    ``tagSpacing`` is the gap as a fraction of it). In ``w`` (north up the print, centred):
    ``x = y_k - H/2``, ``y = x_k - W/2`` with ``W``, ``H`` the grid's extent. Kalibr's corners of
    tag ``id`` are its points ``b, b + 1, b + 2 cols + 1, b + 2 cols`` (bottom-left,
    bottom-right, top-right, top-left; ``b = (id // cols) 4 cols + (id % cols) 2``); vislog's
    feature ``4 id + k`` (TL, TR, BR, BL) is Kalibr's point ``b + 2 cols``, ``b + 2 cols + 1``,
    ``b + 1``, ``b``.
    """
    n = cols * rows
    r, c = np.divmod(np.arange(n), cols)
    pitch = (1 + spacing) * tag_m
    width = cols * tag_m + (cols - 1) * spacing * tag_m
    height = rows * tag_m + (rows - 1) * spacing * tag_m
    centres = np.stack(
        [r * pitch + tag_m / 2 - height / 2, c * pitch + tag_m / 2 - width / 2], axis=1
    )
    return Board(
        dictionary=KALIBR_APRILGRID_FAMILY, marker_ids=np.arange(n), centres_m=centres,
        sizes_m=np.full(n, float(tag_m)),
    )  # fmt: skip


def kalibr_aprilgrid(where: str, doc: Mapping[str, Any]) -> dict[str, Any]:
    """A Kalibr ``aprilgrid`` file as the reference mapping of its board
    (:func:`kalibr_aprilgrid_board`), ``distance_m`` :data:`KALIBR_DISTANCE_M`."""
    at = f"{where} (Kalibr)"
    cols = integer_value(at, "tagCols", doc["tagCols"])
    rows = integer_value(at, "tagRows", doc["tagRows"])
    size = number_value(at, "tagSize", doc["tagSize"])
    spacing = number_value(at, "tagSpacing", doc["tagSpacing"])
    for key, v in (("tagCols", cols), ("tagRows", rows)):
        if v < 1:
            raise ConfigError(f"Kalibr target {where}: {key} must be at least 1 tag")
    if cols * rows > APRILTAG3_FAMILIES[KALIBR_APRILGRID_FAMILY][0]:
        raise ConfigError(
            f"Kalibr target {where}: tagCols x tagRows is {cols * rows} tags; tag36h11 has 587"
        )
    if size <= 0:
        raise ConfigError(f"Kalibr target {where}: tagSize must be a positive number of metres")
    # the decoder samples one cell (a tenth of tagSize) of white paper around each tag
    if spacing < 0.2:
        raise ConfigError(
            f"Kalibr target {where}: tagSpacing {spacing:g} is below 0.2 (the gap between tags "
            "as a fraction of tagSize; the AprilTag decoder needs a white cell around each tag)"
        )
    board = kalibr_aprilgrid_board(cols, rows, size, spacing)
    markers = [
        {"id": int(i), "x_m": float(x), "y_m": float(y), "size_m": float(s)}
        for i, (x, y), s in zip(board.marker_ids, board.centres_m, board.sizes_m, strict=True)
    ]
    return {
        "distance_m": KALIBR_DISTANCE_M,
        "board": {"family": KALIBR_APRILGRID_FAMILY, "markers": markers},
    }


def kalibr_circlegrid(where: str, doc: Mapping[str, Any]) -> dict[str, Any]:
    """A Kalibr ``circlegrid`` file as the reference mapping of its ``circlegrid:``
    (:class:`~vislog.geometry.circlegrid.CircleGrid`: Kalibr passes ``(targetCols,
    targetRows)`` to ``cv::findCirclesGrid`` as its pattern size), ``distance_m``
    :data:`KALIBR_DISTANCE_M`."""
    at = f"{where} (Kalibr)"
    cols = integer_value(at, "targetCols", doc["targetCols"])
    rows = integer_value(at, "targetRows", doc["targetRows"])
    spacing = number_value(at, "spacingMeters", doc["spacingMeters"])
    asym = doc["asymmetricGrid"]
    if isinstance(asym, str) and asym.strip().lower() in ("true", "false"):
        asym = asym.strip().lower() == "true"
    if not isinstance(asym, bool):
        raise ConfigError(f"Kalibr target {where}: asymmetricGrid must be True or False")
    try:
        CircleGrid(cols=cols, rows=rows, spacing_m=spacing, asymmetric=asym)
    except ValueError as err:
        raise ConfigError(
            f"Kalibr target {where}: targetCols {cols}, targetRows {rows}, spacingMeters "
            f"{spacing:g}: {err}"
        ) from None
    return {
        "distance_m": KALIBR_DISTANCE_M,
        "circlegrid": {"cols": cols, "rows": rows, "spacing_m": spacing, "asymmetric": asym},
    }


def kalibr_target(where: str, doc: Mapping[str, Any]) -> dict[str, Any]:
    """A Kalibr target YAML as the reference mapping it describes (``docs/log-format.md``).

    ``checkerboard``: ``targetCols`` x ``targetRows`` inner corners (Kalibr passes them to
    ``cv::findChessboardCorners`` as they are), ``colSpacingMeters`` along a row and
    ``rowSpacingMeters`` between rows: a ``chessboard:`` with ``distance_m``
    :data:`KALIBR_DISTANCE_M`. ``aprilgrid``: ``tagCols`` x ``tagRows`` tags of ``tagSize``
    with gaps of ``tagSpacing`` times it, a ``board:`` (:func:`kalibr_aprilgrid`).
    ``circlegrid``: ``targetCols`` x ``targetRows`` circles ``spacingMeters`` apart,
    ``asymmetricGrid``, a ``circlegrid:`` (:func:`kalibr_circlegrid`).
    """
    kind = str(doc.get("target_type", "")).strip().strip("'\"")
    if kind not in KALIBR_TARGET_KEYS:
        raise ConfigError(
            f"Kalibr target {where}: target_type {kind!r} is unknown; expected one of "
            f"{', '.join(KALIBR_TARGET_KEYS)}"
        )
    for key in KALIBR_TARGET_KEYS[kind]:
        if key not in doc:
            raise ConfigError(
                f"Kalibr target {where}: {key} is missing (target_type {kind} needs "
                f"{', '.join(KALIBR_TARGET_KEYS[kind])})"
            )
    if kind == "aprilgrid":
        return kalibr_aprilgrid(where, doc)
    if kind == "circlegrid":
        return kalibr_circlegrid(where, doc)
    cols = integer_value(f"{where} (Kalibr)", "targetCols", doc["targetCols"])
    rows = integer_value(f"{where} (Kalibr)", "targetRows", doc["targetRows"])
    col_m = number_value(f"{where} (Kalibr)", "colSpacingMeters", doc["colSpacingMeters"])
    row_m = number_value(f"{where} (Kalibr)", "rowSpacingMeters", doc["rowSpacingMeters"])
    for key, v in (("targetCols", cols), ("targetRows", rows)):
        if v < 2:
            raise ConfigError(f"Kalibr target {where}: {key} must be at least 2 inner corners")
    for key, x in (("colSpacingMeters", col_m), ("rowSpacingMeters", row_m)):
        if x <= 0:
            raise ConfigError(f"Kalibr target {where}: {key} must be a positive number")
    return {
        "distance_m": KALIBR_DISTANCE_M,
        "chessboard": {"cols": cols, "rows": rows, "square_m": col_m, "row_spacing_m": row_m},
    }
