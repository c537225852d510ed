"""Files of a simulated landing (``vislog simulate``): MCAP log, CSV folder, summary, video.

Everything is written atomically (temporary file, then rename) through :mod:`vislog.io.atomic`.

MCAP (:func:`vislog.io.logs.mcap.write_log`): ``/vislog/tracks`` (measured pixels and image
velocities), ``/camera/calibration``, ``/vislog/reference`` (+ the rendered reference image as
the PNG attachment ``pad_reference.png``), ``/vislog/truth/pose|twist``,
``/vislog/estimate/pose|twist`` (the in-loop observer outputs), ``/vislog/estimate/status``
(the planar estimator's per-frame status, when the observer used it), ``/vislog/controls``,
and the metadata records ``touchdown`` and ``simulation``.

CSV folder: ``truth.csv`` (``t_s, x_m, y_m, z_m, qw, qx, qy, qz, vx_mps, vy_mps, vz_mps,
wx_radps, wy_radps, wz_radps``: body pose in ``w``, velocities in the body frame, camera rate),
``tracks.csv``, ``camera.yaml``, ``reference.yaml`` + ``reference.png``, ``estimates.csv`` (the
in-loop estimates, truth.csv's columns plus ``valid``), ``vision_estimates.csv`` (the planar
estimator's own table, as ``vislog estimate`` writes it; only for observers that use it) and
``summary.json``.

Video: the pad texture seen through the simulated camera along the true trajectory (ray-cast
with :func:`cv2.remap`, so lens distortion is honoured), mild Gaussian blur and sensor noise,
``mp4v`` at the camera rate, plus the reference image ``<stem>_reference.png``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog, Trajectory
from vislog.geometry.board import Board
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import quat_wxyz_from_matrix
from vislog.io.atomic import atomic_output, atomic_path, ensure_directory
from vislog.io.outputs.degradations import Degradations, PoseAt, constant_twist, sensor_image
from vislog.sim.camera_sim import camera_pose
from vislog.sim.observers.base import StateEstimate
from vislog.sim.pad import Pad, TextureMapping, render_pad_texture

__all__ = [
    "CameraRenderer",
    "board_texture",
    "estimate_columns",
    "estimate_trajectory",
    "reference_png",
    "short_tracks",
    "touchdown_metadata",
    "truth_columns",
    "truth_trajectory",
    "write_csv_dir",
    "write_json",
    "write_sim_mcap",
    "write_video",
]

#: Grey level outside the pad texture (ground around the pad).
GROUND_GREY = 110

_TRUTH_KEYS = (
    "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
)  # fmt: skip


def truth_trajectory(result: Any) -> Trajectory:
    """The recorded truth of a :class:`~vislog.sim.closed_loop.SimResult` (camera rate)."""
    return Trajectory(
        t_ns=result.t_ns,
        p_w_b=result.p_w_b,
        q_w_b=result.q_w_b,
        v_b=result.v_b,
        omega_b=result.omega_b,
    )


def estimate_trajectory(outputs: list[StateEstimate]) -> Trajectory:
    """The in-loop observer outputs as a trajectory (``v_b = R_w_b^T v_w``)."""
    if not outputs:
        z = np.zeros((0, 3))
        return Trajectory(
            t_ns=np.zeros(0, dtype=np.int64), p_w_b=z, q_w_b=np.zeros((0, 4)), v_b=z, omega_b=z
        )
    R = np.array([o.R_w_b for o in outputs])
    v_w = np.array([o.v_w for o in outputs])
    return Trajectory(
        t_ns=np.array([o.t_ns for o in outputs], dtype=np.int64),
        p_w_b=np.array([o.p_w_b for o in outputs]),
        q_w_b=np.asarray(quat_wxyz_from_matrix(R)),
        v_b=np.einsum("nji,nj->ni", R, v_w),
        omega_b=np.array([o.omega_b for o in outputs]),
    )


def _pose_columns(traj: Trajectory) -> dict[str, NDArray[Any]]:
    cols: dict[str, NDArray[Any]] = {"t_s": traj.t_ns * 1e-9}
    for i, k in enumerate(("x_m", "y_m", "z_m")):
        cols[k] = traj.p_w_b[:, i]
    for i, k in enumerate(("qw", "qx", "qy", "qz")):
        cols[k] = traj.q_w_b[:, i]
    assert traj.v_b is not None and traj.omega_b is not None
    for i, k in enumerate(("vx_mps", "vy_mps", "vz_mps")):
        cols[k] = traj.v_b[:, i]
    for i, k in enumerate(("wx_radps", "wy_radps", "wz_radps")):
        cols[k] = traj.omega_b[:, i]
    return cols


def truth_columns(result: Any) -> dict[str, NDArray[Any]]:
    """``truth.csv``: body pose in ``w`` and body-frame velocities at the camera rate."""
    cols = _pose_columns(truth_trajectory(result))
    assert tuple(cols) == _TRUTH_KEYS
    return cols


def estimate_columns(outputs: list[StateEstimate]) -> dict[str, NDArray[Any]]:
    """``estimates.csv``: the observer outputs with truth.csv's columns plus ``valid``."""
    cols = _pose_columns(estimate_trajectory(outputs))
    cols["valid"] = np.array([bool(o.valid) for o in outputs], dtype=bool)
    return cols


#: Decimals of the written pixels and image velocities: the tracker quantum is 1e-4 px
#: (:attr:`vislog.sim.camera_sim.CameraSimConfig.quantum_px`), so rounding to 4 decimals only
#: moves a value by an ulp, to the double that prints short (``336.1946``, not
#: ``336.19460000000004``).
TRACK_DECIMALS = 4


def short_tracks(tracks: TrackLog, decimals: int = TRACK_DECIMALS) -> TrackLog:
    """The tracks with pixels and image velocities rounded to ``decimals`` (for writing)."""

    def r(a: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        return None if a is None else np.round(a, decimals)

    return TrackLog(
        t_ns=tracks.t_ns,
        frame=tracks.frame,
        feature_id=tracks.feature_id,
        u_px=np.round(tracks.u_px, decimals),
        v_px=np.round(tracks.v_px, decimals),
        du_pxps=r(tracks.du_pxps),
        dv_pxps=r(tracks.dv_pxps),
    )


def write_json(path: str | os.PathLike[str], data: Mapping[str, Any]) -> None:
    """Write ``data`` as indented JSON (NaN/inf as ``null``), atomically."""
    with atomic_output(path) as fh:
        fh.write(orjson.dumps(_jsonable(data), option=orjson.OPT_INDENT_2) + b"\n")


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


# --------------------------------------------------------------------------------------------
# Rendering


class CameraRenderer:
    """Renders the pad texture as seen by a camera in the pad frame (grayscale, uint8).

    Each image pixel is back-projected (undistorted ray), intersected with the pad plane
    ``z = 0`` and looked up in a texture pyramid level chosen by the ground footprint of a
    pixel (a poor man's mip-map against aliasing); :func:`cv2.remap` does the bilinear lookup.

    Parameters
    ----------
    camera : CameraModel
    pad : Pad
    texture_px : int
        Side of the finest texture level, px (default 4096: 0.9 mm per texel on the 3.6 m pad).
    texture : (N, N) uint8, optional
        The pad's top view to render instead of :func:`vislog.sim.pad.render_pad_texture`
        (e.g. :func:`board_texture`), covering ``|x|, |y| <= pad.half_extent_m`` with the
        :class:`~vislog.sim.pad.TextureMapping` convention; resized to ``texture_px``.
    """

    def __init__(
        self,
        camera: CameraModel,
        pad: Pad,
        texture_px: int = 4096,
        texture: NDArray[np.uint8] | None = None,
    ) -> None:
        import cv2

        self.camera = camera
        self.pad = pad
        if texture is None:
            level0 = render_pad_texture(texture_px, pad, supersample=2)
        else:
            level0 = np.asarray(
                cv2.resize(texture, (texture_px, texture_px), interpolation=cv2.INTER_AREA),
                dtype=np.uint8,
            )
        self.levels: list[NDArray[np.uint8]] = [level0]
        while self.levels[-1].shape[0] > 64:
            self.levels.append(np.asarray(cv2.pyrDown(self.levels[-1]), dtype=np.uint8))
        self.texture_px = texture_px
        W, H = camera.width, camera.height
        K = camera.K
        if camera.has_distortion or K[0, 1] != 0.0:
            uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
            xy = camera.normalized_from_pixel(np.stack([uu, vv], axis=-1))
            self.rays_c = np.concatenate([xy, np.ones((H, W, 1))], axis=-1)  # (H, W, 3)
        else:  # normalized_from_pixel of a pinhole is separable: (u - cx) / fx, (v - cy) / fy
            self.rays_c = np.empty((H, W, 3))
            self.rays_c[..., 0] = (np.arange(W, dtype=np.float64) - K[0, 2]) / K[0, 0]
            self.rays_c[..., 1] = ((np.arange(H, dtype=np.float64) - K[1, 2]) / K[1, 1])[:, None]
            self.rays_c[..., 2] = 1.0

    def render(self, p_w_c: NDArray[np.float64], R_w_c: NDArray[np.float64]) -> NDArray[np.uint8]:
        """The noise-free image ``(height, width)`` from the camera pose ``(p_w_c, R_w_c)``."""
        rays = self.rays_c @ R_w_c.T  # (H, W, 3) in w
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -p_w_c[2] / rays[..., 2]
        hit = np.isfinite(t)
        hit &= t > 0
        np.copyto(t, 0.0, where=~hit)
        # p + t r, in place (a sum is the same either way round): no image-sized temporaries
        x = t * rays[..., 0]
        x += p_w_c[0]
        y = np.multiply(t, rays[..., 1], out=t)
        y += p_w_c[1]
        return self._sample(x, y, hit, -float(p_w_c[2]))

    def render_rows(
        self, p_w_c: NDArray[np.float64], R_w_c: NDArray[np.float64]
    ) -> NDArray[np.uint8]:
        """The noise-free image with one camera pose per image row: ``p_w_c (H, 3)``,
        ``R_w_c (H, 3, 3)`` (a rolling shutter's rows, each read at its own time)."""
        rays = np.matmul(self.rays_c, np.transpose(R_w_c, (0, 2, 1)))  # (H, W, 3) in w
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -p_w_c[:, 2:3] / rays[..., 2]
        hit = np.isfinite(t) & (t > 0)
        t = np.where(hit, t, 0.0)
        x = p_w_c[:, 0:1] + t * rays[..., 0]
        y = p_w_c[:, 1:2] + t * rays[..., 1]
        return self._sample(x, y, hit, -float(np.mean(p_w_c[:, 2])))

    def render_frame(
        self, pose_at: PoseAt, deg: Degradations, rng: np.random.Generator
    ) -> NDArray[np.uint8]:
        """One camera frame with the camera effects ``deg``
        (:mod:`vislog.io.outputs.degradations`).

        ``pose_at(t_s)`` gives the camera poses at times ``t_s`` relative to the frame's stamp,
        which is the middle of row 0's exposure (e.g.
        :func:`~vislog.io.outputs.degradations.constant_twist`). Row ``v`` of sub-frame ``k``
        of ``n`` sees the pose at ``v * line_delay_s + ((k + 1/2) / n - 1/2) * exposure_s``;
        the sub-frames' radiance is averaged (the exposure integral), ``n`` chosen so that the
        image moves at most ``max_blur_step_px`` between two, and the sensor model
        (:func:`~vislog.io.outputs.degradations.sensor_image`) makes the 8-bit image.
        """
        H = self.camera.height
        rows = np.arange(H, dtype=np.float64) * deg.line_delay_s
        n = self._blur_samples(pose_at, deg) if deg.exposure_s > 0 else 1
        acc = np.zeros((H, self.camera.width), dtype=np.float32)
        for k in range(n):
            dt = ((k + 0.5) / n - 0.5) * deg.exposure_s
            p, R = pose_at(rows + dt)
            acc += self.render_rows(p, R)
        radiance = acc / np.float32(255.0 * n)
        cam = self.camera
        return sensor_image(
            radiance, deg, rng, f_px=float(cam.fx), c_px=(float(cam.K[0, 2]), float(cam.K[1, 2]))
        )

    def _blur_samples(self, pose_at: PoseAt, deg: Degradations) -> int:
        """Sub-frames for an image motion of at most ``max_blur_step_px`` between two: the
        largest motion over the exposure of five pixels (corners, centre) of the pad plane."""
        cam = self.camera
        uv = np.array(
            [[0, 0], [cam.width - 1, 0], [0, cam.height - 1], [cam.width - 1, cam.height - 1],
             [(cam.width - 1) / 2, (cam.height - 1) / 2]], dtype=np.float64,
        )  # fmt: skip
        ends = np.array([-0.5, 0.5]) * deg.exposure_s
        P, R = pose_at(np.concatenate([ends + uv[i, 1] * deg.line_delay_s for i in range(5)]))
        xy = cam.normalized_from_pixel(uv)
        rays = np.column_stack([xy, np.ones(5)])
        moved = 0.0
        for i in range(5):
            (p0, p1), (R0, R1) = P[2 * i : 2 * i + 2], R[2 * i : 2 * i + 2]
            ray = R0 @ rays[i]
            if ray[2] * -p0[2] <= 0:
                continue  # the pixel does not see the pad plane
            X = p0 + ray * (-p0[2] / ray[2])
            Xc = R1.T @ (X - p1)
            if Xc[2] > 0:
                moved = max(
                    moved, float(np.hypot(*(cam.pixel_from_normalized(Xc[:2] / Xc[2]) - uv[i])))
                )
        return int(np.clip(math.ceil(moved / deg.max_blur_step_px), 1, 256))

    def _sample(
        self, x: NDArray[np.float64], y: NDArray[np.float64], hit: NDArray[np.bool_], height: float
    ) -> NDArray[np.uint8]:
        """The texture at the pad points ``(x, y)`` (m, ``(H, W)`` each; ``hit``: the pixel
        sees the pad plane), from the pyramid level of a pixel's footprint at ``height`` m."""
        import cv2

        # Ground size of one image pixel at the image centre -> pyramid level.
        height = max(height, 1e-3)
        ground_px_m = height / float(self.camera.fx)
        texel_m = 2.0 * self.pad.half_extent_m / self.texture_px
        level = int(
            np.clip(np.floor(np.log2(max(ground_px_m / texel_m, 1.0))), 0, len(self.levels) - 1)
        )
        tex = self.levels[level]
        mapping = TextureMapping(tex.shape[0], self.pad.half_extent_m)
        # TextureMapping.pixel_from_pad on the two coordinate images, in place (no (H, W, 2)
        # stacks or image-sized temporaries): u = (y + L) s - 0.5, v = (L - x) s - 0.5.
        s, L = mapping.px_per_m, mapping.half_extent_m
        miss = ~hit
        u = y + L
        u *= s
        u -= 0.5
        np.copyto(u, -1e4, where=miss)
        v = np.subtract(L, x)
        v *= s
        v -= 0.5
        np.copyto(v, -1e4, where=miss)
        map_u, map_v = u.astype(np.float32), v.astype(np.float32)
        out = cv2.remap(
            tex,
            map_u,
            map_v,
            interpolation=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=GROUND_GREY,
        )
        return np.asarray(out, dtype=np.uint8)


def board_texture(board: Board, size_px: int) -> NDArray[np.uint8]:
    """Top view of a printed fiducial board, ``(size_px, size_px)`` uint8 (white paper).

    Covers the board's pad (``|x|, |y| <= board.pad_size_m / 2``, image top north, right east:
    :class:`~vislog.sim.pad.TextureMapping`); each marker is its bitmap
    (:func:`vislog.io.tags.marker_bitmap`: OpenCV's, whose black border is the marker's side
    ``size_m``, or an AprilTag 3 tag's, printed ``total_width / width_at_border`` times wider)
    upright at its centre, larger markers first, so its corners TL, TR, BR, BL lie at the pinned layout's
    corners (``docs/conventions.md``) to half a texel.
    """
    import cv2

    from vislog.geometry.board import marker_cells
    from vislog.io.tags import marker_bitmap

    printed, border = marker_cells(board.dictionary)
    out = np.full((size_px, size_px), 255, dtype=np.uint8)
    mapping = TextureMapping(size_px, board.pad_size_m / 2.0)
    order = np.argsort(-board.sizes_m, kind="stable")  # a nested marker over its host's centre
    for k in order:
        (x, y), side = board.centres_m[k], board.sizes_m[k] * printed / border
        # texel edges of the marker's print: u from its west edge, v from its north edge
        u0, v0 = np.rint(mapping.pixel_from_pad([x + side / 2, y - side / 2]) + 0.5).astype(int)
        u1, v1 = np.rint(mapping.pixel_from_pad([x - side / 2, y + side / 2]) + 0.5).astype(int)
        cells = marker_bitmap(board.dictionary, int(board.marker_ids[k]))
        out[v0:v1, u0:u1] = cv2.resize(cells, (u1 - u0, v1 - v0), interpolation=cv2.INTER_NEAREST)
    return out


def reference_png(renderer: CameraRenderer, reference: Reference) -> bytes:
    """The reference image (noise-free view from ``c0``) encoded as PNG."""
    import cv2

    assert reference.p_w_c0 is not None and reference.R_w_c0 is not None
    img = renderer.render(reference.p_w_c0, reference.R_w_c0)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise RuntimeError("OpenCV could not encode the reference image as PNG")
    return bytes(buf.tobytes())


def write_video(
    path: str | os.PathLike[str],
    result: Any,
    renderer: CameraRenderer,
    *,
    R_b_c: NDArray[np.float64],
    p_b_c: NDArray[np.float64],
    rate_hz: float,
    rng: np.random.Generator,
    blur_sigma_px: float = 0.7,
    noise_grey: float = 2.0,
    progress: Callable[[int, int], None] | None = None,
    degradations: Degradations | None = None,
) -> None:
    """Write the camera video of a run (``mp4v``) atomically.

    Parameters
    ----------
    path : str or PathLike
        ``.mp4`` file.
    result : SimResult
        Its camera-rate truth gives the camera poses.
    renderer : CameraRenderer
    R_b_c, p_b_c : camera mount.
    rate_hz : float
        Frame rate of the video (the camera rate).
    rng : numpy.random.Generator
        Sensor noise (``noise_grey`` grey levels std after a ``blur_sigma_px`` Gaussian blur).
    degradations : Degradations, optional
        The camera effects instead (:meth:`CameraRenderer.render_frame`, ``blur_sigma_px`` and
        ``noise_grey`` unused): each frame is exposed about its truth pose, the camera moving
        with the frame's true linear and angular velocity (:func:`frame_motion`).
    """
    import cv2

    from vislog.errors import InputError, OutputError

    target = Path(path)
    with atomic_path(target, suffix=".mp4") as tmp:  # OpenCV picks the container by suffix
        size = (renderer.camera.width, renderer.camera.height)
        writer = cv2.VideoWriter(
            str(tmp), cv2.VideoWriter.fourcc(*"mp4v"), float(rate_hz), size, False
        )
        if not writer.isOpened():
            import shutil

            if shutil.disk_usage(tmp.parent).free < 1 << 20:
                raise OutputError(
                    f"cannot write {target}: No space left on device; "
                    "free some space or choose another place"
                )
            raise InputError(f"cannot write {target}: OpenCV has no mp4v video encoder here")
        n = len(result.t_ns)
        for i in range(n):
            if degradations is not None:
                pose_at = frame_motion(result, i, R_b_c, p_b_c)
                writer.write(renderer.render_frame(pose_at, degradations, rng))
            else:
                p_w_c, R_w_c = camera_pose(result.p_w_b[i], result.R_w_b[i], R_b_c, p_b_c)
                img = renderer.render(p_w_c, R_w_c).astype(np.float32)
                if blur_sigma_px > 0:
                    img = np.asarray(cv2.GaussianBlur(img, (0, 0), blur_sigma_px), dtype=np.float32)
                img = img + rng.standard_normal(img.shape).astype(np.float32) * noise_grey
                writer.write(np.clip(np.rint(img), 0, 255).astype(np.uint8))
            if progress is not None:
                progress(i + 1, n)
        writer.release()
        _check_video(tmp, target, n)


def frame_motion(
    result: Any, i: int, R_b_c: NDArray[np.float64], p_b_c: NDArray[np.float64]
) -> PoseAt:
    """The camera's motion about frame ``i`` of a run: its truth pose, moving with the true
    body velocities (:func:`~vislog.io.outputs.degradations.constant_twist`): camera
    ``omega_c = R_b_c^T omega_b`` and ``v_w,c = v_w + R_w_b (omega_b x p_b_c)``."""
    p_w_c, R_w_c = camera_pose(result.p_w_b[i], result.R_w_b[i], R_b_c, p_b_c)
    omega_b = np.asarray(result.omega_b[i], dtype=np.float64)
    v_w_c = result.v_w[i] + result.R_w_b[i] @ np.cross(omega_b, p_b_c)
    return constant_twist(p_w_c, R_w_c, v_w_c, R_b_c.T @ omega_b)


def _check_video(tmp: Path, target: Path, n_frames: int) -> None:
    """Raise :class:`vislog.errors.OutputError` when OpenCV's writer left a video that does not
    open with ``n_frames`` frames: its writer drops write errors (a full disk) silently, and the
    mp4's index is written last."""
    import cv2

    from vislog.errors import OutputError

    cap = cv2.VideoCapture(str(tmp))
    try:
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()
    if count != n_frames:
        raise OutputError(
            f"cannot write {target}: the video encoder left {count} of {n_frames} frames "
            "(a full disk?); free some space or choose another place"
        )


# --------------------------------------------------------------------------------------------
# Writers


def _controls(result: Any) -> dict[str, NDArray[Any]]:
    return {
        "t_ns": result.u_t_ns,
        "T_M_N": result.T_M_N,
        "T_T_N": result.T_T_N,
        "a1s_rad": result.a1s_rad,
        "b1s_rad": result.b1s_rad,
    }


def touchdown_metadata(summary: Mapping[str, Any]) -> dict[str, str]:
    """The ``touchdown`` metadata record (strings) from a summary's ``touchdown`` entry."""
    td = summary.get("touchdown")
    if td is None:
        return {"success": "false", "outcome": str(summary.get("outcome", ""))}
    out = {k: str(v) for k, v in td.items() if not isinstance(v, list)}
    x, y, z = td["position_m"]
    out.update({"x_m": repr(float(x)), "y_m": repr(float(y)), "z_m": repr(float(z))})
    out["success"] = "true" if td["success"] else "false"
    return out


def write_sim_mcap(
    path: str | os.PathLike[str],
    *,
    result: Any,
    tracks: TrackLog,
    camera: CameraModel,
    reference: Reference,
    outputs: list[StateEstimate] | None,
    estimate_status: tuple[NDArray[Any], NDArray[Any], NDArray[Any]] | None,
    summary: Mapping[str, Any],
    reference_image: bytes | None,
    deck: Any = None,
) -> None:
    """Write the simulation log (module docstring for the topics).

    ``deck`` (a :class:`vislog.sim.deck.DeckSamples`) adds ``/vislog/deck/pose``."""
    from vislog.io.logs.mcap import write_log

    sim_md = {str(k): str(v) for k, v in summary.get("simulation", {}).items()}
    write_log(
        path,
        tracks=short_tracks(tracks),
        camera=camera,
        reference=reference,
        truth=truth_trajectory(result),
        estimates=None if outputs is None else estimate_trajectory(outputs),
        estimate_status=estimate_status,
        controls=_controls(result),
        metadata={"touchdown": touchdown_metadata(summary), "simulation": sim_md},
        reference_image_png=reference_image,
        deck=None if deck is None else _deck_pose(deck),
    )


def _deck_pose(deck: Any) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any]]:
    from vislog.geometry.so3 import quat_wxyz_from_matrix

    t_ns = np.round(np.asarray(deck.t_s) * 1e9).astype(np.int64)
    return t_ns, np.asarray(deck.p_n_d), np.asarray(quat_wxyz_from_matrix(deck.R_n_d))


#: Columns of ``deck.csv`` (pose and velocity of the ship deck in NED, ``vislog.sim.deck``).
DECK_COLUMNS = (
    "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
)  # fmt: skip


def write_deck_csv(path: str | os.PathLike[str], deck: Any) -> None:
    """Write ``deck.csv``: the pad centre (m) and deck attitude (deck to NED) in NED, the
    pad-centre velocity in NED (m/s) and the deck's angular velocity in the deck frame (rad/s)."""
    from vislog.io.tables import write_table

    _, p, q = _deck_pose(deck)
    data = np.column_stack([deck.t_s, p, q, deck.v_n, deck.omega_d])
    write_table(path, {name: data[:, i] for i, name in enumerate(DECK_COLUMNS)}, "csv")


def write_csv_dir(
    directory: str | os.PathLike[str],
    *,
    result: Any,
    tracks: TrackLog,
    camera: CameraModel,
    reference: Reference,
    outputs: list[StateEstimate] | None,
    vision_columns: Mapping[str, NDArray[Any]] | None,
    summary: Mapping[str, Any],
    reference_image: bytes | None,
) -> list[Path]:
    """Write the CSV folder (module docstring); returns the files written."""
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.config.reference import write_reference_yaml
    from vislog.io.logs.tracks_csv import write_tracks_csv
    from vislog.io.tables import write_table

    d = ensure_directory(directory, option="--csv-dir")
    written = []
    write_table(d / "truth.csv", truth_columns(result), "csv")
    written.append(d / "truth.csv")
    write_tracks_csv(d / "tracks.csv", short_tracks(tracks))
    written.append(d / "tracks.csv")
    write_camera_yaml(d / "camera.yaml", camera)
    written.append(d / "camera.yaml")
    image = None
    if reference_image is not None:
        with atomic_output(d / "reference.png") as fh:
            fh.write(reference_image)
        written.append(d / "reference.png")
        image = "reference.png"
    write_reference_yaml(d / "reference.yaml", reference, image=image)
    written.append(d / "reference.yaml")
    if outputs is not None:
        write_table(d / "estimates.csv", estimate_columns(outputs), "csv")
        written.append(d / "estimates.csv")
    if vision_columns:
        write_table(d / "vision_estimates.csv", vision_columns, "csv")
        written.append(d / "vision_estimates.csv")
    write_json(d / "summary.json", summary)
    written.append(d / "summary.json")
    return written
