"""Video front end: track the reference image's features in every frame of a video.

Every track carries the id of a feature of the reference image, so the output is a
:class:`~vislog.data.TrackLog` the planar estimators read directly (the reference pixel of a
track is where its id is in the reference image). The pad is planar, so each frame's pixels of
the reference features are related to their reference pixels by a homography ``H`` (paper
eq. 5, ``x ~ (R + T n^T / d0) x0``, in undistorted pixels ``K x``). The front end estimates
that homography and uses it three times: to predict, to refine and to reject.

Per frame, while the pad is tracked:

1. **Predict** ``H_pred`` from the last two frames' homographies (constant motion:
   ``H_k = H_{k-1} H_{k-2}^{-1} H_{k-1}``).
2. **Warp** the (undistorted) reference image into the frame with ``H_pred`` (from the level of
   a reference image pyramid that matches the frame's scale, against aliasing) and **refine** the
   predicted feature positions by pyramidal KLT (``cv2.calcOpticalFlowPyrLK``) from the warped
   reference to the frame, with a **forward-backward check** (back from the frame to the warped
   reference, within ``fb_threshold_px``). Tracking against the reference, rather than frame to
   frame, does not drift. While the prediction holds (the last frame's inliers within 3 px of
   theirs), the warp and KLT run on tiles around the features at the pyramid's base level only
   (:mod:`vislog.video.klt_tiles`, ``FrontEndConfig.tile_klt``), over the features' whole region
   with every level otherwise and when the tiles keep too few points.
3. **Reject outliers**: fit the homography reference -> frame to the refined points with
   ``cv2.findHomography(USAC_MAGSAC)``; points farther than ``ransac_threshold_px`` from it
   are dropped. Fewer than ``min_features`` inliers: the frame gets the status
   ``too_few_features`` (pad out of view, or too little of it visible) and the pad is lost.

When the pad is lost (and in the first frame) it is **(re-)detected** by descriptor matching:
ORB features of the frame against banks of ORB features of the reference image resized to a
set of scales (``detect_scales``: the pad may be several times smaller in the video than in
the reference), each frame feature with its ``k = 3`` nearest reference descriptors (no ratio
test: a landing pad repeats its markers, and a ratio test discards exactly those), and up to
three successive MAGSAC homographies on the remaining candidates. Each hypothesis is checked
photometrically: the zero-mean normalized cross-correlation of the frame and the reference
warped by it must reach ``min_zncc`` (this rejects homographies that map one marker of a
repetitive pad onto another). Among the hypotheses within 0.1 of the best correlation, the one
whose in-plane rotation is closest to the last tracked one (to the reference's at the start)
wins, and a re-detection more than ``max_turn_deg`` from the last tracked rotation is refused:
a pad with a 180-degree symmetry (as the simulator's) has two equally good homographies, and
this picks the continuous one. The detected homography is then refined and verified by steps
2-3 in the same frame. (The backward KLT of step 2 starts at the reference point and uses one
pyramid level: a consistent track returns within ``fb_threshold_px``.)

Lens distortion: homographies live in undistorted pixels (``K`` times the normalized
coordinates of :class:`~vislog.geometry.camera.CameraModel`); the reference image is
undistorted once, and the KLT start point in the frame is the distorted prediction, so the
output pixels are the measured (distorted) ones the estimators expect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.camera import CameraModel
from vislog.video.klt_tiles import TileKLT

__all__ = [
    "NO_FEATURE_ID",
    "STATUS_DECODE_FAILED",
    "STATUS_NAMES",
    "FrameTracks",
    "FrontEndConfig",
    "PadTracker",
    "detect_reference_features",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Feature id of the placeholder observation (NaN pixels) of a frame in which no feature was
#: tracked: it keeps the frame (and its time) in the track log, so the estimators give it a
#: ``too_few_points`` row; it matches no reference id.
NO_FEATURE_ID = -1

#: Per-frame tracker status codes -> table strings. ``STATUS_DECODE_FAILED`` is set by the frame
#: source (an image message of a recording that could not be decoded), never by the tracker.
STATUS_OK = 0
STATUS_TOO_FEW = 1
STATUS_DECODE_FAILED = 2
STATUS_NAMES = ("ok", "too_few_features", "image_decode_failed")

#: KLT on tiles (:mod:`vislog.video.klt_tiles`): the farthest a point may be found from its
#: prediction (px per axis), and the farthest the last frame's inliers may have been from theirs
#: for the next frame to be refined on tiles, and the farthest a tile result's own inliers may
#: be from their predictions for it to be kept (half of it: room for a change of motion).
_TILE_MARGIN_PX = 6
_TRUST_PX = _TILE_MARGIN_PX / 2.0


@dataclass(frozen=True, slots=True, kw_only=True)
class FrontEndConfig:
    """Parameters of the front end (module docstring for their roles).

    Attributes
    ----------
    max_features : int
        Reference features detected in the reference image (when its YAML lists none) and the
        most tracked per frame.
    min_features : int
        Homography inliers needed to call the pad tracked in a frame.
    lk_window_px, lk_levels : int
        KLT window side (px) and pyramid levels above the base (the backward check uses one).
    fb_threshold_px : float
        Forward-backward KLT check, px.
    ransac_threshold_px : float
        Homography inlier threshold (MAGSAC), undistorted px.
    detect_scales : tuple of float
        Scales of the reference image for the descriptor banks of (re-)detection.
    redetect_every : int
        While the pad is lost, try to re-detect it every this many frames.
    min_zncc : float
        Least normalized cross-correlation between a frame and the reference warped by a
        detected homography (photometric check of a detection).
    max_turn_deg : float
        A re-detection may differ from the last tracked in-plane rotation by at most this.
    heading_prior : bool
        Hold the first detection to ``max_turn_deg`` of the reference image's in-plane rotation
        too (the camera's heading relative to the pad is roughly known at the start, e.g. from
        a compass). Without it (the default) the first detection may take any rotation, and on
        a pad with a 180-degree symmetry it can lock onto the mirror solution.
    feature_quality, feature_min_distance_px : float
        ``cv2.goodFeaturesToTrack`` parameters of the reference feature detection.
    tile_klt : bool
        Refine on tiles around the features, at the pyramid's base level, while the
        constant-motion prediction holds (:mod:`vislog.video.klt_tiles`; the whole region with
        ``lk_levels`` levels when it does not, and as a fallback). False: always the whole
        region, as versions before the tiles.
    """

    max_features: int = 50
    min_features: int = 8
    lk_window_px: int = 21
    lk_levels: int = 3
    fb_threshold_px: float = 0.5
    ransac_threshold_px: float = 1.0
    detect_scales: tuple[float, ...] = (1.0, 0.7, 0.5, 0.35, 0.25)
    redetect_every: int = 1
    min_zncc: float = 0.6
    max_turn_deg: float = 90.0
    heading_prior: bool = False
    feature_quality: float = 0.01
    feature_min_distance_px: float = 20.0
    tile_klt: bool = True

    def __post_init__(self) -> None:
        if self.max_features < 4:
            raise ValueError("max_features must be at least 4")
        if self.min_features < 4:
            raise ValueError("min_features must be at least 4 (a homography needs 4 points)")
        if self.lk_window_px < 5 or self.lk_levels < 0 or self.redetect_every < 1:
            raise ValueError("lk_window_px >= 5, lk_levels >= 0 and redetect_every >= 1 needed")


@dataclass(frozen=True, slots=True)
class FrameTracks:
    """What the tracker found in one frame.

    Attributes
    ----------
    feature_id : (n,) int64
        Reference ids of the verified tracks (empty when ``status`` is not ``ok``).
    uv_px : (n, 2) float64
        Their measured (distorted) pixels in the frame.
    status : int
        ``STATUS_OK`` or ``STATUS_TOO_FEW``.
    H : (3, 3) float64
        Homography reference -> frame in undistorted pixels (NaN when lost).
    detected : bool
        True when descriptor (re-)detection ran in this frame.
    sigma_px : (n,) float64 or None
        Pixel standard deviation of each track, px (:mod:`vislog.video.corner_sigma`); None
        from a front end that gives none.
    """

    feature_id: IntArray
    uv_px: FloatArray
    status: int
    H: FloatArray
    detected: bool
    sigma_px: FloatArray | None = None


def detect_reference_features(
    image: NDArray[np.uint8], config: FrontEndConfig = FrontEndConfig()
) -> tuple[IntArray, FloatArray]:
    """Corners of the reference image to track: ids ``0..M-1`` and pixels ``(M, 2)``.

    Shi-Tomasi corners (``cv2.goodFeaturesToTrack``, strongest first, at least
    ``feature_min_distance_px`` apart, at least a KLT window from the border) refined to
    sub-pixel accuracy by ``cv2.cornerSubPix``.
    """
    import cv2

    gray = _gray(image)
    h, w = gray.shape
    margin = config.lk_window_px // 2 + 2
    mask = np.zeros_like(gray)
    mask[margin : h - margin, margin : w - margin] = 255
    pts = cv2.goodFeaturesToTrack(
        gray,
        maxCorners=int(config.max_features),
        qualityLevel=float(config.feature_quality),
        minDistance=float(config.feature_min_distance_px),
        mask=mask,
        blockSize=7,
    )
    if pts is None or len(pts) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 2))
    pts = cv2.cornerSubPix(
        gray,
        np.ascontiguousarray(pts, dtype=np.float32),
        (5, 5),
        (-1, -1),
        (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.01),
    )
    uv = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    return np.arange(uv.shape[0], dtype=np.int64), uv


def _gray(image: NDArray[Any]) -> NDArray[np.uint8]:
    import cv2

    img = np.asarray(image)
    if img.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        img = cv2.cvtColor(img, code)
    if img.dtype != np.uint8:
        raise ValueError("the reference image must be 8-bit")
    return np.ascontiguousarray(img)


def _apply_h(H: FloatArray, uv: FloatArray) -> FloatArray:
    """``uv' ~ H [uv, 1]``: ``(3, 3), (n, 2) -> (n, 2)``."""
    X = uv @ H[:, :2].T + H[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return X[:, :2] / X[:, 2:3]


def _jacobian(H: FloatArray, c: FloatArray) -> tuple[float, float, float, float]:
    """2x2 Jacobian ``(J00, J01, J10, J11)`` of ``uv -> H uv`` at the point ``c`` (scalar
    arithmetic: called a few times a frame, where numpy's per-call cost dominates)."""
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H.tolist()
    cx, cy = float(c[0]), float(c[1])
    x2 = h20 * cx + h21 * cy + h22
    u = (h00 * cx + h01 * cy + h02) / x2
    v = (h10 * cx + h11 * cy + h12) / x2
    return (h00 - u * h20) / x2, (h01 - u * h21) / x2, (h10 - v * h20) / x2, (h11 - v * h21) / x2


def _inv3(H: FloatArray) -> FloatArray:
    """The inverse of a ``(3, 3)`` matrix by its adjugate (scalar arithmetic: one matrix a
    frame, where ``numpy.linalg.inv``'s per-call cost dominates); inf/NaN when singular."""
    (a, b, c), (d, e, f), (g, h, i) = H.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    r = 1.0 / det if det != 0.0 else math.inf
    return np.array(
        [
            [A * r, (c * h - b * i) * r, (b * f - c * e) * r],
            [B * r, (a * i - c * g) * r, (c * d - a * f) * r],
            [C * r, (b * g - a * h) * r, (a * e - b * d) * r],
        ]
    )


def _jacobian_det(H: FloatArray, c: FloatArray) -> float:
    a, b, c_, d = _jacobian(H, c)
    return a * d - b * c_


def _roi(uv: FloatArray, margin: int, w: int, h: int) -> tuple[int, int, int, int]:
    """Integer box ``x0, y0, x1, y1`` around the points ``(n, 2)``, grown by ``margin``."""
    x0 = max(math.floor(float(uv[:, 0].min())) - margin, 0)
    y0 = max(math.floor(float(uv[:, 1].min())) - margin, 0)
    x1 = min(math.ceil(float(uv[:, 0].max())) + margin + 1, w)
    y1 = min(math.ceil(float(uv[:, 1].max())) + margin + 1, h)
    return x0, y0, x1, y1


def _rotation_angle(H: FloatArray, c: FloatArray) -> float:
    a, b, c_, d = _jacobian(H, c)
    return math.atan2(c_ - b, a + d)


def _plausible(H: FloatArray | None, c: FloatArray) -> bool:
    """A homography that keeps orientation and scales the reference by 1/50..50."""
    if H is None:
        return False
    rows = H.tolist()
    if not math.isfinite(sum(rows[0] + rows[1] + rows[2])):
        return False
    h20, h21, h22 = rows[2]
    if abs(h20 * float(c[0]) + h21 * float(c[1]) + h22) < 1e-12:
        return False
    a, b, c_, d = _jacobian(H, c)
    det = a * d - b * c_
    if det <= 0:
        return False
    # Singular values of the 2x2 Jacobian in closed form: s0^2, s1^2 = (q +- sqrt(q^2 - 4 det^2)) / 2.
    q = a * a + b * b + c_ * c_ + d * d
    r = math.sqrt(max(q * q - 4.0 * det * det, 0.0))
    s0 = math.sqrt((q + r) / 2.0)
    s1 = det / s0
    return bool(s1 > 2e-2 and s0 < 50.0 and s0 / s1 < 8.0)


@dataclass
class _Bank:
    uv: NDArray[np.float32]  # (m, 2) reference pixels (undistorted)
    desc: NDArray[np.uint8]


@dataclass
class PadTracker:
    """Tracks the reference features frame by frame (module docstring for the method).

    Parameters
    ----------
    reference_image : (h0, w0) or (h0, w0, 3) uint8
        The stored reference image (same camera as the video).
    feature_ids : (M,) int64
        Ids of the reference features.
    uv_px : (M, 2) float64
        Their (distorted) pixels in the reference image.
    camera : CameraModel
        Intrinsics of the camera (reference image and video).
    config : FrontEndConfig
    """

    reference_image: NDArray[np.uint8]
    feature_ids: IntArray
    uv_px: FloatArray
    camera: CameraModel
    config: FrontEndConfig = field(default_factory=FrontEndConfig)

    def __post_init__(self) -> None:
        import cv2

        cfg = self.config
        ref = _gray(self.reference_image)
        self._distorted = bool(self.camera.has_distortion)
        K = np.asarray(self.camera.K, dtype=np.float64)
        self._K = K
        if self._distorted:
            D = np.asarray(self.camera.D, dtype=np.float64)
            if self.camera.model == "equidistant":
                und = cv2.fisheye.undistortImage(ref, K, D, Knew=K)
            else:
                und = cv2.undistort(ref, K, D)
            ref = np.asarray(und, dtype=np.uint8)
        self._ref_levels: list[NDArray[np.uint8]] = [np.ascontiguousarray(ref)]
        for _ in range(5):
            lv = self._ref_levels[-1]
            if min(lv.shape) < 64:
                break
            self._ref_levels.append(np.asarray(cv2.pyrDown(lv), dtype=np.uint8))
        self.feature_ids = np.asarray(self.feature_ids, dtype=np.int64).ravel()
        uv = np.asarray(self.uv_px, dtype=np.float64).reshape(-1, 2)
        self._ref_uv = self._undistort(uv)  # (M, 2) undistorted reference pixels
        h0, w0 = ref.shape
        self._ref_center = np.array([(w0 - 1) / 2.0, (h0 - 1) / 2.0])
        # Distance of each feature to the reference border (ref px): the KLT window must see
        # enough of the warped reference.
        r = self._ref_uv
        self._border_dist = np.minimum.reduce(
            [r[:, 0], r[:, 1], (w0 - 1) - r[:, 0], (h0 - 1) - r[:, 1]]
        )
        self._orb = cv2.ORB_create(  # type: ignore[attr-defined,unused-ignore]
            nfeatures=1500, scaleFactor=1.2, nlevels=3, edgeThreshold=15, patchSize=15,
            fastThreshold=10,
        )  # fmt: skip
        self._banks: list[_Bank] = []
        for s in cfg.detect_scales:
            img = (
                ref if s == 1.0 else cv2.resize(ref, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
            )
            img = cv2.GaussianBlur(img, (0, 0), 0.7)
            kps, desc = self._orb.detectAndCompute(img, None)
            if desc is None or len(kps) < 4:
                continue
            pts = np.array([k.pt for k in kps], dtype=np.float32) / np.float32(s)
            self._banks.append(_Bank(pts, desc))
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self._H_hist: list[FloatArray] = []  # homographies of the last consecutive frames
        self._last_angle = _rotation_angle(np.eye(3), self._ref_center)
        self._since_try = 0
        self._tracked_before = False
        self._lk_criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.01)
        self._tiles = TileKLT(cfg.lk_window_px, _TILE_MARGIN_PX, self._lk_criteria)
        self._tiles_next = False

    # ---------------------------------------------------------------------------------------
    # pixel conversions

    def _undistort(self, uv: FloatArray) -> FloatArray:
        if not self._distorted or uv.shape[0] == 0:
            return uv
        xy = self.camera.normalized_from_pixel(uv)
        K = self._K
        return np.stack(
            [K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2], K[1, 1] * xy[:, 1] + K[1, 2]], -1
        )

    def _distort(self, uv_u: FloatArray) -> FloatArray:
        if not self._distorted or uv_u.shape[0] == 0:
            return uv_u
        K = self._K
        y = (uv_u[:, 1] - K[1, 2]) / K[1, 1]
        x = (uv_u[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return np.asarray(self.camera.pixel_from_normalized(np.stack([x, y], -1)))

    # ---------------------------------------------------------------------------------------

    @property
    def tracking(self) -> bool:
        """True while the pad is tracked (the last frame had enough inliers)."""
        return bool(self._H_hist)

    def track(self, gray: NDArray[np.uint8]) -> FrameTracks:
        """Process one grayscale frame ``(height, width)`` (module docstring, steps 1-3)."""
        detected = False
        H_pred: FloatArray | None = None
        if self._H_hist:
            H1 = self._H_hist[-1]
            H_pred = H1
            if len(self._H_hist) >= 2:
                Hp = H1 @ _inv3(self._H_hist[-2]) @ H1
                if _plausible(Hp, self._ref_center):
                    H_pred = Hp / Hp[2, 2]
        else:
            if self._since_try % self.config.redetect_every == 0:
                H_pred = self._detect(gray)
                detected = True
            self._since_try += 1
        levels = self.config.lk_levels
        # Tiles when the last frame's points were found near their constant-motion predictions
        # (klt_tiles module docstring); the whole region with every level if they fail.
        tiles = self._tiles_next and len(self._H_hist) >= 2 and H_pred is not None
        result = None if H_pred is None else self._refine(gray, H_pred, levels, tiles)
        if result is None and tiles and H_pred is not None:
            result = self._refine(gray, H_pred, levels)
        if result is None and not detected and H_pred is not None:
            # Tracking failed (fast motion, occlusion): try a re-detection in the same frame.
            self._H_hist.clear()
            H_det = self._detect(gray)
            detected = True
            result = None if H_det is None else self._refine(gray, H_det, self.config.lk_levels)
        if result is None:
            self._H_hist.clear()
            return FrameTracks(
                np.zeros(0, np.int64), np.zeros((0, 2)), STATUS_TOO_FEW,
                np.full((3, 3), np.nan), detected,
            )  # fmt: skip
        ids, uv, H, miss = result
        self._tiles_next = self.config.tile_klt and miss <= _TRUST_PX
        self._H_hist = [*self._H_hist[-1:], H]
        self._last_angle = _rotation_angle(H, self._ref_center)
        self._tracked_before = True
        self._since_try = 0
        return FrameTracks(ids, uv, STATUS_OK, H, detected)

    def _refine(
        self, gray: NDArray[np.uint8], H_pred: FloatArray, levels: int, tiles: bool = False
    ) -> tuple[IntArray, FloatArray, FloatArray, float] | None:
        """Steps 2-3: KLT against the warped reference (``levels`` pyramid levels over the
        features' region, or with ``tiles`` on tiles around them at the base level only:
        :mod:`vislog.video.klt_tiles`), MAGSAC homography. Returns the ids, pixels and
        homography of the inliers and their largest distance (px, per axis) from their
        predictions; None if lost, and on tiles also when that distance exceeds the tiles'
        trust."""
        import cv2

        cfg = self.config
        h, w = gray.shape
        # frame px per ref px
        scale = math.sqrt(max(abs(_jacobian_det(H_pred, self._ref_center)), 1e-12))
        top = len(self._ref_levels) - 1
        level = min(max(math.floor(math.log2(max(1.0 / scale, 1.0))), 0), top)
        p_u = _apply_h(H_pred, self._ref_uv)  # predicted, undistorted frame px
        p_d = self._distort(p_u)
        half = cfg.lk_window_px / 2.0 + 1.0
        # At least a quarter window of reference image around each feature (the KLT window
        # beyond the reference's edge sees its replicated border; outliers are rejected below).
        # Both predictions (n, 4) within [half, size - 1 - half] (a NaN or inf fails a bound).
        edge = cfg.lk_window_px / 4.0
        both = np.concatenate([p_d, p_u], axis=1)
        hi = np.array([w - 1 - half, h - 1 - half, w - 1 - half, h - 1 - half])
        vis = ((both >= half) & (both <= hi)).all(axis=1) & (self._border_dist * scale >= edge)
        sel = np.flatnonzero(vis)[: cfg.max_features]
        if sel.size < cfg.min_features:
            return None
        # H_pred diag(2^level, 2^level, 1): reference pyramid level px -> frame px
        H_level = H_pred * np.array([2.0**level, 2.0**level, 1.0])
        if tiles:
            uv, fb, ok = self._tiles.refine(
                self._ref_levels[level], H_level, gray, p_u[sel], p_d[sel]
            )
        else:
            uv, fb, ok = self._klt_region(
                gray, self._ref_levels[level], H_level, p_u[sel], p_d[sel], levels
            )
        ok &= (fb < cfg.fb_threshold_px) & ((uv >= 0) & (uv <= [w - 1, h - 1])).all(axis=1)
        if int(ok.sum()) < cfg.min_features:
            return None
        idx = sel[ok]
        uv = uv[ok]
        src = self._ref_uv[idx]
        dst = self._undistort(uv)
        H, inl = cv2.findHomography(
            src, dst, cv2.USAC_MAGSAC, cfg.ransac_threshold_px, maxIters=1000, confidence=0.999
        )
        if H is None or inl is None:
            return None
        keep = np.asarray(inl).ravel().astype(bool)
        Hf = np.asarray(H, dtype=np.float64)
        if int(keep.sum()) < cfg.min_features or not _plausible(Hf, self._ref_center):
            return None
        miss = float(np.abs(uv[keep] - p_d[idx[keep]]).max())
        if tiles and miss > _TRUST_PX:
            # The motion changed by more than the tiles are trusted for: a point that moved
            # beyond the tile margin may have been caught by a false minimum inside it, and a
            # rigid pad's false minima can be consistent enough for MAGSAC. The pyramid decides.
            return None
        return self.feature_ids[idx[keep]], uv[keep], Hf / Hf[2, 2], miss

    def _klt_region(
        self, gray: NDArray[np.uint8], ref_level: NDArray[np.uint8], H_level: FloatArray,
        p_u: FloatArray, p_d: FloatArray, levels: int,
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:  # fmt: skip
        """KLT of the points ``(n, 2)`` over the region of interest that holds them: found
        frame pixels ``(n, 2)``, forward-backward distances ``(n,)`` px, converged ``(n,)``."""
        import cv2

        cfg = self.config
        h, w = gray.shape
        # Work on a region of interest only (KLT needs equal image sizes): around the
        # undistorted predictions (warped reference) and the distorted ones (frame), with
        # room for the KLT search.
        margin = (cfg.lk_window_px // 2 + 2) * 2**levels
        x0, y0, x1, y1 = _roi(np.concatenate([p_u, p_d]), margin, w, h)
        T = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        warp = cv2.warpPerspective(
            ref_level, T @ H_level, (x1 - x0, y1 - y0),
            flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
        crop = gray[y0:y1, x0:x1]
        win = (cfg.lk_window_px, cfg.lk_window_px)
        off = np.array([x0, y0], dtype=np.float64)
        a = np.ascontiguousarray(p_u - off, dtype=np.float32)
        b0 = np.ascontiguousarray(p_d - off, dtype=np.float32)
        b, st, _ = cv2.calcOpticalFlowPyrLK(
            warp, crop, a, b0, winSize=win, maxLevel=levels,
            criteria=self._lk_criteria, flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        )  # fmt: skip
        # Backward from the found point, started at the reference point: a consistent track
        # returns there within fb_threshold_px, so one pyramid level above the base suffices.
        back, st2, _ = cv2.calcOpticalFlowPyrLK(
            crop, warp, b, a.copy(), winSize=win, maxLevel=min(levels, 1),
            criteria=self._lk_criteria, flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        )  # fmt: skip
        uv = np.asarray(b, dtype=np.float64).reshape(-1, 2) + off
        fb = np.linalg.norm(np.asarray(back, np.float64).reshape(-1, 2) - a, axis=1)
        return uv, fb, (st.ravel() == 1) & (st2.ravel() == 1)

    def _detect(self, gray: NDArray[np.uint8]) -> FloatArray | None:
        """(Re-)detection by multi-scale ORB matching (module docstring); None if not found."""
        import cv2

        kps, desc = self._orb.detectAndCompute(gray, None)
        if desc is None or len(kps) < self.config.min_features:
            return None
        frame_uv = self._undistort(np.array([k.pt for k in kps], dtype=np.float64))
        hyps: list[tuple[int, FloatArray]] = []
        for bank in self._banks:
            matches = self._matcher.knnMatch(desc, bank.desc, k=3)
            qi = [m.queryIdx for ms in matches for m in ms]
            ti = [m.trainIdx for ms in matches for m in ms]
            if len(qi) < 4:
                continue
            src = bank.uv[np.asarray(ti)].astype(np.float64)
            dst = frame_uv[np.asarray(qi)]
            keep = np.ones(len(qi), dtype=bool)
            for _ in range(3):
                if int(keep.sum()) < self.config.min_features:
                    break
                H, inl = cv2.findHomography(
                    src[keep], dst[keep], cv2.USAC_MAGSAC, 3.0, maxIters=5000, confidence=0.999
                )
                if H is None or inl is None:
                    break
                inl = inl.ravel().astype(bool)
                n = int(inl.sum())
                if n < self.config.min_features:
                    break
                Hf = np.asarray(H, dtype=np.float64)
                if _plausible(Hf, self._ref_center):
                    hyps.append((n, Hf / Hf[2, 2]))
                where = np.flatnonzero(keep)
                keep[where[inl]] = False
        if not hyps:
            return None
        # Photometric verification: a homography that maps one marker of a repetitive pad
        # onto another is consistent with many descriptor matches but not with the image.
        small = np.asarray(cv2.pyrDown(gray), dtype=np.uint8)
        scored = []
        for n, H in hyps:
            z = self._zncc(small, H)
            if z >= self.config.min_zncc:
                scored.append((z, n, H))
        if not scored:
            return None

        def angle_gap(H: FloatArray) -> float:
            d = _rotation_angle(H, self._ref_center) - self._last_angle
            return abs(math.atan2(math.sin(d), math.cos(d)))

        if self._tracked_before or self.config.heading_prior:
            # Re-detection: the pad cannot have turned by more than max_turn_deg since it
            # was last tracked (this rejects the mirror solution of a symmetric pad).
            lim = math.radians(self.config.max_turn_deg)
            scored = [zh for zh in scored if angle_gap(zh[2]) <= lim]
            if not scored:
                return None
        z_best = max(z for z, _, _ in scored)
        good = [(z, n, H) for z, n, H in scored if z >= z_best - 0.1]

        # Hypotheses within 30 degrees of each other count as the same rotation: the best
        # image agreement wins among them.
        return min(good, key=lambda zh: (int(angle_gap(zh[2]) // (math.pi / 6)), -zh[0]))[2]

    def _zncc(self, small: NDArray[np.uint8], H: FloatArray) -> float:
        """Zero-mean normalized cross-correlation of the frame (half size) and the reference
        warped into it by ``H``, over their overlap; -1 when it covers under 2% of the frame."""
        import cv2

        h, w = small.shape
        scale = 0.5 * math.sqrt(max(abs(_jacobian_det(H, self._ref_center)), 1e-12))
        lv = int(
            np.clip(math.floor(math.log2(max(1.0 / scale, 1.0))), 0, len(self._ref_levels) - 1)
        )
        Hs = np.diag([0.5, 0.5, 1.0]) @ H @ np.diag([2.0**lv, 2.0**lv, 1.0])
        ref = self._ref_levels[lv]
        warped = cv2.warpPerspective(ref, Hs, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
        cover = cv2.warpPerspective(
            np.full(ref.shape, 255, np.uint8), Hs, (w, h), flags=cv2.INTER_NEAREST, borderValue=0
        )
        m = np.asarray(cover) > 0
        if int(m.sum()) < 0.02 * h * w:
            return -1.0
        a = np.asarray(warped, dtype=np.float64)[m]
        b = small.astype(np.float64)[m]
        a -= a.mean()
        b -= b.mean()
        den = math.sqrt(float(a @ a) * float(b @ b))
        return float(a @ b) / den if den > 0 else -1.0
