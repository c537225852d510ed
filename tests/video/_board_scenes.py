"""Rendered flights over a printed board pad, with exact truth (helpers, not tests).

The pad is the PNG ``vislog pad`` prints (:func:`vislog.viz.pad_page.render_png`), laid on the
pad plane by the pinned convention and warped into each frame by the plane's homography, from a
texture resized to about twice the pad's size in the frame (no aliasing), blurred 0.7 px, with
Gaussian sensor noise; the floor around it is light grey.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from vislog.geometry.board import pad_layout
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import matrix_from_euler_zyx
from vislog.io.config.reference import board_reference_yaml
from vislog.viz.pad_page import pad_page, render_png


@dataclass
class Frames:
    """A FrameSource (vislog.video.pipeline) over rendered frames."""

    images: list[NDArray[np.uint8]]
    fps: float = 30.0
    name: str = "rendered"
    width: int = 640
    height: int = 480
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)

    @property
    def frame_count(self) -> int:
        return len(self.images)

    def frames(self) -> Iterator[tuple[int, int, NDArray[np.uint8] | None]]:
        for i, img in enumerate(self.images):
            yield i, round(i * 1e9 / self.fps), img


def camera_60deg() -> CameraModel:
    f = 320 / np.tan(np.radians(30))
    return CameraModel(K=[[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]], width=640, height=480)


def board_texture(dictionary: str, size_m: float, dpi: float = 200) -> tuple[NDArray, str]:
    """The printed pad (grey PNG) and its reference YAML text."""
    lay = pad_layout("nested", size_m, dictionary)
    png = render_png(pad_page(lay), dpi)
    tex = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    return tex, board_reference_yaml(lay.board)


#: ``id(texture)`` -> (the texture, its halvings): :func:`_level`'s cache.
_PYRAMIDS: dict[int, tuple[NDArray[np.uint8], list[NDArray[np.uint8]]]] = {}


def _level(tex: NDArray[np.uint8], n: int) -> NDArray[np.uint8]:
    """The smallest of ``tex``'s successive halvings (each ``INTER_AREA``: 2x2 means) still at
    least ``2 n`` px wide (else ``tex``): an area resize to ``n`` from it is one from ``tex`` to
    about a grey level RMS, sharper edges included, and shifted by under 0.01 px (phase
    correlation of the two), at a fraction of the cost (a 200 dpi pad is 9449 px square)."""
    entry = _PYRAMIDS.get(id(tex))
    if entry is None or entry[0] is not tex:
        levels = [tex]
        while levels[-1].shape[0] // 2 >= 64:
            s = levels[-1]
            half = (s.shape[1] // 2, s.shape[0] // 2)
            levels.append(cv2.resize(s, half, interpolation=cv2.INTER_AREA))
        if len(_PYRAMIDS) >= 8:
            _PYRAMIDS.clear()
        entry = _PYRAMIDS[id(tex)] = (tex, levels)
    return [lv for lv in entry[1] if lv.shape[0] >= 2 * n or lv is tex][-1]


def render(
    tex: NDArray[np.uint8], size_m: float, cam: CameraModel, p_w_c: NDArray, R_w_c: NDArray,
    rng: np.random.Generator, noise_grey: float = 2.0,
) -> NDArray[np.uint8]:  # fmt: skip
    """One frame of the pad seen by ``cam`` from ``(p_w_c, R_w_c)``."""
    depth = -p_w_c[2]
    n = int(np.clip(2 * size_m * cam.fx / depth, 64, tex.shape[0]))
    t = cv2.resize(_level(tex, n), (n, n), interpolation=cv2.INTER_AREA)
    k = n / size_m
    # texture pixel (c, r) centre -> pad (x, y): y = (c + 0.5)/k - S/2, x = S/2 - (r + 0.5)/k
    T = np.array([[0, -1 / k, size_m / 2 - 0.5 / k], [1 / k, 0, 0.5 / k - size_m / 2], [0, 0, 1]])
    R_c_w = R_w_c.T
    t_c = -R_c_w @ p_w_c
    H = cam.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], t_c]) @ T
    img = cv2.warpPerspective(
        t, H, (cam.width, cam.height), flags=cv2.INTER_LINEAR, borderValue=190
    ).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    img += rng.standard_normal(img.shape).astype(np.float32) * noise_grey
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def descent(n: int = 90) -> tuple[NDArray, NDArray]:
    """Camera poses descending from 8 m to 0.4 m over the pad, drifting and yawing a little."""
    s = np.linspace(0.0, 1.0, n)
    h = 8.0 * (0.05**s)  # geometric: as many frames near the pad as high above it
    x = 0.25 * np.sin(3 * s) * h / 8
    y = -0.2 * np.cos(2 * s) * h / 8
    R_w_b = matrix_from_euler_zyx(0.03 * np.sin(5 * s), -0.02 * np.cos(4 * s), 0.4 * s)
    return np.column_stack([x, y, -h]), R_w_b @ R_B_C_DOWN


def ippe_pair(obj_xy: NDArray, uv: NDArray, K: NDArray, noise_px: float) -> tuple[NDArray, NDArray]:
    """OpenCV's two IPPE solutions for four coplanar points, each refined by ``solvePnPRefineLM``.

    ``obj_xy (4, 2)`` pad points (m), ``uv (4, 2)`` their pixels. Returns the camera attitudes
    ``R_pad_c (2, 3, 3)`` and each solution's first-order lateral standard deviation of the camera
    position in the pad plane (m, the larger axis) at ``noise_px``: ``σ² (J^T J)^{-1}`` of
    ``(rvec, tvec)`` from ``cv2.projectPoints``'s Jacobian, carried to ``p = -R^T t`` by central
    differences (an oracle independent of vislog's Gauss-Newton).
    """
    obj = np.column_stack([obj_xy, np.zeros(len(obj_xy))])
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, uv, K, None, flags=cv2.SOLVEPNP_IPPE)
    Rs, stds = [], []
    for r0, t0 in zip(rvecs, tvecs, strict=True):
        r, t = cv2.solvePnPRefineLM(obj, uv, K, None, r0.copy(), t0.copy())
        J = cv2.projectPoints(obj, r, t, K, None)[1][:, :6]
        cov = noise_px**2 * np.linalg.inv(J.T @ J)

        def position(x: NDArray) -> NDArray:
            return -cv2.Rodrigues(x[:3])[0].T @ x[3:]

        x0 = np.concatenate([r.ravel(), t.ravel()])
        G = np.zeros((3, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1e-6
            G[:, j] = (position(x0 + e) - position(x0 - e)) / 2e-6
        C = (G @ cov @ G.T)[:2, :2]
        Rs.append(cv2.Rodrigues(r)[0].T)
        stds.append(float(np.sqrt(np.linalg.eigvalsh(C)[-1])))
    return np.stack(Rs), np.array(stds)
