"""The simulated landing pad: an "H" plus texture corners, and a texture image for video.

All coordinates are in the pad frame ``w`` (NED, origin at the pad centre, x north/forward,
y east/right, z down); every feature lies on the pad surface ``z = 0``.

Layout (:func:`default_pad`, 36 features with fixed ids):

- ids 0-11: the 12 corners of a helipad "H" 1.5 m tall (along x) and 1.0 m wide (along y),
  stroke 0.25 m, in the order listed in ``docs/simulation-vision.md`` (see :func:`h_corners`).
- ids 12-19: a small centre marker on the cross bar: the X-corners of four 2x2 checkers at
  ``(+-0.06, +-0.06)`` m and four smaller ones at ``(+-0.03, 0)``, ``(0, +-0.03)`` m. They stay
  in view below 0.3 m camera height, where the H corners leave the image, down to about 0.05 m.
- ids 20-35: sixteen X-corners on a 2.0 m x 2.8 m rectangle around the H (x = +-1.0 m,
  y = +-1.4 m). They fill the reference image taken 2 m above the pad with the default
  640x480, f = 400 px camera (footprint 2.4 m x 3.2 m).

Why this pad: the reference-homography estimator can only use features that are in the stored
reference image, i.e. inside the 2.4 m x 3.2 m footprint at d0 = 2 m. Tilt and lateral
translation are nearly ambiguous when the target subtends a small angle (the H alone, 1.5 m seen
from 7 m, gives metre-level position errors at 2 px noise); spreading 16 corners over the whole
reference footprint more than doubles the baseline (2.8 m / 7 m = 0.4 rad at the start of the
flight), and the f = 400 px lens (77 x 62 deg) keeps the whole pattern in view from the 7 m
start at a 2.2 m lateral offset. See ``docs/simulation-vision.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vislog.geometry.board import Board

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Half-extents of the H (m): x1 = half height, x2 = half cross-bar, y1 = half width, y2 = inner.
H_X1, H_X2, H_Y1, H_Y2 = 0.75, 0.125, 0.5, 0.25


def h_corners() -> FloatArray:
    """The 12 corners of the "H" in ``w`` (m), ``(12, 3)``, in the order of ``docs/simulation-vision.md``."""
    x1, x2, y1, y2 = H_X1, H_X2, H_Y1, H_Y2
    xy = [
        (x1, -y1), (x1, -y2), (x2, -y2), (x2, y2), (x1, y2), (x1, y1),
        (-x1, y1), (-x1, y2), (-x2, y2), (-x2, -y2), (-x1, -y2), (-x1, -y1),
    ]  # fmt: skip
    out = np.zeros((12, 3))
    out[:, :2] = np.array(xy)
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Pad:
    """Landing-pad features.

    Attributes
    ----------
    feature_ids : (M,) int64
        Fixed, unique feature ids.
    points_w : (M, 3) float64
        Feature positions in the pad frame ``w``, m (``z = 0``).
    marker_half_m : (M,) float64
        Half-size of the 2x2 checker drawn around each X-corner in the texture (0 for the H
        corners, which are corners of the H polygon itself), m.
    half_extent_m : float
        Half side of the square textured pad, m (the texture covers ``|x|, |y| <= half_extent_m``).
    """

    feature_ids: IntArray
    points_w: FloatArray
    marker_half_m: FloatArray
    half_extent_m: float = 1.8

    def __post_init__(self) -> None:
        ids = np.asarray(self.feature_ids, dtype=np.int64).ravel()
        pts = np.asarray(self.points_w, dtype=np.float64).reshape(-1, 3)
        half = np.asarray(self.marker_half_m, dtype=np.float64).ravel()
        if pts.shape[0] != ids.shape[0] or half.shape[0] != ids.shape[0]:
            raise ValueError("pad feature_ids, points_w and marker_half_m differ in length")
        # A set of the ids, not np.unique: numpy 2's unique imports numpy.ma (10 ms) on first use.
        if len(set(ids.tolist())) != ids.size:
            raise ValueError("pad feature ids must be unique")
        if not np.allclose(pts[:, 2], 0.0):
            raise ValueError("pad features must lie on the pad surface z = 0")
        object.__setattr__(self, "feature_ids", ids)
        object.__setattr__(self, "points_w", pts)
        object.__setattr__(self, "marker_half_m", half)
        object.__setattr__(self, "half_extent_m", float(self.half_extent_m))

    @property
    def n_features(self) -> int:
        return int(self.feature_ids.shape[0])


def default_pad() -> Pad:
    """The 36-feature pad described in the module docstring."""
    centre = [(0.06, 0.06), (0.06, -0.06), (-0.06, -0.06), (-0.06, 0.06)]
    inner = [(0.03, 0.0), (0.0, -0.03), (-0.03, 0.0), (0.0, 0.03)]
    ring: list[tuple[float, float]] = []
    for x in (1.0, 0.5, 0.0, -0.5, -1.0):
        ring.append((x, -1.4))
    for x in (-1.0, -0.5, 0.0, 0.5, 1.0):
        ring.append((x, 1.4))
    for y in (-0.7, 0.0, 0.7):
        ring.append((1.0, y))
        ring.append((-1.0, y))
    xy = np.array(centre + inner + ring)
    pts = np.concatenate([h_corners(), np.column_stack([xy, np.zeros(len(xy))])])
    half = np.concatenate([np.zeros(12), np.full(4, 0.02), np.full(4, 0.008), np.full(16, 0.08)])
    return Pad(feature_ids=np.arange(pts.shape[0]), points_w=pts, marker_half_m=half)


def h_pattern_pad() -> Pad:
    """Only the 12 H corners (the paper's minimal pad; ill-conditioned far from the pad)."""
    return Pad(feature_ids=np.arange(12), points_w=h_corners(), marker_half_m=np.zeros(12))


def board_pad(board: Board) -> Pad:
    """The corners of a fiducial board's markers as a simulated pad (``vislog simulate --pad``).

    Feature ids are the board's corner ids ``4 * marker_id + corner`` (corner 0..3: TL, TR, BR,
    BL, :func:`vislog.geometry.board.corner_feature_ids`), points at the pinned layout's corner
    positions (:meth:`vislog.geometry.board.Board.corners_m`) on ``z = 0``; the textured square
    is the board's pad (``half_extent_m = pad_size_m / 2``). No checkers are painted
    (``marker_half_m = 0``): the video renders the markers themselves
    (:func:`vislog.io.outputs.simulation.board_texture`).
    """
    xy = board.corners_m().reshape(-1, 2)
    ids = board.feature_ids().ravel()
    return Pad(
        feature_ids=ids,
        points_w=np.column_stack([xy, np.zeros(len(xy))]),
        marker_half_m=np.zeros(len(ids)),
        half_extent_m=float(board.pad_size_m) / 2.0,
    )


# --------------------------------------------------------------------------------------------
# Texture image
# --------------------------------------------------------------------------------------------

#: Grey levels of the texture (uint8): background, H paint, checker dark and light squares.
BACKGROUND, H_PAINT, CHECK_DARK, CHECK_LIGHT = 70, 235, 10, 245


@dataclass(frozen=True, slots=True)
class TextureMapping:
    """Pixel <-> pad-metre mapping of a square pad texture image seen from above.

    The image top is north (+x), its right is east (+y). Pixel ``(u, v)`` = (column, row) with
    ``(0, 0)`` at the centre of the top-left pixel (OpenCV)::

        u = (y + L) / (2 L) * N - 0.5,    v = (L - x) / (2 L) * N - 0.5

    with ``L`` the half extent (m) and ``N`` the side (px).
    """

    size_px: int
    half_extent_m: float

    @property
    def px_per_m(self) -> float:
        return self.size_px / (2.0 * self.half_extent_m)

    def pixel_from_pad(self, xy_m: ArrayLike) -> FloatArray:
        """Pad points ``(..., 2)`` (x, y in m) -> texture pixels ``(..., 2)``."""
        xy = np.asarray(xy_m, dtype=np.float64)
        s, L = self.px_per_m, self.half_extent_m
        return np.stack([(xy[..., 1] + L) * s - 0.5, (L - xy[..., 0]) * s - 0.5], axis=-1)

    def pad_from_pixel(self, uv_px: ArrayLike) -> FloatArray:
        """Texture pixels ``(..., 2)`` -> pad points ``(..., 2)`` (x, y in m)."""
        uv = np.asarray(uv_px, dtype=np.float64)
        s, L = self.px_per_m, self.half_extent_m
        return np.stack([L - (uv[..., 1] + 0.5) / s, (uv[..., 0] + 0.5) / s - L], axis=-1)

    def matrix_pixel_from_pad(self) -> FloatArray:
        """``(3, 3)`` homography ``[u, v, 1]^T ~ M [x, y, 1]^T`` of :meth:`pixel_from_pad`."""
        s, L = self.px_per_m, self.half_extent_m
        return np.array([[0.0, s, L * s - 0.5], [-s, 0.0, L * s - 0.5], [0.0, 0.0, 1.0]])


def _h_intensity(x: FloatArray, y: FloatArray, dtype: type = np.float64) -> NDArray[Any]:
    """Grey level of the background and the "H" at pad points ``x, y`` (m), as ``dtype``."""
    ax, ay = np.abs(x), np.abs(y)
    in_h = (ax <= H_X1) & (((ay >= H_Y2) & (ay <= H_Y1)) | ((ax <= H_X2) & (ay <= H_Y2)))
    return np.where(in_h, dtype(H_PAINT), dtype(BACKGROUND))


def _paint_marker(
    img: NDArray[Any], x: FloatArray, y: FloatArray, px: float, py: float, half: float
) -> None:
    dx, dy = x - px, y - py
    inside = (np.abs(dx) <= half) & (np.abs(dy) <= half)
    light = (dx >= 0) == (dy >= 0)
    img[inside & light] = CHECK_LIGHT
    img[inside & ~light] = CHECK_DARK


def pad_intensity(pad: Pad, x: FloatArray, y: FloatArray) -> FloatArray:
    """Grey level (0-255, float) of the pad surface at pad points ``x, y`` (m), any shape.

    Background, the white "H", and a 2x2 checker (light in the ``(+x, +y)`` and ``(-x, -y)``
    quadrants) of half-size ``marker_half_m`` around every X-corner feature.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    img = _h_intensity(x, y)
    for (px, py, _), half in zip(pad.points_w, pad.marker_half_m, strict=True):
        if half > 0:
            _paint_marker(img, x, y, float(px), float(py), float(half))
    return img


def render_pad_texture(
    size_px: int, pad: Pad | None = None, supersample: int = 3
) -> NDArray[np.uint8]:
    """A grayscale top view of the pad (H, centre marker and checker X-corners).

    Parameters
    ----------
    size_px : int
        Side of the square image, px (covers ``|x|, |y| <= pad.half_extent_m``).
    pad : Pad, optional
        Defaults to :func:`default_pad`.
    supersample : int
        Samples per pixel per axis (box-filter anti-aliasing).

    Returns
    -------
    (size_px, size_px) uint8
        Use :class:`TextureMapping` ``(size_px, pad.half_extent_m)`` for pixel <-> metre.
    """
    if size_px < 8:
        raise ValueError(f"texture size must be at least 8 px, got {size_px}")
    pad = default_pad() if pad is None else pad
    mapping = TextureMapping(size_px, pad.half_extent_m)
    ss = max(1, int(supersample))
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    idx = np.arange(size_px, dtype=np.float64)
    # The grey levels are integers, so their sum over the samples is exact in integers (a
    # quarter of the float64 image's memory per layer: fewer fresh pages to fault in).
    acc = np.zeros((size_px, size_px), dtype=np.int32)
    s = mapping.px_per_m
    L = pad.half_extent_m
    for dv in offs:
        for du in offs:
            # Rows map to x, columns to y (separable): pad_from_pixel on the two axes.
            xs = L - (idx + dv + 0.5) / s  # (N,) x of each row
            ys = (idx + du + 0.5) / s - L  # (N,) y of each column
            layer = _h_intensity(xs[:, None], ys[None, :], np.int16)
            for (px, py, _), half in zip(pad.points_w, pad.marker_half_m, strict=True):
                if half <= 0:
                    continue
                # Only the rows and columns of the marker's bounding box.
                r = np.nonzero(np.abs(xs - px) <= half)[0]
                c = np.nonzero(np.abs(ys - py) <= half)[0]
                if r.size == 0 or c.size == 0:
                    continue
                sub = layer[r[0] : r[-1] + 1, c[0] : c[-1] + 1]
                _paint_marker(
                    sub, xs[r[0] : r[-1] + 1, None], ys[None, c[0] : c[-1] + 1], px, py, half
                )
            acc += layer
    mean = acc / (ss * ss)  # rounded and clipped in place: one float image, not three
    np.rint(mean, out=mean)
    np.clip(mean, 0, 255, out=mean)
    return mean.astype(np.uint8)
