"""What a real camera does to an image: the renderer's degradations, as pure image operations.

:class:`Degradations` holds the parameters (each documented in ``docs/simulation.md``, "Camera
effects"); :meth:`vislog.io.outputs.simulation.CameraRenderer.render_frame` integrates the
scene over the exposure and the rolling-shutter readout, then :func:`sensor_image` turns the
linear radiance into the 8-bit image. The order is a camera's (EMVA 1288 linear sensor model):

1. scene radiance ``L`` in ``[0, 1]`` (the texture's grey level / 255, taken as linear), averaged
   over the exposure (**motion blur** from the camera's own motion; the renderer) with each row
   ``v`` read ``v * line_delay_s`` after the first (**rolling shutter**; the renderer);
2. **defocus**: convolution with a uniform disk of radius ``defocus_px`` (:func:`disk_kernel`);
3. **vignetting**: ``L *= 1 - vignetting * (1 - cos^4 theta)``, ``tan theta = r / f`` (the
   natural falloff; ``r`` the distance to the principal point, px);
4. **exposure**: ``L *= 2 ** exposure_ev`` (negative: under-, positive: over-exposed);
5. **shot noise**: electrons ``n_e ~ Poisson(L * full_well_e)``, saturating at the full well
   (``full_well_e`` electrons make a white pixel; 0: no shot noise), ``y = n_e / full_well_e``;
6. **read noise**: ``y += N(0, (read_noise_dn / 255)^2)`` (``read_noise_dn`` in grey levels);
7. clip to ``[0, 1]``, **gamma** encode ``V = y ** (1 / gamma)``, quantise ``round(255 V)``;
8. **JPEG** at ``jpeg_quality`` (1..100, IJG quality as ``cv2.IMWRITE_JPEG_QUALITY``; 0: none),
   decoded back to gray.

With ``gamma = 1`` and no clipping the grey level's variance is the closed form
``sigma^2 = 255^2 (L / full_well_e) + read_noise_dn^2 + 1/12`` (EMVA 1288; the last term is the
quantisation's). Randomness only from the ``numpy.random.Generator`` handed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from vislog.errors import ConfigError
from vislog.geometry.so3 import exp_so3

__all__ = [
    "Degradations",
    "PoseAt",
    "constant_twist",
    "disk_kernel",
    "parse_degradations",
    "sensor_image",
    "vignetting_gain",
]

#: ``pose_at(t_s)``: camera poses ``(p_w_c (K, 3), R_w_c (K, 3, 3))`` at times ``t_s (K,)``, s
#: relative to the frame's stamp (the middle of the first row's exposure).
PoseAt = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]


@dataclass(frozen=True, slots=True, kw_only=True)
class Degradations:
    """Camera effects of a rendered frame (module docstring; all off by default).

    Attributes
    ----------
    exposure_s : float
        Exposure time, s: motion blur from the camera's motion during it (0: instantaneous).
    line_delay_s : float
        Rolling shutter: row ``v`` is exposed ``v * line_delay_s`` after row 0, s (0: global).
    defocus_px : float
        Radius of the defocus disk, px.
    full_well_e : float
        Electrons of a white pixel; shot noise is Poisson in them (0: no shot noise).
    read_noise_dn : float
        Read noise, grey levels (1-sigma, linear, before gamma).
    exposure_ev : float
        Exposure offset in stops: radiance times ``2 ** exposure_ev``, clipped at white.
    gamma : float
        Encoding gamma: ``V = y ** (1 / gamma)`` (1: linear).
    vignetting : float
        Fraction of the natural ``cos^4`` falloff applied, 0..1.
    jpeg_quality : int
        JPEG quality 1..100 (0: no JPEG).
    max_blur_step_px : float
        Largest image motion between two sub-frames of the exposure, px.
    """

    exposure_s: float = 0.0
    line_delay_s: float = 0.0
    defocus_px: float = 0.0
    full_well_e: float = 0.0
    read_noise_dn: float = 0.0
    exposure_ev: float = 0.0
    gamma: float = 1.0
    vignetting: float = 0.0
    jpeg_quality: int = 0
    max_blur_step_px: float = 1.0

    def __post_init__(self) -> None:
        for name in ("exposure_s", "line_delay_s", "defocus_px", "full_well_e", "read_noise_dn"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"camera effect {name}={v}: must be a finite number >= 0")
        if not math.isfinite(self.exposure_ev):
            raise ConfigError(f"camera effect exposure_ev={self.exposure_ev}: must be finite")
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            raise ConfigError(f"camera effect gamma={self.gamma}: must be a number > 0")
        if not 0.0 <= self.vignetting <= 1.0:
            raise ConfigError(f"camera effect vignetting={self.vignetting}: must be in 0..1")
        if int(self.jpeg_quality) != self.jpeg_quality or not 0 <= self.jpeg_quality <= 100:
            raise ConfigError(
                f"camera effect jpeg_quality={self.jpeg_quality}: must be an integer 1..100 "
                "(0: no JPEG)"
            )
        if not (math.isfinite(self.max_blur_step_px) and self.max_blur_step_px > 0):
            raise ConfigError(
                f"camera effect max_blur_step_px={self.max_blur_step_px}: must be a number > 0"
            )


_KEYS = {f.name: f for f in fields(Degradations)}


def parse_degradations(text: str) -> Degradations:
    """``"exposure_s=0.01,jpeg_quality=70"`` (``--camera-effects``) as :class:`Degradations`.

    Raises
    ------
    ConfigError
        An unknown key, a value that is not a number, or one out of its range (one line naming
        the key).
    """
    values: dict[str, float | int] = {}
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        key, sep, raw = (s.strip() for s in item.partition("="))
        if not sep or key not in _KEYS:
            raise ConfigError(
                f"camera effect {item!r}: expected KEY=VALUE with KEY one of {', '.join(_KEYS)}"
            )
        try:
            values[key] = int(raw) if key == "jpeg_quality" else float(raw)
        except ValueError:
            raise ConfigError(f"camera effect {key}={raw!r}: not a number") from None
    return Degradations(**values)  # type: ignore[arg-type]


def constant_twist(
    p_w_c: NDArray[np.float64],
    R_w_c: NDArray[np.float64],
    v_w_mps: NDArray[np.float64],
    omega_c_radps: NDArray[np.float64],
) -> PoseAt:
    """Poses of a camera moving with constant velocity about the stamp's pose.

    ``p_w_c(t) = p_w_c + v_w t`` (``v_w`` in the pad frame, m/s) and
    ``R_w_c(t) = R_w_c exp(hat(omega_c) t)`` (``omega_c`` in the camera frame, rad/s:
    ``hat(omega_c) = R_w_c^T dR_w_c/dt``, ``docs/conventions.md``).
    """
    p0 = np.asarray(p_w_c, dtype=np.float64)
    R0 = np.asarray(R_w_c, dtype=np.float64)
    v = np.asarray(v_w_mps, dtype=np.float64)
    w = np.asarray(omega_c_radps, dtype=np.float64)

    def pose_at(t_s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        t = np.asarray(t_s, dtype=np.float64)[:, None]
        return p0 + v * t, R0 @ exp_so3(w * t)

    return pose_at


def disk_kernel(radius_px: float) -> NDArray[np.float32]:
    """A uniform disk of radius ``radius_px`` (area-weighted at its rim by 8x8 supersampling),
    summing to 1; ``(2 ceil(r) + 1, 2 ceil(r) + 1)``. Its second moment
    ``sum k (x^2 + y^2)`` is ``r^2 / 2``, a uniform disk's."""
    n = math.ceil(radius_px)
    s = 8
    g = (np.arange((2 * n + 1) * s) + 0.5) / s - (n + 0.5)
    inside = (g[:, None] ** 2 + g[None, :] ** 2) <= radius_px**2
    k = inside.reshape(2 * n + 1, s, 2 * n + 1, s).mean(axis=(1, 3))
    return np.asarray(k / k.sum(), dtype=np.float32)


def vignetting_gain(
    shape: tuple[int, int], f_px: float, c_px: tuple[float, float], strength: float
) -> NDArray[np.float32]:
    """``1 - strength (1 - cos^4 theta)`` per pixel, ``tan theta = r / f_px``, ``r`` the
    distance of the pixel ``(u, v)`` to the principal point ``c_px = (cx, cy)``; ``shape``
    is ``(H, W)``."""
    h, w = shape
    u = np.arange(w, dtype=np.float64)[None, :] - c_px[0]
    v = np.arange(h, dtype=np.float64)[:, None] - c_px[1]
    cos2 = f_px**2 / (f_px**2 + u**2 + v**2)
    return np.asarray(1.0 - strength * (1.0 - cos2**2), dtype=np.float32)


def sensor_image(
    radiance: NDArray[np.floating],
    deg: Degradations,
    rng: np.random.Generator,
    *,
    f_px: float,
    c_px: tuple[float, float],
) -> NDArray[np.uint8]:
    """Steps 2-8 of the module docstring: linear radiance ``(H, W)`` in ``[0, 1]`` (the
    exposure integral, already blurred by the motion) to the 8-bit gray image ``(H, W)``.

    ``f_px`` and ``c_px`` (the focal length and principal point, px) place the vignetting.
    """
    import cv2

    L = np.asarray(radiance, dtype=np.float32)
    if deg.defocus_px > 0:
        L = np.asarray(
            cv2.filter2D(L, -1, disk_kernel(deg.defocus_px), borderType=cv2.BORDER_REPLICATE),
            dtype=np.float32,
        )
    if deg.vignetting > 0:
        L = L * vignetting_gain(L.shape, f_px, c_px, deg.vignetting)
    if deg.exposure_ev:
        L = L * np.float32(2.0**deg.exposure_ev)
    if deg.full_well_e > 0:
        fw = deg.full_well_e
        electrons = np.minimum(rng.poisson(np.clip(L, 0, None).astype(np.float64) * fw), fw)
        L = (electrons / fw).astype(np.float32)
    if deg.read_noise_dn > 0:
        L = L + rng.standard_normal(L.shape).astype(np.float32) * np.float32(
            deg.read_noise_dn / 255.0
        )
    y = np.clip(L, 0.0, 1.0)
    if deg.gamma != 1.0:
        y = y ** np.float32(1.0 / deg.gamma)
    img = np.rint(y * 255.0).astype(np.uint8)
    if deg.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(deg.jpeg_quality)])
        if not ok:
            raise RuntimeError("OpenCV could not encode a JPEG")
        img = np.asarray(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE), dtype=np.uint8)
    return img
