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
side by side in two mosaics; KLT (``maxLevel=0``) runs from one mosaic to the other, forward and
backward. A point found more than ``margin_px`` (either axis) from its prediction is refused,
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

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["TileKLT", "tile_side"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_COLS = 8  # tiles per mosaic row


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
        cols = min(n, _COLS)
        # Integer tile origins, in frame pixels, of the warped-reference and the frame tiles.
        o_u = np.floor(p_u + 0.5).astype(np.int64) - c
        o_d = np.floor(p_d + 0.5).astype(np.int64) - c
        k = np.arange(n)
        m_xy = np.column_stack([(k % _COLS) * P, (k // _COLS) * P])  # tile origins in the mosaic
        warp = self._warp_tiles(ref_level, H_level, o_u, rows, cols, P)
        crop = self._frame_tiles(gray, o_d, m_xy, rows, cols, P)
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

    @staticmethod
    def _warp_tiles(
        ref_level: NDArray[np.uint8], H_level: FloatArray, o_u: NDArray[np.int64],
        rows: int, cols: int, P: int,
    ) -> NDArray[np.uint8]:  # fmt: skip
        """The mosaic of warped-reference tiles: ``(rows P, cols P)`` uint8."""
        import cv2

        n = o_u.shape[0]
        o = np.repeat(o_u[:1], rows * cols, axis=0)
        o[:n] = o_u
        o = o.reshape(rows, cols, 2).astype(np.float64)
        G = np.linalg.inv(H_level)
        t = np.arange(P, dtype=np.float64)
        fx = o[:, :, 0, None] + t  # (rows, cols, P) frame x of each tile column
        fy = (o[:, :, 1, None] + t).transpose(0, 2, 1)  # (rows, P, cols) frame y of each row
        shape = (rows * P, cols * P)

        def lin(r: FloatArray) -> NDArray[np.float32]:
            """``r . (x, y, 1)`` on the mosaic, ``(rows P, cols P)`` float32 (C order)."""
            ax = (r[0] * fx + r[2]).astype(np.float32)[:, None, :, :]  # (rows, 1, cols, P)
            by = np.ascontiguousarray(r[1] * fy, dtype=np.float32)[:, :, :, None]
            return np.add(ax, by).reshape(shape)  # (rows, P, cols, P): the mosaic's layout

        den = lin(G[2])
        mx = lin(G[0])
        mx /= den
        my = lin(G[1])
        my /= den
        out = cv2.remap(ref_level, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return np.asarray(out, dtype=np.uint8)

    @staticmethod
    def _frame_tiles(
        gray: NDArray[np.uint8], o_d: NDArray[np.int64], m_xy: NDArray[np.int64],
        rows: int, cols: int, P: int,
    ) -> NDArray[np.uint8]:  # fmt: skip
        """The mosaic of frame tiles (border replicated): ``(rows P, cols P)`` uint8."""
        import cv2

        h, w = gray.shape
        src: Any = gray
        pad = 0
        lo = int(o_d.min())
        hi_x, hi_y = int(o_d[:, 0].max()) + P, int(o_d[:, 1].max()) + P
        if lo < 0 or hi_x > w or hi_y > h:
            pad = max(-lo, hi_x - w, hi_y - h, 0)
            src = cv2.copyMakeBorder(gray, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        out = np.zeros((rows * P, cols * P), dtype=np.uint8)
        for (x, y), (mx, my) in zip((o_d + pad).tolist(), m_xy.tolist(), strict=True):
            out[my : my + P, mx : mx + P] = src[y : y + P, x : x + P]
        return out
