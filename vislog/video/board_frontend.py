"""Video front end for fiducial boards: OpenCV's ArUco/AprilTag detector plus KLT between detections.

Used by :func:`vislog.video.pipeline.track_frames` when the reference is a ``board:``
(``docs/conventions.md``, "Pads and boards"); no reference image is needed. Per frame:

1. **Detect** (every ``detect_every`` frames). An AprilTag 3 family (tagStandard41h12 ...,
   :data:`vislog.geometry.board.APRILTAG3_FAMILIES`) is decoded by the AprilTag C library
   (:func:`vislog.io.tags.apriltag_detector`: one detector for the board's family, full
   resolution, edge refinement), its corners reordered to TL, TR, BR, BL and moved to OpenCV's
   pixel centres; ids outside the board are dropped. Kalibr's AprilGrid tags (``tag36h11b2``)
   are decoded on the frame dilated by 3 x 3 (its corner squares touch the tags, which joins
   the white around a tag that the AprilTag 3 quad finder needs), their corners then refined on
   the frame by ``cornerSubPix`` (:meth:`BoardTracker._refine_x_corners`). An OpenCV
   dictionary is decoded by ``cv2.aruco.ArucoDetector`` with contour corner refinement
   (``CORNER_REFINE_CONTOUR``: lines fitted to each edge, intersected) and a low
   ``minMarkerPerimeterRate`` so that markers of about 12 px are still found; only the board's
   ids are kept. Each corner is then refined by ``cv2.cornerSubPix`` (OpenCV's
   ``CORNER_REFINE_SUBPIX`` window, relative to the marker's cells) where that stays within
   ``SUBPIX_AGREE_PX`` of the contour corner (:meth:`BoardTracker._refined`). Markers of the
   board that were not found
   are then looked for by ``refineDetectedMarkers`` among the rejected candidates, near where the
   found ones put them (with the calibration when its model is OpenCV's pinhole one).
2. **Track** with pyramidal KLT (``cv2.calcOpticalFlowPyrLK``, forward-backward check within
   ``fb_threshold_px``) the previous frame's corners of markers that the detector did not
   return in this frame (all of them between detections), for at most ``max_klt_frames``
   frames in a row since the marker was last detected, and only markers at least a KLT window
   (``lk_window_px``) wide, so that a marker missed for a frame or
   two keeps its tracks and the image velocities come from continuous tracks.
3. **Verify**: the homography from the reference points (``Reference.xy_c0``) to the frame's
   undistorted pixels (``cv2.findHomography`` with MAGSAC, ``ransac_threshold_px``) keeps the
   inliers; then each marker is checked against the homography of the others
   (:meth:`BoardTracker._consistent`). Fewer than 4 corners (one marker) give the status
   ``too_few_features``.

4. **Uncertainty**: each verified corner gets its pixel standard deviation ``sigma_px``,
   Förstner's corner covariance from the frame's gradients over the refinement's window and
   the frame's noise (:mod:`vislog.video.corner_sigma`; the window's half-side
   :meth:`BoardTracker.window_half`); the refinement weights each corner by ``1 / sigma_px²``.

Features are the marker corners, id ``4 * marker_id + corner`` (TL, TR, BR, BL), so a pad with
markers of several sizes is used at every height with whichever markers are in view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.board import Board, is_apriltag3, marker_cells
from vislog.geometry.camera import CameraModel
from vislog.io.tags import (
    APRILTAG_PIXEL_OFFSET,
    APRILTAG_TO_OPENCV,
    WIDE_BORDER,
    apriltag_detector,
    aruco_dictionary,
)
from vislog.video.corner_sigma import corner_sigma_px
from vislog.video.frontend import STATUS_OK, STATUS_TOO_FEW, FrameTracks, FrontEndConfig

__all__ = ["BoardConfig", "BoardTracker", "board_reference"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Fewest verified corners for a pose: one marker.
MIN_CORNERS = 4
#: ``cornerSubPix`` may move a contour corner this far, px; farther, the contour corner is kept
#: (about twice the contour corners' largest error on sharp frames).
SUBPIX_AGREE_PX = 2.0


@dataclass(frozen=True, slots=True)
class BoardConfig:
    """Settings of :class:`BoardTracker`.

    Attributes
    ----------
    detect_every : int
        Run the marker detector every this many frames (1: every frame); KLT in between.
    max_klt_frames : int
        Most frames a marker's corners are tracked by KLT alone since it was last detected.
    min_perimeter_rate : float
        ``DetectorParameters.minMarkerPerimeterRate``: the smallest marker perimeter as a
        fraction of the image's larger side (0.02: 12.8 px perimeter at 640 px).
    min_cell_px : float
        Markers whose cells span fewer pixels in the frame (mean side / (bits + 2)) are not
        used. Default 0: every marker that decodes, and whose corners pass the verification, is
        kept. At altitude the middle markers of a multi-size pad decode with cells of about
        1.5 px; their corners are less precise than a large marker's, but dropping them
        leaves a single square, whose pose is nearly two-fold ambiguous (on a rendered descent
        from 7 m: 1.5 m RMS at 6-7 m with them dropped, 0.24 m kept, against 1.07 m for
        ``ArucoDetector`` + ``solvePnP`` IPPE; ``tests/video/test_board_altitude.py``).
    ransac_threshold_px : float
        Homography inlier threshold of the verification, px. Looser than the image front end's:
        the corners of a marker 25 px wide are good to about a pixel, and a wrong marker (the
        only gross error, a mis-decoded id) is off by a marker's size.
    """

    detect_every: int = 1
    max_klt_frames: int = 5
    min_perimeter_rate: float = 0.02
    min_cell_px: float = 0.0
    ransac_threshold_px: float = 3.0

    def __post_init__(self) -> None:
        if self.detect_every < 1 or self.max_klt_frames < 0 or not 0 < self.min_perimeter_rate < 1:
            raise ValueError("detect_every >= 1, max_klt_frames >= 0, 0 < min_perimeter_rate < 1")


def board_reference(reference: Reference, camera: CameraModel) -> Reference:
    """The board reference with its reference pixels through ``camera`` (``with_pixels``)."""
    return reference.with_pixels(camera)


def _side_px(corners: FloatArray) -> float:
    """Mean side of a marker from its corners ``(4, 2)``, px."""
    return float(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1).mean())


class BoardTracker:
    """Marker corners of a board through a sequence of frames (module docstring).

    Parameters
    ----------
    reference : Reference
        With ``board`` and ``xy_c0`` set (a ``board:`` reference YAML).
    camera : CameraModel
        Calibration of the frames.
    config : FrontEndConfig
        KLT window, levels, forward-backward and homography thresholds.
    board_config : BoardConfig, optional
    """

    def __init__(
        self,
        reference: Reference,
        camera: CameraModel,
        config: FrontEndConfig,
        board_config: BoardConfig | None = None,
    ) -> None:
        import cv2

        if reference.board is None or reference.xy_c0 is None:
            raise ValueError("BoardTracker needs a board reference (board: in the YAML)")
        board: Board = reference.board
        self.camera = camera
        self.cfg = config
        self.bcfg = board_config or BoardConfig()
        self._apriltag = (
            apriltag_detector(board.dictionary) if is_apriltag3(board.dictionary) else None
        )
        if self._apriltag is None:
            dic = aruco_dictionary(board.dictionary)
            params = cv2.aruco.DetectorParameters()
            # contour corners (lines fitted to the marker's edges), then cornerSubPix from them
            # where it agrees (_refined): the saddle refinement drifts on a motion-blurred corner
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
            params.minMarkerPerimeterRate = self.bcfg.min_perimeter_rate
            self._detector = cv2.aruco.ArucoDetector(dic, params, cv2.aruco.RefineParameters())
            corners = board.corners_m()
            obj = np.concatenate([corners, np.zeros((*corners.shape[:2], 1))], axis=2)
            self._board = cv2.aruco.Board(
                list(obj.astype(np.float32)), dic, board.marker_ids.astype(np.int32).reshape(-1, 1)
            )
        self._marker_ids = board.marker_ids
        self._cells = marker_cells(board.dictionary)[1]
        self._wide_border = board.dictionary in WIDE_BORDER
        self._id_set = set(board.marker_ids.tolist())
        self._ref_xy = dict(zip(reference.feature_ids.tolist(), reference.xy_c0, strict=True))
        self._K = camera.K if camera.model in ("none", "plumb_bob", "rational_polynomial") else None
        self._D = camera.D if camera.D.size else np.zeros(5)
        self._prev_gray: NDArray[np.uint8] | None = None
        self._prev: dict[int, FloatArray] = {}  # marker id -> (4, 2) corners in the last frame
        self._age: dict[int, int] = {}  # marker id -> frames since it was last detected
        self._n = 0

    def _detect_apriltag(self, gray: NDArray[np.uint8]) -> dict[int, FloatArray]:
        """Board markers decoded by the AprilTag library: id -> corners TL, TR, BR, BL (4, 2)."""
        import cv2

        out: dict[int, FloatArray] = {}
        seen: set[int] = set()
        assert self._apriltag is not None
        img = np.ascontiguousarray(gray)
        if self._wide_border:  # Kalibr's corner squares touch the tags: part them first
            img = np.asarray(cv2.dilate(img, np.ones((3, 3), np.uint8)), dtype=np.uint8)
        for d in self._apriltag.detect(img):
            i = int(d.tag_id)
            if i not in self._id_set:
                continue
            if i in seen:  # the same id twice: neither can be told right
                out.pop(i, None)
                continue
            seen.add(i)
            c = np.asarray(d.corners, dtype=np.float64)[APRILTAG_TO_OPENCV]
            out[i] = c - APRILTAG_PIXEL_OFFSET
        if self._wide_border and out:
            out = self._refine_x_corners(gray, out)
        return out

    def _refine_x_corners(
        self, gray: NDArray[np.uint8], found: dict[int, FloatArray]
    ) -> dict[int, FloatArray]:
        """``cv2.cornerSubPix`` of Kalibr tags' corners on the undilated frame.

        A Kalibr tag's corner is the saddle where its black border meets a corner square (what
        Kalibr refines, with a window of half-side 2 px): found on the dilated frame about a
        pixel inside, it is refined here in a window of half-side one cell (2 to 5 px). A tag
        with a corner moved more than a cell (at least 1.5 px) is dropped.
        """
        import cv2

        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
        out: dict[int, FloatArray] = {}
        for i, c in found.items():
            cell = _side_px(c) / self._cells
            half = int(np.clip(round(cell), 2, 5))
            pts = c.astype(np.float32).reshape(-1, 1, 2).copy()
            ref = cv2.cornerSubPix(gray, pts, (half, half), (-1, -1), crit)
            r = np.asarray(ref, dtype=np.float64).reshape(4, 2)
            if np.max(np.linalg.norm(r - c, axis=1)) <= max(cell, 1.5):
                out[i] = r
        return out

    def _detect(self, gray: NDArray[np.uint8]) -> dict[int, FloatArray]:
        if self._apriltag is not None:
            return self._detect_apriltag(gray)
        corners, ids, rejected = self._detector.detectMarkers(gray)
        if ids is None or not len(ids):
            return {}
        keep = np.isin(ids.ravel(), self._marker_ids)
        corners = [c for c, k in zip(corners, keep, strict=True) if k]
        ids = ids[keep]
        if 0 < len(ids) < self._marker_ids.size:
            if self._K is not None:
                corners, ids, _, _ = self._detector.refineDetectedMarkers(
                    gray, self._board, corners, ids, rejected, self._K, self._D
                )
            else:
                corners, ids, _, _ = self._detector.refineDetectedMarkers(
                    gray, self._board, corners, ids, rejected
                )
        if ids is None:
            return {}
        found = {
            int(i): np.asarray(c, dtype=np.float64).reshape(4, 2)
            for c, i in zip(corners, np.asarray(ids).ravel(), strict=True)
            if int(i) in self._id_set
        }
        return self._refined(gray, found)

    def _refined(
        self, gray: NDArray[np.uint8], found: dict[int, FloatArray]
    ) -> dict[int, FloatArray]:
        """The markers' contour corners refined by ``cv2.cornerSubPix`` where it agrees.

        The window is OpenCV's for ``CORNER_REFINE_SUBPIX`` (half-width
        ``relativeCornerRefinmentWinSize`` = 0.3 of a cell, 1 to ``cornerRefinementWinSize`` = 5
        px; 30 iterations, 0.1 px). A corner that the refinement moves more than
        :data:`SUBPIX_AGREE_PX` from its contour corner keeps the contour corner. On sharp
        frames the saddle point is the more precise (the rendered 4X4 pad of
        ``benchmarks/bench_degradations.py``: median error 0.53 px against the contour
        corners' 0.70 px, whose largest error is 1.1-1.3 px, within the 2 px); on a
        motion-blurred frame the saddle point of a smeared corner drifts along the blur (10 px
        of blur: a tenth of the corners more than 3.8 px off), while the edges' intersection
        holds (a tenth more than 3.2 px, and consistent with one homography: 0.76 px against
        1.94 px at the 90th percentile of the residuals).
        """
        import cv2

        if not found:
            return found
        ms = list(found)
        c0 = np.concatenate([found[m] for m in ms])
        half = np.repeat(
            [int(np.clip(round(0.3 * _side_px(found[m]) / self._cells), 1, 5)) for m in ms], 4
        )
        out = c0.copy()
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1)
        for w in np.unique(half):
            k = half == w
            sub = cv2.cornerSubPix(
                gray, c0[k].astype(np.float32).reshape(-1, 1, 2), (int(w), int(w)), (-1, -1), crit
            ).reshape(-1, 2)
            agree = np.linalg.norm(sub - c0[k], axis=1) <= SUBPIX_AGREE_PX
            out[np.flatnonzero(k)[agree]] = sub[agree]
        return {m: out[4 * j : 4 * j + 4] for j, m in enumerate(ms)}

    def window_half(self, corners: FloatArray) -> IntArray:
        """Half-side (px) of the window each marker's corners are refined in, from the corners
        ``(K, 4, 2)`` of ``K`` markers: ``cornerSubPix``'s of :meth:`_refined` (0.3 of a cell,
        1 to 5 px), or of :meth:`_refine_x_corners` for Kalibr's tags (a cell, 2 to 5 px). The
        same window gives the corners' ``sigma_px`` (:mod:`vislog.video.corner_sigma`)."""
        c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
        side = np.sqrt(((c - c[:, [3, 0, 1, 2]]) ** 2).sum(axis=2)).mean(axis=1)
        cell = side / self._cells
        if self._wide_border:
            return np.clip(np.round(cell), 2, 5).astype(np.int64)
        return np.clip(np.round(0.3 * cell), 1, 5).astype(np.int64)

    def _klt(self, gray: NDArray[np.uint8], markers: list[int]) -> dict[int, FloatArray]:
        import cv2

        if self._prev_gray is None or not markers:
            return {}
        a = np.concatenate([self._prev[m] for m in markers]).astype(np.float32)
        win = (self.cfg.lk_window_px, self.cfg.lk_window_px)
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
        b, st, _ = cv2.calcOpticalFlowPyrLK(
            self._prev_gray, gray, a, None, winSize=win, maxLevel=self.cfg.lk_levels, criteria=crit
        )
        back, st2, _ = cv2.calcOpticalFlowPyrLK(
            gray, self._prev_gray, b, None, winSize=win, maxLevel=self.cfg.lk_levels, criteria=crit
        )
        h, w = gray.shape[:2]
        uv = np.asarray(b, dtype=np.float64).reshape(-1, 4, 2)
        fb = np.linalg.norm(np.asarray(back, np.float64) - a, axis=1).reshape(-1, 4)
        inside = (
            (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
        )
        ok = (st.reshape(-1, 4) == 1) & (st2.reshape(-1, 4) == 1) & (fb < self.cfg.fb_threshold_px)
        good = np.all(ok & inside, axis=1)  # a marker's four corners together, or none
        return {m: uv[k] for k, m in enumerate(markers) if good[k]}

    def _verify(self, fid: IntArray, uv: FloatArray) -> NDArray[np.bool_]:
        import cv2

        if fid.size < MIN_CORNERS:
            return np.zeros(fid.size, dtype=bool)
        x0 = np.array([self._ref_xy[int(i)] for i in fid])
        xu = self.camera.normalized_from_pixel(uv)
        f = float(np.sqrt(self.camera.fx * self.camera.fy))
        _, inl = cv2.findHomography(
            x0 * f, xu * f, cv2.USAC_MAGSAC, self.bcfg.ransac_threshold_px, maxIters=200
        )
        if inl is None:
            return np.zeros(fid.size, dtype=bool)
        keep = np.asarray(inl, dtype=bool).ravel()
        return keep & self._consistent(fid, x0 * f, xu * f, keep)

    def _consistent(
        self, fid: IntArray, a: FloatArray, b: FloatArray, keep: NDArray[np.bool_]
    ) -> NDArray[np.bool_]:
        """False on the corners of a marker that the other markers' homography does not place.

        Leave one marker out: the least-squares homography (normalized DLT with ``h33 = 1``,
        Hartley & Zisserman Alg. 4.2; every marker's fit at once from the shared normal
        equations, the whole board's minus the marker's own) of the other kept
        markers' corners ``a -> b`` (reference -> frame, px) predicts its corners; its worst
        corner residual ``e_m`` is compared with the markers' median ``e_med``. A marker with
        ``e_m > 3 e_med`` and ``e_m > 1 px`` is dropped (a marker whose quad followed an
        occluder's edge, or a corner that KLT carried off: a few pixels, within MAGSAC's
        threshold but not with the rest of the board). Needs three markers (with two, neither
        can be told wrong).
        """
        marker = fid // 4
        ms, inv = np.unique(marker[keep], return_inverse=True)
        out = np.ones(fid.size, dtype=bool)
        if ms.size < 3:
            return out
        pa, pb = a[keep], b[keep]
        ca, cb = pa.mean(axis=0), pb.mean(axis=0)
        sa = np.sqrt(2.0) / max(float(np.linalg.norm(pa - ca, axis=1).mean()), 1e-12)
        sb = np.sqrt(2.0) / max(float(np.linalg.norm(pb - cb, axis=1).mean()), 1e-12)
        x, y = ((pa - ca) * sa).T
        u, v = ((pb - cb) * sb).T
        one, zero = np.ones_like(x), np.zeros_like(x)
        # h33 = 1 (the normalized centroid maps near the normalized centroid)
        r1 = np.stack([x, y, one, zero, zero, zero, -u * x, -u * y], axis=1)
        r2 = np.stack([zero, zero, zero, x, y, one, -v * x, -v * y], axis=1)
        N = r1[:, :, None] * r1[:, None, :] + r2[:, :, None] * r2[:, None, :]  # (n, 8, 8)
        c = r1 * u[:, None] + r2 * v[:, None]  # (n, 8)
        onehot = (inv[None, :] == np.arange(ms.size)[:, None]).astype(np.float64)  # (K, n)
        N_m = (onehot @ N.reshape(-1, 64)).reshape(-1, 8, 8)
        c_m = onehot @ c
        h = np.linalg.solve(N.sum(axis=0)[None] - N_m, (c.sum(axis=0)[None] - c_m)[..., None])
        H = np.concatenate([h[..., 0], np.ones((ms.size, 1))], axis=1).reshape(-1, 3, 3)[inv]
        q = np.einsum("nij,nj->ni", H, np.column_stack([x, y, one]))
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.linalg.norm(q[:, :2] / q[:, 2:3] - np.column_stack([u, v]), axis=1) / sb
        worst = np.full(ms.size, np.inf)
        np.minimum.at(worst, inv, -np.nan_to_num(e, nan=np.inf))
        worst = -worst
        bad = ms[(worst > 3.0 * np.median(worst)) & (worst > 1.0)]
        out[np.isin(marker, bad)] = False
        return out

    def track(self, gray: NDArray[np.uint8]) -> FrameTracks:
        """The verified marker corners in ``gray`` (8-bit, the calibration's size)."""
        detect = self._n % self.bcfg.detect_every == 0 or not self._prev
        self._n += 1
        found = self._detect(gray) if detect else {}
        # KLT's translation model holds over its window only for a marker at least as wide:
        # smaller ones (kept when detected) wait for their next detection.
        stale = [
            m
            for m in self._prev
            if m not in found
            and self._age[m] < self.bcfg.max_klt_frames
            and _side_px(self._prev[m]) >= self.cfg.lk_window_px
        ]
        tracked = self._klt(gray, stale)
        for m in found:
            self._age[m] = 0
        for m in tracked:
            self._age[m] += 1
        uv_all = {
            m: c
            for m, c in {**tracked, **found}.items()
            if _side_px(c) >= self.bcfg.min_cell_px * self._cells
        }
        markers = sorted(uv_all)
        fid = np.repeat(np.array(markers, dtype=np.int64) * 4, 4) + np.tile(
            np.arange(4), len(markers)
        )
        uv = np.concatenate([uv_all[m] for m in markers]) if markers else np.zeros((0, 2))
        keep = self._verify(fid, uv)
        # a marker with any outlier corner is dropped whole
        bad = set((fid[~keep] // 4).tolist())
        sel = keep & ~np.isin(fid // 4, list(bad))
        self._prev_gray = gray
        self._prev = {m: uv_all[m] for m in markers if m not in bad}
        nan_h = np.full((3, 3), np.nan)
        if int(sel.sum()) < MIN_CORNERS:
            self._prev = {}
            return FrameTracks(
                feature_id=np.zeros(0, np.int64), uv_px=np.zeros((0, 2)), status=STATUS_TOO_FEW,
                H=nan_h, detected=detect,
            )  # fmt: skip
        half = np.repeat(self.window_half(uv), 4)  # uv: the markers' corners, four each
        sigma = corner_sigma_px(gray, uv[sel], half[sel])
        return FrameTracks(
            feature_id=fid[sel], uv_px=uv[sel], status=STATUS_OK, H=nan_h, detected=detect,
            sigma_px=sigma,
        )  # fmt: skip
