"""KLT on tiles: the front end's refinement step on small patches around the features only.

:class:`~vislog.video.frontend.PadTracker` refines its predicted feature positions by KLT from the
reference warped into the frame by the predicted homography to the frame itself (module docstring
of :mod:`vislog.video.frontend`, step 2). Warping and differentiating the whole region that holds
the features costs about one 640x480 image a frame when the pad fills the view, while KLT reads
only one window of ``lk_window_px`` squared around each of at most ``max_features`` points. When
the prediction is good (the last frame's points were found close to their predictions), KLT
needs no pyramid: its search at the base level alone reaches a few pixels. Then this module
does the same refinement on a **mosaic of tiles**: for feature ``i``, a square tile of side
``P = 2 (lk_window_px // 2 + 3 + margin_px)`` of the warped reference around its undistorted
prediction, and a tile of the same size of the frame around its distorted prediction, laid out
side by side in two mosaics (rows of at most 10 tiles, filled evenly); KLT (``maxLevel=0``) runs
from one mosaic to the other, forward and backward. A point found more than ``margin_px`` (either axis) from its prediction is refused,
so its window and the derivatives in it never read a neighbouring tile.

The warped tiles come from one ``cv2.remap`` of the reference pyramid level with the inverse of
the predicted homography evaluated on the mosaic's pixels (bilinear, border replicated, as the
whole-region warp), the frame tiles are copies of the frame (border replicated). Both are exact
samplings of what the whole-region path reads at those pixels, to OpenCV's 1/32-pixel
interpolation grid; only the KLT's pyramid (none here) differs, so the tracks agree with that
path's to a few hundredths of a pixel (``tests/video/test_klt_tiles.py``).

Shapes: points ``(n, 2)`` float64 frame pixels; images ``(h, w)`` uint8; homographies ``(3, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

__all__ = ["TileKLT", "tile_side"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Most tiles per mosaic row; the rows are then filled evenly (50 features: 5 rows of 10, no
#: unused tile to warp and differentiate).
_COLS = 10


def tile_side(window_px: int, margin_px: int) -> int:
    """Side ``P`` (px) of a tile: a KLT window, bilinear and derivative support, and the margin
    on each side of the tile's centre (module docstring)."""
    return 2 * (window_px // 2 + 3 + margin_px)


@dataclass(frozen=True, slots=True)
class TileKLT:
    """Forward-backward KLT on tile mosaics (module docstring).

    Attributes
    ----------
    window_px : int
        KLT window side (px).
    margin_px : int
        Farthest a point may be found from its prediction, px per axis.
    criteria : tuple
        ``cv2.calcOpticalFlowPyrLK`` termination criteria.
    """

    window_px: int
    margin_px: int
    criteria: tuple[int, int, float]
    _buffers: dict[tuple[Any, ...], Any] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def refine(
        self,
        ref_level: NDArray[np.uint8],
        H_level: FloatArray,
        gray: NDArray[np.uint8],
        p_u: FloatArray,
        p_d: FloatArray,
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """KLT of ``n`` points from the warped reference to the frame, and back.

        Parameters
        ----------
        ref_level : (h0, w0) uint8
            The reference image (pyramid level) to warp.
        H_level : (3, 3)
            Homography from ``ref_level``'s pixels to undistorted frame pixels.
        gray : (h, w) uint8
            The frame.
        p_u, p_d : (n, 2)
            Predicted undistorted (in the warped reference) and distorted (in the frame) pixels.

        Returns
        -------
        uv : (n, 2) float64
            Found (distorted) frame pixels.
        fb : (n,) float64
            Forward-backward distance, px.
        ok : (n,) bool
            Both KLT passes converged and the point stayed within ``margin_px`` of ``p_d``.
        """
        import cv2

        n = p_u.shape[0]
        P = tile_side(self.window_px, self.margin_px)
        c = P // 2
        rows = -(-n // _COLS)
        cols = -(-n // rows)
        # Integer tile origins, in frame pixels, of the warped-reference and the frame tiles.
        o_u = np.floor(p_u + 0.5).astype(np.int64) - c
        o_d = np.floor(p_d + 0.5).astype(np.int64) - c
        m_xy = self._mosaic_origins(n, cols, P)
        warp = self._warp_tiles(ref_level, H_level, o_u, rows, cols, P)
        crop = self._frame_tiles(gray, o_d, rows, cols, P)
        a = np.ascontiguousarray(p_u - o_u + m_xy, dtype=np.float32)
        b0 = np.ascontiguousarray(p_d - o_d + m_xy, dtype=np.float32)
        win = (self.window_px, self.window_px)
        b, st, _ = cv2.calcOpticalFlowPyrLK(
            warp, crop, a, b0.copy(), winSize=win, maxLevel=0, criteria=self.criteria,
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        )  # fmt: skip
        back, st2, _ = cv2.calcOpticalFlowPyrLK(
            crop, warp, b, a.copy(), winSize=win, maxLevel=0, criteria=self.criteria,
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        )  # fmt: skip
        b64 = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        back64 = np.asarray(back, dtype=np.float64).reshape(-1, 2)
        fb = np.hypot(back64[:, 0] - a[:, 0], back64[:, 1] - a[:, 1])
        lim = float(self.margin_px)
        ok = (
            (st.ravel() == 1) & (st2.ravel() == 1)
            & (np.abs(b64 - b0).max(axis=1) <= lim) & (np.abs(back64 - a).max(axis=1) <= lim)
        )  # fmt: skip
        return b64 - m_xy + o_d, fb, ok

    def _mosaic_origins(self, n: int, cols: int, P: int) -> NDArray[np.int64]:
        """``(n, 2)`` origins (x, y) of the first ``n`` tiles in a mosaic of ``cols`` tiles a
        row (cached)."""
        key = ("origins", n, cols, P)
        m = self._buffers.get(key)
        if m is None:
            k = np.arange(n)
            m = self._buffers[key] = np.column_stack([(k % cols) * P, (k // cols) * P])
            m.flags.writeable = False
        return m

    def _warp_tiles(
        self, ref_level: NDArray[np.uint8], H_level: FloatArray, o_u: NDArray[np.int64],
        rows: int, cols: int, P: int,
    ) -> NDArray[np.uint8]:  # fmt: skip
        """The mosaic of warped-reference tiles: ``(rows P, cols P)`` uint8.

        The maps are ``G (x, y, 1)`` for ``G`` ~ the inverse of ``H_level``, with the frame
        pixel ``(x, y) = o + (j, i)`` of tile pixel ``(i, j)``; per mosaic row ``r`` they are
        a row term ``G[:, 1] i`` plus a column term ``G (o_x + j, o_y, 1)`` that holds along
        the whole mosaic row (its ``cols`` tiles side by side), so each map is one broadcast
        sum of ``(P, 1)`` and ``(1, cols P)`` per mosaic row, in reused buffers."""
        import cv2

        n = o_u.shape[0]
        o = np.repeat(o_u[:1], rows * cols, axis=0)
        o[:n] = o_u
        G = _adjugate(H_level)  # the inverse up to scale: the maps are ratios
        t = np.arange(P, dtype=np.float64)
        ox = o[:, 0].reshape(rows, cols, 1) + t  # (rows, cols, P) frame x of each tile column
        oy = o[:, 1].reshape(rows, cols, 1).astype(np.float64)
        # (3, rows, 1, cols P): G . (x, o_y, 1) of every mosaic column; (3, 1, P, 1): G_1 i
        col = G[:, 0, None, None, None] * ox + (
            G[:, 1, None, None, None] * oy + G[:, 2, None, None, None]
        )
        col32 = col.astype(np.float32).reshape(3, rows, 1, cols * P)
        row32 = (G[:, 1, None] * t).astype(np.float32).reshape(3, 1, P, 1)
        key = ("maps", rows, cols, P)
        buf = self._buffers.get(key)
        if buf is None:
            buf = self._buffers[key] = np.empty((3, rows, P, cols * P), dtype=np.float32)
        np.add(col32, row32, out=buf)
        np.divide(buf[:2], buf[2], out=buf[:2])
        shape = (rows * P, cols * P)
        out = cv2.remap(
            ref_level, buf[0].reshape(shape), buf[1].reshape(shape), cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
        return np.asarray(out, dtype=np.uint8)

    @staticmethod
    def _frame_tiles(
        gray: NDArray[np.uint8], o_d: NDArray[np.int64], rows: int, cols: int, P: int
    ) -> NDArray[np.uint8]:
        """The mosaic of frame tiles (border replicated; unused tiles zero):
        ``(rows P, cols P)`` uint8. Tiles inside the frame are gathered in one indexing of the
        frame's ``P x P`` sliding windows; a tile that crosses the frame's edge reads clamped
        rows and columns (the edge replicated)."""
        h, w = gray.shape
        n = o_d.shape[0]
        x, y = o_d[:, 0], o_d[:, 1]
        inside = (x >= 0) & (y >= 0) & (x <= w - P) & (y <= h - P)
        tiles = np.zeros((rows * cols, P, P), dtype=np.uint8)
        if inside.all():
            tiles[:n] = _windows(gray, P)[y, x]
        else:
            k_in = np.flatnonzero(inside)
            if k_in.size:
                tiles[k_in] = _windows(gray, P)[y[k_in], x[k_in]]
            t = np.arange(P)
            for k in np.flatnonzero(~inside).tolist():
                ys = np.clip(int(y[k]) + t, 0, h - 1)
                xs = np.clip(int(x[k]) + t, 0, w - 1)
                tiles[k] = gray[ys[:, None], xs[None, :]]
        mosaic = tiles.reshape(rows, cols, P, P).transpose(0, 2, 1, 3)
        return np.ascontiguousarray(mosaic).reshape(rows * P, cols * P)


def _windows(gray: NDArray[np.uint8], P: int) -> NDArray[np.uint8]:
    """Read-only view ``(h - P + 1, w - P + 1, P, P)`` of every ``P x P`` window of ``gray``
    (``numpy.lib.stride_tricks.sliding_window_view``; built directly for a C-contiguous
    frame, where that function's checks cost more than the gather itself)."""
    h, w = gray.shape
    if not gray.flags.c_contiguous:
        return sliding_window_view(gray, (P, P))
    s0, s1 = gray.strides
    view = np.ndarray((h - P + 1, w - P + 1, P, P), np.uint8, gray, 0, (s0, s1, s0, s1))
    view.flags.writeable = False
    return view


def _adjugate(H: FloatArray) -> FloatArray:
    """The adjugate of a ``(3, 3)`` matrix, ``det(H) H^-1`` (scalar arithmetic: cheaper than
    ``numpy.linalg.inv`` for one matrix; a homography's inverse up to scale)."""
    (a, b, c), (d, e, f), (g, h, i) = H.tolist()
    return np.array(
        [
            [e * i - f * h, c * h - b * i, b * f - c * e],
            [f * g - d * i, a * i - c * g, c * d - a * f],
            [d * h - e * g, b * g - a * h, a * e - b * d],
        ]
    )
