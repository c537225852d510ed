"""Pinhole camera with OpenCV's distortion models, for stacks of points (numpy only).

Pixels ``(u, v)`` are (column, row) with ``(0, 0)`` at the centre of the top-left pixel (OpenCV).
Normalised image points are ``x = (x1, x2, 1)`` in the camera optical frame: ``x = X / Z``.
Distortion models (OpenCV names in brackets):

- ``"none"``: ideal pinhole.
- ``"plumb_bob"`` (``radtan``): ``D = (k1, k2, p1, p2[, k3])``.
- ``"rational_polynomial"``: ``D = (k1, k2, p1, p2, k3, k4, k5, k6)``.
- ``"equidistant"`` (``cv2.fisheye``, Kannala-Brandt): ``D = (k1, k2, k3, k4)``.

Undistortion inverts the model by Gauss-Newton with an analytic-free (finite-difference)
Jacobian, vectorised over all points; it converges to machine precision inside the image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

DISTORTION_MODELS = ("none", "plumb_bob", "rational_polynomial", "equidistant")
_MODEL_ALIASES = {
    "": "none",
    "pinhole": "none",
    "radtan": "plumb_bob",
    "radial-tangential": "plumb_bob",
    "kannala_brandt": "equidistant",
    "fisheye": "equidistant",
}


def canonical_model(name: str) -> str:
    """Map calibration-file model names (ROS, Kalibr, Foxglove) to vislog's names."""
    key = name.strip().lower()
    key = _MODEL_ALIASES.get(key, key)
    if key not in DISTORTION_MODELS:
        raise ValueError(
            f"unknown distortion model {name!r}; expected one of {', '.join(DISTORTION_MODELS)}"
        )
    return key


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraModel:
    """Intrinsics of one camera.

    Attributes
    ----------
    K : (3, 3) float64
        Camera matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in px.
    D : (k,) float64
        Distortion coefficients of ``model`` (OpenCV order); may be empty.
    model : str
        One of :data:`DISTORTION_MODELS`.
    width, height : int
        Image size in px (0 when unknown).
    line_delay_s : float
        Rolling shutter: row ``v`` is read ``v * line_delay_s`` s after row 0 (0: a global
        shutter); the estimators then correct each observation to row 0's time
        (:mod:`vislog.estimation.rolling_shutter`).
    """

    K: FloatArray
    D: FloatArray = field(default_factory=lambda: np.zeros(0))
    model: str = "none"
    width: int = 0
    height: int = 0
    line_delay_s: float = 0.0

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        D = np.asarray(self.D, dtype=np.float64).ravel()
        model = canonical_model(self.model)
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(
                "camera matrix K must be finite with fx, fy > 0 (K[0]==0 means uncalibrated)"
            )
        if model == "plumb_bob" and D.size not in (0, 4, 5, 8):
            raise ValueError(f"plumb_bob distortion needs 4 or 5 coefficients, got {D.size}")
        if model == "rational_polynomial" and D.size not in (0, 8):
            raise ValueError(f"rational_polynomial distortion needs 8 coefficients, got {D.size}")
        if model == "equidistant" and D.size not in (0, 4):
            raise ValueError(f"equidistant distortion needs 4 coefficients, got {D.size}")
        delay = float(self.line_delay_s)
        if not (np.isfinite(delay) and 0.0 <= delay < 1e-3):
            raise ValueError(
                f"line delay {self.line_delay_s} s per row: expected 0 <= line_delay_s < 0.001 "
                "(seconds per row, e.g. 3e-05)"
            )
        object.__setattr__(self, "line_delay_s", delay)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "model", model)

    @classmethod
    def pinhole(cls, f_px: float, width: int, height: int) -> CameraModel:
        """An ideal pinhole with square pixels and the principal point at the image centre."""
        K = np.array([[f_px, 0.0, (width - 1) / 2.0], [0.0, f_px, (height - 1) / 2.0], [0, 0, 1]])
        return cls(K=K, width=width, height=height)

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def has_distortion(self) -> bool:
        return self.model != "none" and bool(np.any(self.D))

    def _coeffs(self) -> FloatArray:
        n = {"plumb_bob": 8, "rational_polynomial": 8, "equidistant": 4, "none": 0}[self.model]
        c = np.zeros(n)
        c[: self.D.size] = self.D
        return c

    def distort(self, xy: ArrayLike) -> FloatArray:
        """Apply lens distortion to ideal normalised points ``(..., 2) -> (..., 2)``."""
        xy = np.asarray(xy, dtype=np.float64)
        if not self.has_distortion:
            return xy.copy()
        x, y = xy[..., 0], xy[..., 1]
        c = self._coeffs()
        if self.model == "equidistant":
            r = np.hypot(x, y)
            th = np.arctan(r)
            th2 = th * th
            thd = th * (1 + th2 * (c[0] + th2 * (c[1] + th2 * (c[2] + th2 * c[3]))))
            scale = np.where(r > 1e-12, thd / np.where(r > 1e-12, r, 1.0), 1.0)
            return np.stack([x * scale, y * scale], axis=-1)
        k1, k2, p1, p2, k3, k4, k5, k6 = c
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def undistort(self, xy_d: ArrayLike, iterations: int = 8) -> FloatArray:
        """Invert :meth:`distort` by vectorised Gauss-Newton; ``(..., 2) -> (..., 2)``."""
        xy_d = np.asarray(xy_d, dtype=np.float64)
        if not self.has_distortion:
            return xy_d.copy()
        xy = xy_d.copy()
        h = 1e-7
        for _ in range(iterations):
            f = self.distort(xy) - xy_d
            ex = np.array([h, 0.0])
            ey = np.array([0.0, h])
            fx_ = (self.distort(xy + ex) - self.distort(xy - ex)) / (2 * h)
            fy_ = (self.distort(xy + ey) - self.distort(xy - ey)) / (2 * h)
            a, c = fx_[..., 0], fx_[..., 1]
            b, d = fy_[..., 0], fy_[..., 1]
            det = a * d - b * c
            det = np.where(np.abs(det) < 1e-15, 1e-15, det)
            dx = (d * f[..., 0] - b * f[..., 1]) / det
            dy = (-c * f[..., 0] + a * f[..., 1]) / det
            xy = xy - np.stack([dx, dy], axis=-1)
        return xy

    def pixel_from_normalized(self, xy: ArrayLike) -> FloatArray:
        """Ideal normalised points ``(..., 2)`` -> pixels ``(..., 2)`` (distortion applied)."""
        xd = self.distort(xy)
        K = self.K
        u = K[0, 0] * xd[..., 0] + K[0, 1] * xd[..., 1] + K[0, 2]
        v = K[1, 1] * xd[..., 1] + K[1, 2]
        return np.stack([u, v], axis=-1)

    def normalized_from_pixel(self, uv_px: ArrayLike) -> FloatArray:
        """Pixels ``(..., 2)`` -> ideal (undistorted) normalised points ``(..., 2)``."""
        uv = np.asarray(uv_px, dtype=np.float64)
        K = self.K
        # x = (u - cx - s y) / fx, y = (v - cy) / fy, on both coordinates at once.
        xy = (uv - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])
        if K[0, 1] != 0.0:
            xy[..., 0] -= (K[0, 1] / K[0, 0]) * xy[..., 1]
        return self.undistort(xy) if self.has_distortion else xy

    def normalized_velocity_from_pixel(self, uv_px: ArrayLike, duv_pxps: ArrayLike) -> FloatArray:
        """Image velocities in px/s -> velocities of ideal normalised points (1/s).

        Exact for the pinhole; with distortion it uses the central difference of
        :meth:`normalized_from_pixel` along the velocity (step 0.5 px).
        """
        uv = np.asarray(uv_px, dtype=np.float64)
        duv = np.asarray(duv_pxps, dtype=np.float64)
        if not self.has_distortion:
            K = self.K
            dxy = duv / np.array([K[0, 0], K[1, 1]])
            if K[0, 1] != 0.0:
                dxy[..., 0] -= (K[0, 1] / K[0, 0]) * dxy[..., 1]
            return dxy
        speed = np.maximum(np.hypot(duv[..., 0], duv[..., 1]), 1e-12)[..., None]
        step = 0.5 * duv / speed
        fwd = self.normalized_from_pixel(uv + step)
        bwd = self.normalized_from_pixel(uv - step)
        return (fwd - bwd) * speed  # a 1 px displacement takes 1/speed seconds

    def project(self, X_c: ArrayLike) -> FloatArray:
        """3-D points in the camera frame ``(..., 3)`` (m) -> pixels ``(..., 2)``."""
        X = np.asarray(X_c, dtype=np.float64)
        return self.pixel_from_normalized(X[..., :2] / X[..., 2:3])

    def in_image(self, uv_px: ArrayLike, margin_px: float = 0.0) -> NDArray[np.bool_]:
        """True where a pixel lies inside the image (needs ``width`` and ``height``)."""
        uv = np.asarray(uv_px, dtype=np.float64)
        if self.width <= 0 or self.height <= 0:
            return np.all(np.isfinite(uv), axis=-1)
        u, v = uv[..., 0], uv[..., 1]
        return (
            (u >= -0.5 + margin_px)
            & (u <= self.width - 0.5 - margin_px)
            & (v >= -0.5 + margin_px)
            & (v <= self.height - 0.5 - margin_px)
        )
