"""Pad geometry: fiducial boards, their corner features, and the reference view they give (numpy only).

A pad known by its geometry replaces the paper's stored reference image: vislog places the
reference camera ``c0`` over the pad and computes the reference image points ``x0`` by projecting
the metric pad points (``docs/conventions.md``, "Pads and boards").

Layout convention (pinned): a pad or board is laid with its image's top edge toward north (+x of
the pad frame ``w``, NED) and its right edge toward east (+y), centred on the pad-frame origin.
A marker with centre ``(x, y)`` and black-square side ``s`` has its corners, in OpenCV's order
(top-left, top-right, bottom-right, bottom-left), at::

    (x + s/2, y - s/2), (x + s/2, y + s/2), (x - s/2, y + s/2), (x - s/2, y - s/2)

Corner ``c`` (0..3 in that order) of marker ``id`` is the feature ``4 * id + c``
(:func:`corner_feature_ids`). Seen from ``c0`` with the default mount at yaw 0 the pad appears
upright: north is up in the image, east to the right.

The dictionaries are OpenCV's predefined ones (``cv2.aruco.getPredefinedDictionary``); this
module keeps their names, OpenCV enum values, marker counts and bit sizes as a table so that the
core needs no OpenCV (``tests/geometry/test_board.py`` checks the table against ``cv2.aruco``).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import TypeGuard

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.geometry.frames import N_W_LEVEL
from vislog.geometry.marker_dictionary import CustomDictionary

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "APRILTAG3_FAMILIES",
    "CORNERS_PER_MARKER",
    "DICTIONARIES",
    "HOLE_FAMILY",
    "LAYOUTS",
    "NESTED_LEVELS",
    "Board",
    "Charuco",
    "Chessboard",
    "CustomDictionary",
    "Family",
    "PadLayout",
    "board_corners_m",
    "corner_feature_ids",
    "dictionary_name",
    "hole_side_m",
    "is_apriltag3",
    "marker_cells",
    "marker_count",
    "marker_family",
    "nested_layout",
    "pad_layout",
    "place_c0",
    "project_pad_points",
]

#: A marker family: a canonical name (an OpenCV dictionary or an AprilTag 3 family) or an ArUco
#: dictionary of one's own (:class:`~vislog.geometry.marker_dictionary.CustomDictionary`).
Family = str | CustomDictionary

#: Name -> (OpenCV ``cv2.aruco.DICT_*`` value, number of markers, marker side in bits).
DICTIONARIES: dict[str, tuple[int, int, int]] = {
    "DICT_4X4_50": (0, 50, 4),
    "DICT_4X4_100": (1, 100, 4),
    "DICT_4X4_250": (2, 250, 4),
    "DICT_4X4_1000": (3, 1000, 4),
    "DICT_5X5_50": (4, 50, 5),
    "DICT_5X5_100": (5, 100, 5),
    "DICT_5X5_250": (6, 250, 5),
    "DICT_5X5_1000": (7, 1000, 5),
    "DICT_6X6_50": (8, 50, 6),
    "DICT_6X6_100": (9, 100, 6),
    "DICT_6X6_250": (10, 250, 6),
    "DICT_6X6_1000": (11, 1000, 6),
    "DICT_7X7_50": (12, 50, 7),
    "DICT_7X7_100": (13, 100, 7),
    "DICT_7X7_250": (14, 250, 7),
    "DICT_7X7_1000": (15, 1000, 7),
    "DICT_ARUCO_ORIGINAL": (16, 1024, 5),
    "DICT_APRILTAG_16h5": (17, 30, 4),
    "DICT_APRILTAG_25h9": (18, 35, 5),
    "DICT_APRILTAG_36h10": (19, 2320, 6),
    "DICT_APRILTAG_36h11": (20, 587, 6),
    "DICT_ARUCO_MIP_36h12": (21, 250, 6),
}

#: AprilTag 3 families (the AprilTag C library's ``tag*.c``, decoded through pupil-apriltags):
#: name -> (number of codes, printed side in cells ``total_width``, side of the detection square
#: in cells ``width_at_border``). A marker's ``size_m`` is its detection square's side (the
#: AprilTag convention: the edge between the white and the black border), so its print spans
#: ``size_m * total_width / width_at_border``; the families with data outside the border
#: (circle, standard, custom) print wider than their size. ``tests/io/test_tags.py`` checks
#: the table against the library.
APRILTAG3_FAMILIES: dict[str, tuple[int, int, int]] = {
    "tag16h5": (30, 8, 6),
    "tag25h9": (35, 9, 7),
    "tag36h11": (587, 10, 8),
    "tagCircle21h7": (38, 9, 5),
    "tagCircle49h12": (65535, 11, 5),
    "tagCustom48h12": (42211, 10, 6),
    "tagStandard41h12": (2115, 9, 5),
    "tagStandard52h13": (48714, 10, 6),
    # Kalibr's AprilGrid tags: tag36h11's codes with a black border two cells wide (its
    # kalibr_create_target_pdf, blackTagBorder 2), 10 cells edge to edge (Kalibr's tagSize)
    "tag36h11b2": (587, 12, 10),
}

#: The one family with a data-free centre: 2 x 2 cells of its 10 x 10, a third of its size.
HOLE_FAMILY = "tagCustom48h12"

#: Corners of one marker, in OpenCV's order TL, TR, BR, BL.
CORNERS_PER_MARKER = 4

#: Corner offsets in units of the marker side, ``(4, 2)`` as ``(dx, dy)`` in ``w``.
_CORNER_OFFSETS = np.array([[0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]])


def dictionary_name(name: Family) -> Family:
    """The canonical name of an OpenCV predefined dictionary (case-insensitive match); a
    :class:`CustomDictionary` as it is.

    Raises
    ------
    ValueError
        Unknown name; the message lists the closest known names.
    """
    if isinstance(name, CustomDictionary):
        return name
    key = str(name).strip()
    if not key.upper().startswith("DICT_"):
        key = "DICT_" + key
    for known in DICTIONARIES:
        if known.upper() == key.upper():
            return known
    close = difflib.get_close_matches(key.upper(), [k.upper() for k in DICTIONARIES], n=3)
    canon = {k.upper(): k for k in DICTIONARIES}
    hint = ", ".join(canon[c] for c in close) if close else ", ".join(DICTIONARIES)
    raise ValueError(f"unknown dictionary {name!r}; closest: {hint}")


def is_apriltag3(name: Family) -> TypeGuard[str]:
    """True for an AprilTag 3 family name (:data:`APRILTAG3_FAMILIES`, exact spelling)."""
    return isinstance(name, str) and name in APRILTAG3_FAMILIES


def marker_family(name: Family) -> Family:
    """The canonical name of a marker family: an AprilTag 3 family or an OpenCV dictionary.

    AprilTag 3 names match case-insensitively (``tagstandard41h12`` -> ``tagStandard41h12``);
    anything else goes to :func:`dictionary_name` (a ``DICT_`` name only there); a
    :class:`CustomDictionary` is returned as it is.

    Raises
    ------
    ValueError
        Neither; the message lists the closest names of both kinds.
    """
    if isinstance(name, CustomDictionary):
        return name
    key = str(name).strip()
    for known in APRILTAG3_FAMILIES:
        if known.lower() == key.lower():
            return known
    if key.upper().startswith("DICT_"):
        return dictionary_name(key)
    try:
        return dictionary_name(key)
    except ValueError:
        pool = {k.upper(): k for k in (*APRILTAG3_FAMILIES, *DICTIONARIES)}
        close = difflib.get_close_matches(key.upper(), list(pool), n=3, cutoff=0.5)
        hint = ", ".join(pool[c] for c in close) if close else ", ".join(APRILTAG3_FAMILIES)
        raise ValueError(
            f"unknown marker family {name!r}; closest: {hint} (OpenCV dictionaries DICT_*, "
            f"AprilTag 3 families {', '.join(APRILTAG3_FAMILIES)})"
        ) from None


def marker_count(family: Family) -> int:
    """Number of markers (codes) of a canonical family."""
    if isinstance(family, CustomDictionary):
        return family.count
    if is_apriltag3(family):
        return APRILTAG3_FAMILIES[family][0]
    return DICTIONARIES[family][1]


def marker_cells(family: Family) -> tuple[int, int]:
    """``(printed side, detection-square side)`` of a canonical family's markers, in cells.

    OpenCV dictionaries (predefined or :class:`CustomDictionary`): both ``bits + 2`` (the black
    border is the marker's edge). AprilTag 3: ``(total_width, width_at_border)``
    (:data:`APRILTAG3_FAMILIES`).
    """
    if is_apriltag3(family):
        return APRILTAG3_FAMILIES[family][1:]
    bits = family.marker_bits if isinstance(family, CustomDictionary) else DICTIONARIES[family][2]
    side = bits + 2
    return side, side


def hole_side_m(family: Family, size_m: ArrayLike) -> FloatArray:
    """Side of the data-free centre of markers of side ``size_m`` (m): ``size / 3`` for
    :data:`HOLE_FAMILY` (2 of the 6 cells of its detection square), 0 for every other family."""
    s = np.asarray(size_m, dtype=np.float64)
    return s / 3.0 if family == HOLE_FAMILY else np.zeros_like(s)


@dataclass(frozen=True, slots=True, kw_only=True)
class Board:
    """A fiducial board: square markers of one family laid on the pad plane.

    The family is an OpenCV dictionary (:data:`DICTIONARIES` or a :class:`CustomDictionary`,
    decoded by ``cv2.aruco``) or an AprilTag 3 family (:data:`APRILTAG3_FAMILIES`, decoded by the AprilTag C library). A marker's
    size is the side of its detection square (OpenCV: the black square; AprilTag 3: the edge
    between the white and the black border), whose corners are the features; an AprilTag 3
    marker's print reaches ``size * total_width / width_at_border`` (:func:`marker_cells`).
    Markers' prints may not overlap, except that a marker may lie wholly, print included,
    inside the data-free centre of a :data:`HOLE_FAMILY` marker (:func:`hole_side_m`): a nested
    pad.

    Attributes
    ----------
    dictionary : str or CustomDictionary
        Canonical family name (:func:`marker_family`), or a dictionary of one's own.
    marker_ids : (K,) int64
        Marker ids, unique, each in ``[0, number of markers of the family)``.
    centres_m : (K, 2) float64
        Marker centres ``(x, y)`` in the pad frame ``w`` (NED, north, east), m.
    sizes_m : (K,) float64
        Side of each marker's detection square, m (> 0).
    pad_size_m : float
        Side of the square pad centred on the origin, m; every marker's print lies on it.
        Default (0 or None given): the smallest such square holding every marker's print.

    Raises
    ------
    ValueError
        An unknown family, an id outside it, duplicate ids, a non-positive size,
        overlapping markers, or a marker off the pad (the message says which).
    """

    dictionary: Family
    marker_ids: IntArray
    centres_m: FloatArray
    sizes_m: FloatArray
    pad_size_m: float = 0.0

    def __post_init__(self) -> None:
        name = marker_family(self.dictionary)
        ids = np.asarray(self.marker_ids, dtype=np.int64).ravel()
        c = np.asarray(self.centres_m, dtype=np.float64).reshape(-1, 2)
        s = np.asarray(self.sizes_m, dtype=np.float64).ravel()
        if not (ids.size == c.shape[0] == s.size):
            raise ValueError("board marker_ids, centres_m and sizes_m differ in length")
        if ids.size == 0:
            raise ValueError("a board needs at least one marker")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(s)) and np.all(s > 0)):
            raise ValueError("board marker centres must be finite and sizes positive")
        n_markers = marker_count(name)
        out = (ids < 0) | (ids >= n_markers)
        if out.any():
            raise ValueError(
                f"marker id {int(ids[out][0])} is not in {name} (ids 0..{n_markers - 1})"
            )
        uniq, counts = np.unique(ids, return_counts=True)
        if np.any(counts > 1):
            raise ValueError(f"marker id {int(uniq[counts > 1][0])} appears more than once")
        printed, border = marker_cells(name)
        ext = s * printed / border
        _check_overlap(ids, c, ext, hole_side_m(name, s))
        reach = float(np.max(np.abs(c) + ext[:, None] / 2))
        size = 2.0 * reach if not self.pad_size_m else float(self.pad_size_m)
        if not np.isfinite(size) or size <= 0:
            raise ValueError("the pad size must be a positive number of metres")
        off = np.max(np.abs(c) + ext[:, None] / 2, axis=1) > size / 2 * (1 + 1e-9)
        if off.any():
            k = int(np.flatnonzero(off)[0])
            raise ValueError(
                f"marker {int(ids[k])} reaches beyond the {size:g} m pad "
                f"(|x|, |y| <= {size / 2:g} m); move it or enlarge the pad's size_m"
            )
        object.__setattr__(self, "dictionary", name)
        object.__setattr__(self, "marker_ids", ids)
        object.__setattr__(self, "centres_m", c)
        object.__setattr__(self, "sizes_m", s)
        object.__setattr__(self, "pad_size_m", size)

    def corners_m(self) -> FloatArray:
        """Marker corners in ``w``, ``(K, 4, 2)`` m, in OpenCV's order TL, TR, BR, BL."""
        return board_corners_m(self.centres_m, self.sizes_m)

    def feature_ids(self) -> IntArray:
        """Feature ids of the corners, ``(K, 4)`` (:func:`corner_feature_ids`)."""
        return corner_feature_ids(self.marker_ids)


@dataclass(frozen=True, slots=True, kw_only=True)
class Chessboard:
    """A chessboard target: ``cols x rows`` inner corners (OpenCV's ``patternSize``), square side.

    Laid by the pinned convention (module docstring): the printed board's top edge toward north
    (+x of ``w``), its centre at the origin. Corner ``(r, c)`` (row ``r`` from the top, column
    ``c`` from the left, OpenCV's order: row by row, left to right) is the feature
    ``r * cols + c`` at ``x = ((rows - 1) / 2 - r) s_row``, ``y = (c - (cols - 1) / 2) s``
    (``s = square_m``, ``s_row = row_spacing_m``, the same by default).

    Attributes
    ----------
    cols, rows : int
        Inner corners per row and per column (a board of 10 x 7 squares is 9 x 6), each >= 2.
    square_m : float
        Side of one square, m (> 0): the spacing of the corners along a row (east).
    row_spacing_m : float
        Spacing of the rows (along north), m; 0 (default): ``square_m`` (square cells; Kalibr's
        ``rowSpacingMeters`` may differ from its ``colSpacingMeters``).

    Raises
    ------
    ValueError
        Fewer than 2 corners along a side, or a non-positive square (the message names it).
    """

    cols: int
    rows: int
    square_m: float
    row_spacing_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("cols", "rows"):
            if int(getattr(self, name)) < 2:
                raise ValueError(f"{name} must be at least 2 inner corners")
        if not np.isfinite(self.square_m) or self.square_m <= 0:
            raise ValueError("square_m must be a positive number of metres")
        if not self.row_spacing_m:
            object.__setattr__(self, "row_spacing_m", float(self.square_m))
        if not np.isfinite(self.row_spacing_m) or self.row_spacing_m <= 0:
            raise ValueError("row_spacing_m must be a positive number of metres")

    @property
    def symmetric(self) -> bool:
        """True when the board looks the same turned by 180 degrees (``cols + rows`` even):
        its corners then fit two poses, and the detector's order may start at either end."""
        return (self.cols + self.rows) % 2 == 0

    def feature_ids(self) -> IntArray:
        """Feature ids ``0 .. cols * rows - 1``, ``(N,)`` int64, in OpenCV's corner order."""
        return np.arange(self.cols * self.rows, dtype=np.int64)

    def corners_m(self) -> FloatArray:
        """Corner positions in ``w``, ``(N, 2)`` m (north, east), in OpenCV's order."""
        r, c = np.divmod(self.feature_ids(), self.cols)
        x = ((self.rows - 1) / 2 - r) * self.row_spacing_m
        y = (c - (self.cols - 1) / 2) * self.square_m
        return np.stack([x, y], axis=1).astype(np.float64)


@dataclass(frozen=True, slots=True, kw_only=True)
class Charuco:
    """OpenCV's ChArUco board: ``squares_x x squares_y`` chessboard squares, markers in the white.

    As ``cv2.aruco.CharucoBoard((squares_x, squares_y), square_m, marker_m, dictionary)``
    (``setLegacyPattern(legacy)``: the layout of OpenCV before 4.6 for an even number of rows).
    Laid by the pinned convention (module docstring), centred. The features are the ChArUco
    corners, the ``(squares_x - 1) (squares_y - 1)`` inner chessboard corners: id ``k`` in row
    ``r = k // (squares_x - 1)`` from the top and column ``c = k % (squares_x - 1)`` (OpenCV's
    ids: id 0 at ``(square, square)`` of OpenCV's board frame, x right, y down), at
    ``x = h/2 - (r + 1) s``, ``y = (c + 1) s - w/2`` (``w = squares_x s``, ``h = squares_y s``).

    Raises
    ------
    ValueError
        Fewer than 2 squares along a side, non-positive lengths, a marker not smaller than its
        square, an unknown dictionary, or more markers (``squares_x squares_y / 2``, rounded
        down) than the dictionary has (the message names the field).
    """

    squares_x: int
    squares_y: int
    square_m: float
    marker_m: float
    dictionary: Family
    legacy: bool = False

    def __post_init__(self) -> None:
        for name in ("squares_x", "squares_y"):
            if int(getattr(self, name)) < 2:
                raise ValueError(f"{name} must be at least 2 squares")
        if not (np.isfinite(self.square_m) and self.square_m > 0):
            raise ValueError("square_m must be a positive number of metres")
        if not (np.isfinite(self.marker_m) and self.marker_m > 0):
            raise ValueError("marker_m must be a positive number of metres")
        if self.marker_m >= self.square_m:
            raise ValueError(
                f"marker_m {self.marker_m:g} must be smaller than square_m {self.square_m:g} "
                "(a marker lies inside a white square)"
            )
        dic = dictionary_name(self.dictionary)
        n = int(self.squares_x) * int(self.squares_y) // 2
        if n > marker_count(dic):
            raise ValueError(
                f"a {self.squares_x} x {self.squares_y} ChArUco board has {n} markers and {dic} "
                f"only {marker_count(dic)}: fewer squares or a larger dictionary"
            )
        object.__setattr__(self, "dictionary", dic)

    def feature_ids(self) -> IntArray:
        """ChArUco corner ids ``0 .. (squares_x - 1) (squares_y - 1) - 1``, ``(N,)`` int64."""
        return np.arange((self.squares_x - 1) * (self.squares_y - 1), dtype=np.int64)

    def corners_m(self) -> FloatArray:
        """ChArUco corner positions in ``w``, ``(N, 2)`` m (north, east)."""
        r, c = np.divmod(self.feature_ids(), self.squares_x - 1)
        s = self.square_m
        x = self.squares_y * s / 2 - (r + 1) * s
        y = (c + 1) * s - self.squares_x * s / 2
        return np.stack([x, y], axis=1).astype(np.float64)


def _check_overlap(ids: IntArray, c: FloatArray, ext: FloatArray, hole: FloatArray) -> None:
    """Raise ValueError when two markers' prints (sides ``ext``) share interior points, unless
    one lies wholly inside the other's data-free centre (side ``hole``, 0 for none)."""
    d = np.abs(c[:, None, :] - c[None, :, :])  # (K, K, 2)
    reach = (ext[:, None] + ext[None, :]) / 2
    hit = np.all(d < reach[..., None] * (1 - 1e-9), axis=2)
    # j inside i's hole: |c_j - c_i| + ext_j / 2 <= hole_i / 2 along both axes
    inside = np.all(d + ext[None, :, None] / 2 <= hole[:, None, None] / 2 * (1 + 1e-9), axis=2)
    hit &= ~(inside | inside.T)
    np.fill_diagonal(hit, False)
    if hit.any():
        i, j = np.argwhere(hit)[0]
        raise ValueError(f"markers {int(ids[i])} and {int(ids[j])} overlap; space them apart")


def board_corners_m(centres_m: ArrayLike, sizes_m: ArrayLike) -> FloatArray:
    """Corners of square markers in ``w`` by the pinned layout convention (module docstring).

    Parameters
    ----------
    centres_m : (K, 2) array_like
        Marker centres ``(x, y)`` (north, east), m.
    sizes_m : (K,) array_like
        Black-square sides, m.

    Returns
    -------
    (K, 4, 2) float64
        Corners TL, TR, BR, BL: ``(x + s/2, y - s/2)``, ``(x + s/2, y + s/2)``,
        ``(x - s/2, y + s/2)``, ``(x - s/2, y - s/2)``.
    """
    c = np.asarray(centres_m, dtype=np.float64).reshape(-1, 1, 2)
    s = np.asarray(sizes_m, dtype=np.float64).reshape(-1, 1, 1)
    return c + s * _CORNER_OFFSETS[None]


def corner_feature_ids(marker_ids: ArrayLike) -> IntArray:
    """Feature ids of marker corners: ``4 * marker_id + corner``, ``(K, 4)`` int64.

    ``corner`` is 0..3 in OpenCV's order TL, TR, BR, BL; the ids are stable across sessions and
    unique for unique marker ids.
    """
    ids = np.asarray(marker_ids, dtype=np.int64).reshape(-1, 1)
    return ids * CORNERS_PER_MARKER + np.arange(CORNERS_PER_MARKER, dtype=np.int64)[None]


def _rotation_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """The smallest rotation ``R`` with ``R a = b`` for unit vectors (Rodrigues)."""
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1 + 1e-12:  # opposite: a half turn about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def place_c0(
    distance_m: float, normal_c0: ArrayLike, R_b_c: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Place the reference camera ``c0`` over a level pad from ``d0`` and ``n_c0``.

    ``c0`` is the camera of the body at ``(0, 0, -d0)``, yaw 0, with the mount ``R_b_c``, tilted
    by the smallest rotation that makes the pad normal appear as ``normal_c0`` in ``c0``:
    ``R_w_c0 = R_b_c R_t`` with ``R_t^T (R_b_c^T n_w) = n_c0`` (``n_w = (0, 0, 1)``). For the default
    ``n_c0`` and a down-looking mount ``R_t = I`` and ``R_w_c0 = R_b_c`` (the project default).

    Parameters
    ----------
    distance_m : float
        ``d0``, distance of ``c0`` to the pad plane, m.
    normal_c0 : (3,) array_like
        Pad normal in ``c0``, toward the pad (normalized here).
    R_b_c : (3, 3) array_like
        Camera mount.

    Returns
    -------
    R_w_c0 : (3, 3) float64
    p_w_c0 : (3,) float64
        ``(0, 0, -d0)``, m.
    """
    n = np.asarray(normal_c0, dtype=np.float64).ravel()
    n = n / np.linalg.norm(n)
    R_b_c = np.asarray(R_b_c, dtype=np.float64)
    n_level = R_b_c.T @ N_W_LEVEL  # the normal in the level camera
    R_t = _rotation_between(n, n_level)  # R_t n = n_level, so R_t^T n_level = n
    return R_b_c @ R_t, np.array([0.0, 0.0, -float(distance_m)])


def project_pad_points(xy_m: ArrayLike, R_w_c0: ArrayLike, p_w_c0: ArrayLike) -> FloatArray:
    """Normalized image points of pad-plane points seen from ``c0``: the reference's ``x0``.

    ``X_c0 = R_w_c0^T ((x, y, 0) - p_w_c0)`` and ``x0 = (X1 / X3, X2 / X3)``: undistorted, so the
    discrete estimator uses them exactly as the paper's reference image points (its eq. (6)).

    Parameters
    ----------
    xy_m : (M, 2) array_like
        Points on the pad plane ``z = 0`` of ``w``, m.
    R_w_c0 : (3, 3) array_like
    p_w_c0 : (3,) array_like
        Pose of ``c0`` in ``w``.

    Returns
    -------
    (M, 2) float64
        Normalized image points in ``c0``.

    Raises
    ------
    ValueError
        A point not in front of ``c0`` (depth <= 0); the message gives its index.
    """
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    X_w = np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=1)
    X_c = (X_w - np.asarray(p_w_c0, dtype=np.float64)) @ np.asarray(R_w_c0, dtype=np.float64)
    behind = X_c[:, 2] <= 1e-9
    if behind.any():
        raise ValueError(f"pad point {int(np.flatnonzero(behind)[0])} is not in front of c0")
    return X_c[:, :2] / X_c[:, 2:3]


#: Layouts of :func:`pad_layout` (``vislog pad --layout``).
LAYOUTS = ("nested", "grid")


@dataclass(frozen=True, slots=True, kw_only=True)
class PadLayout:
    """A printable pad: its board and where a print-scale ruler fits outside every quiet zone.

    Attributes
    ----------
    board : Board
        The markers; ``board.pad_size_m`` is the page's side.
    ruler_x_m : float
        North coordinate of the ruler's centre line in ``w``, m.
    ruler_y_m : (2,) float64
        East extent available to the ruler, ``(y_from, y_to)``, m (it runs west to east).
    ruler_room_m : float
        Height available for the bar and its label (along north), m, centred on ``ruler_x_m``.
    """

    board: Board
    ruler_x_m: float
    ruler_y_m: FloatArray
    ruler_room_m: float


def pad_layout(layout: str, size_m: float, dictionary: Family) -> PadLayout:
    """The default marker layouts of ``vislog pad`` for a square pad of side ``size_m``.

    Every marker keeps a white quiet zone of at least one of its own cells (``side / (bits + 2)``)
    to its neighbours, to the ruler and to the page edge. In units of ``S = size_m``:

    - ``"nested"`` (multi-size): four large markers, one per quadrant, side
      ``0.45 S (b + 2) / (b + 4)`` (``b`` the dictionary's bits; 0.36 S for 6x6 codes), for
      altitude; a centre marker of 0.1 S and, along the north/east/south/west arms, small ones of
      0.05 S at 0.12 S and medium ones of 0.1 S at 0.32 S from the centre, for the last metre and
      drift off centre. Ids 0-3 large (NW, NE, SE, SW), 4 centre, 5-8 small and 9-12 medium
      (N, E, S, W). The ruler lies in the east arm between the small and the medium marker.
    - ``"grid"``: 4 x 4 equal markers of side 0.15 S on a 0.25 S pitch, ids row by row from the
      north-west; the ruler lies in the gap between the middle rows.

    An AprilTag 3 family's tags take the place of the markers with their print where the
    marker's black square was (the sides above are the prints; the tag sizes are
    ``width_at_border / total_width`` of them) and its cells for the quiet zones.

    ``docs/cli.md`` ("vislog pad") gives the pixel sizes that justify them.

    Raises
    ------
    ValueError
        Unknown layout or dictionary, or a non-positive size.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
    S = float(size_m)
    if not np.isfinite(S) or S <= 0:
        raise ValueError("the pad size must be a positive number of metres")
    name = marker_family(dictionary)
    cells, border = marker_cells(name)
    shrink = border / cells  # detection square / print (1 for OpenCV's markers)
    if layout == "grid":
        pitch, side = 0.25, 0.15
        g = (np.arange(4) - 1.5) * pitch
        xs, ys = np.meshgrid(g[::-1], g, indexing="ij")  # rows from north, columns from west
        centres = np.stack([xs.ravel(), ys.ravel()], axis=1)
        sizes = np.full(16, side)
        q = side / cells
        ruler_y = np.array([-0.5 + q, 0.5 - q])
        room = pitch - side - 2 * q
    else:
        s_large = 0.45 * cells / (cells + 2)
        q_large = s_large / cells
        c_large = 0.05 + q_large + s_large / 2
        quad = np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]]) * c_large  # NW, NE, SE, SW
        arms = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.float64)  # N, E, S, W
        centres = np.concatenate([quad, [[0.0, 0.0]], 0.12 * arms, 0.32 * arms])
        sizes = np.concatenate([np.full(4, s_large), [0.1], np.full(4, 0.05), np.full(4, 0.1)])
        q = 0.1 / cells
        ruler_y = np.array([0.12 + 0.025 + q, 0.32 - 0.05 - q])
        room = 2 * 0.05  # the arm between the quadrants' quiet zones (half-width 0.05 + q_large)
    board = Board(
        dictionary=name,
        marker_ids=np.arange(centres.shape[0], dtype=np.int64),
        centres_m=centres * S,
        sizes_m=sizes * shrink * S,
        pad_size_m=S,
    )
    return PadLayout(board=board, ruler_x_m=0.0, ruler_y_m=ruler_y * S, ruler_room_m=room * S)


#: Levels of :func:`nested_layout`: tags inside tags.
NESTED_LEVELS = 3


def nested_layout(size_m: float, levels: int = NESTED_LEVELS) -> PadLayout:
    """A recursive pad of :data:`HOLE_FAMILY` tags (``vislog pad --nested``), side ``S``.

    Tag 0's print is ``0.9 S`` wide, centred on the pad's north part (its centre at
    ``x = 0.05 S``), tag size ``0.54 S``; tag ``k + 1``'s print fills tag ``k``'s data-free
    centre exactly (a fifth of its print: tag sizes ``0.54 S / 5^k``), all centred on tag 0's
    centre, ids ``0 .. levels - 1`` from the largest. The ruler lies in the strip of ``0.1 S``
    south of tag 0. With a 60° 640 px camera (554 px focal length) and at least 2.5 px a cell,
    a 1.2 m pad's tag 0 (cells of 0.108 m) decodes from 24 m, tag 1 (cells of 2.2 cm) from
    4.7 m, tag 2 (4.3 mm) from 0.95 m, down to the 0.05 m at which tag 2's print (4.3 cm) still
    fills a 60° view (``docs/cli.md``, "vislog pad").

    Raises
    ------
    ValueError
        A non-positive size, or fewer than 1 or more than 4 levels.
    """
    S = float(size_m)
    if not np.isfinite(S) or S <= 0:
        raise ValueError("the pad size must be a positive number of metres")
    if not 1 <= levels <= 4:
        raise ValueError("levels must be 1 to 4")
    printed, border = marker_cells(HOLE_FAMILY)
    prints = 0.9 * S / 5.0 ** np.arange(levels)
    centre = np.array([0.05 * S, 0.0])
    board = Board(
        dictionary=HOLE_FAMILY,
        marker_ids=np.arange(levels, dtype=np.int64),
        centres_m=np.tile(centre, (levels, 1)),
        sizes_m=prints * border / printed,
        pad_size_m=S,
    )
    return PadLayout(
        board=board,
        ruler_x_m=-0.45 * S,
        ruler_y_m=np.array([-0.4, 0.4]) * S,
        ruler_room_m=0.09 * S,
    )
