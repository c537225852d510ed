"""Rendered test videos with exact truth for the video front end (helpers, not tests).

The simulator's renderer (:class:`vislog.io.outputs.simulation.CameraRenderer`) draws the pad as seen
from given camera poses; the truth pixel of a reference feature in a frame is the projection of
its pad point (the reference pixel back-projected from ``c0`` onto the pad plane ``z = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import rot_z
from vislog.io.outputs.simulation import CameraRenderer, reference_png
from vislog.sim.camera_sim import project_points
from vislog.sim.pad import default_pad

FPS = 30.0


@dataclass
class Scene:
    """A rendered video with its camera poses and reference."""

    video: Path
    reference_image: Path
    reference: Reference
    camera: CameraModel
    p_w_c: NDArray[np.float64]  # (F, 3)
    R_w_c: NDArray[np.float64]  # (F, 3, 3)


def pad_points(reference: Reference, camera: CameraModel, uv_px: NDArray[np.float64]) -> NDArray:
    """Pad points ``(M, 3)`` (z = 0) seen at the reference pixels ``uv_px`` from ``c0``."""
    assert reference.p_w_c0 is not None and reference.R_w_c0 is not None
    xy = camera.normalized_from_pixel(uv_px)
    rays = np.column_stack([xy, np.ones(len(xy))]) @ reference.R_w_c0.T
    t = -reference.p_w_c0[2] / rays[:, 2]
    return reference.p_w_c0 + t[:, None] * rays


def truth_pixels(scene: Scene, frame: NDArray[np.int64], uv_ref: NDArray[np.float64]) -> NDArray:
    """Truth pixels ``(K, 2)`` of reference pixels ``uv_ref (K, 2)`` in frames ``frame (K,)``."""
    pts = pad_points(scene.reference, scene.camera, uv_ref)
    out = np.empty((len(frame), 2))
    for f in np.unique(frame):
        sel = frame == f
        uv, _ = project_points(scene.camera, pts[sel], scene.p_w_c[f], scene.R_w_c[f])
        out[sel] = uv
    return out


def level_poses(
    x: NDArray[np.float64], y: NDArray[np.float64], h: NDArray[np.float64], yaw: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Level downward camera poses at ``(x, y, -h)`` with the body's yaw (rad)."""
    p = np.column_stack([x, y, -h])
    R = rot_z(np.asarray(yaw, dtype=np.float64)) @ R_B_C_DOWN
    return p, np.asarray(R)


def render_scene(
    directory: Path,
    p_w_c: NDArray[np.float64],
    R_w_c: NDArray[np.float64],
    *,
    camera: CameraModel | None = None,
    name: str = "scene",
    fourcc: str = "mp4v",
    suffix: str = ".mp4",
    seed: int = 0,
    noise_grey: float = 2.0,
) -> Scene:
    """Render the frames (blur 0.7 px, Gaussian sensor noise) and write video + reference."""
    cam = camera or CameraModel.pinhole(400.0, 640, 480)
    renderer = CameraRenderer(cam, default_pad(), texture_px=2048)
    ref = Reference(distance_m=2.0)
    ref_path = directory / f"{name}_reference.png"
    ref_path.write_bytes(reference_png(renderer, ref))
    video = directory / f"{name}{suffix}"
    writer = cv2.VideoWriter(
        str(video), cv2.VideoWriter.fourcc(*fourcc), FPS, (cam.width, cam.height), False
    )
    assert writer.isOpened()
    rng = np.random.default_rng(seed)
    for p, R in zip(p_w_c, R_w_c, strict=True):
        img = renderer.render(p, R).astype(np.float32)
        img = np.asarray(cv2.GaussianBlur(img, (0, 0), 0.7), dtype=np.float32)
        img = img + rng.standard_normal(img.shape).astype(np.float32) * noise_grey
        writer.write(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    writer.release()
    reference = Reference(distance_m=2.0, image_path=str(ref_path))
    return Scene(video, ref_path, reference, cam, p_w_c, R_w_c)


def sweep_poses(n: int = 90) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """3 m above the pad, yawing 10 -> 40 deg, sliding east until the pad leaves the view
    (|y| > 3.3 m: frames about 33-57 of 90) and back."""
    s = np.linspace(0.0, 1.0, n)
    y = 4.2 * np.sin(np.pi * s)
    x = 0.3 * s
    h = 3.0 - 0.5 * s
    yaw = np.radians(10.0 + 30.0 * s)
    return level_poses(x, y, h, yaw)


def write_yaml(path: Path, image: str | None, *, features: bool = False) -> Path:
    """A reference YAML (d0 = 2 m, level) naming ``image``; no features unless asked."""
    lines = ["distance_m: 2.0", "normal_c0: [0.0, 0.0, 1.0]"]
    if image is not None:
        lines.append(f"image: {image}")
    if features:
        lines.append("features:")
        lines.append("  - {id: 7, u_px: 100.0, v_px: 100.0}")
    path.write_text("\n".join(lines) + "\n")
    return path
