"""Images in the loop (``vision = "images"``): render each camera frame, find its features.

The simulator's core measures a camera frame through a
:class:`~vislog.sim.camera_sim.MeasurementSource`. With ``vision = "points"`` that is
:class:`~vislog.sim.camera_sim.CameraSim` (the pad's features projected, plus Gaussian noise).
:class:`ImageCameraSim` is the other one, built here because it needs OpenCV. For each frame it:

1. **forms the image** from the true state (:class:`SensorImage`, or any :class:`ImageModel`):
   the pad seen by the camera, by :class:`~vislog.io.outputs.simulation.CameraRenderer`'s
   texture pyramid and mapping (the renderer of ``vislog simulate --video``: the default pad's
   texture, or a printed board's markers), a Gaussian blur of ``blur_sigma_px`` (optics) and
   sensor noise of ``noise_grey`` grey levels (read noise), rounded to 8 bits;
2. **finds the features** with the code that ``vislog track`` and ``vislog estimate`` run on a
   video (:mod:`vislog.video.pipeline`): the reference-image tracker
   :class:`~vislog.video.frontend.PadTracker` (KLT against the warped reference image, MAGSAC
   outlier rejection, ORB re-detection when the pad is lost) or, for a ``board:`` pad,
   :class:`~vislog.video.board_frontend.BoardTracker` (the ArUco/AprilTag detector);
3. **differentiates the tracks** with the pipeline's own frame log and
   :func:`~vislog.estimation.flow.velocities_from_tracks`. In the loop only the past exists,
   so a frame's image velocity is the backward difference to the previous frame,
   ``(uv_k - uv_{k-1}) / (t_k - t_{k-1})`` (px/s), the one-sided end of a video's central
   difference; a feature first seen in this frame has none (NaN);
4. **adds the correspondence noise** of the scenario, as points mode does: i.i.d. Gaussian
   ``noise_px`` (px) on the found pixels and ``flow_noise_pxps`` (px/s) on their velocities,
   from the same seeded draws as :class:`~vislog.sim.camera_sim.CameraSim` (the same count and
   order per frame), and the feature and frame dropouts.

So the noise of a found feature is the detector's own error (under the image's blur and
sensor noise, measured in ``docs/simulation-vision.md`` section 7) plus the paper's additive
``noise_px``; ``noise_px = 0`` gives the camera alone. The estimators and the controller get
exactly the result, quantized like points mode's tracks.

Degradations (motion blur over the exposure, rolling shutter, other sensor noise) plug in as an
:class:`ImageModel`: ``image(render, t_ns, truth, rng)`` may render several poses (the truth
carries the velocities) and combine them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.io.outputs.simulation import GROUND_GREY, CameraRenderer, board_texture
from vislog.sim.camera_sim import (
    CameraSimConfig,
    FrameMeasurement,
    MeasurementSourceFactory,
    camera_pose,
    project_velocities,
    quantize,
)
from vislog.sim.pad import Pad, TextureMapping
from vislog.video.frontend import FrameTracks, FrontEndConfig, PadTracker
from vislog.video.pipeline import _FrameLog, reference_features

__all__ = [
    "IN_LOOP_FRONTEND",
    "ImageCameraSim",
    "ImageModel",
    "SensorImage",
    "image_measurement_source",
    "render_pinhole",
]

FloatArray = NDArray[np.float64]
Image = NDArray[np.uint8]
#: ``render(p_w_c, R_w_c) -> (height, width) uint8``: the noise-free view of the pad from a
#: camera pose in ``w`` (m; camera to ``w``).
Render = Callable[[FloatArray, FloatArray], Image]

#: Side of the finest texture level of the in-loop renderer, px: 1.8 mm per texel on the
#: default 3.6 m pad, finer than an image pixel down to 0.7 m camera height (a pixel covers
#: 0.75 mm of pad at touchdown, where the centre marker's 3 cm checkers are still 40 px wide).
TEXTURE_PX = 2048


#: The front end of the loop: ``vislog track``'s settings except three. ``min_features = 6``
#: (not 8): below 0.37 m camera height only the centre marker's 8 X-corners and a few of the
#: H's are in view, magnified about 6x against the reference image taken at 2 m, and KLT
#: against that blurred reference keeps 6 to 8 of them; with 8 the pad is lost for the last
#: 5 frames before touchdown on seed 0 (0.17 s open loop, which tipped it past 5 deg). And
#: ``lk_levels = 2`` (not 3): between frames 1/30 s apart the constant-motion prediction is
#: within a few pixels, so the third pyramid level only costs time (a quarter of the
#: tracking's). And ``heading_prior``: the default pad looks the same turned by 180 deg, and
#: without a prior on the heading the first detection locked onto the mirror solution on one
#: seed in ten (4.5 m off from the first frame, a crash 4.5 s later); with it the first
#: detection, like every re-detection, stays within 90 deg of the reference's heading.
IN_LOOP_FRONTEND = FrontEndConfig(min_features=6, lk_levels=2, heading_prior=True)


class ImageModel(Protocol):
    """Forms the camera image of one frame (the hook for image degradations)."""

    def image(self, render: Render, t_ns: int, truth: Any, rng: np.random.Generator) -> Image:
        """The 8-bit image ``(height, width)`` taken at ``t_ns`` (ns) from the true body state
        ``truth`` (``p_w_b``, ``v_w``, ``R_w_b``, ``omega_b``; the camera pose of a body pose
        is :func:`~vislog.sim.camera_sim.camera_pose` with the model's mount), with noise from
        ``rng``."""
        ...


class SensorImage:
    """A global-shutter image at the frame's instant: blur, then additive sensor noise.

    Parameters
    ----------
    R_b_c, p_b_c : (3, 3), (3,)
        Camera mount in the body frame.
    blur_sigma_px : float
        Gaussian blur of the optics, px (0.7, as ``vislog simulate --video``).
    noise_grey : float
        Std of the Gaussian sensor noise, grey levels of 255 (2.0, as ``--video``).

    Notes
    -----
    Drawing a fresh normal for each of the 307,200 pixels costs about 7 ms a frame here, half
    the frame's whole budget at 2x real time, so the noise of a frame is the ``(height,
    width)`` window at a random offset (two integer draws) of one ``(2 height, 2 width)`` field
    of i.i.d. N(0, ``noise_grey``²) values drawn at the first frame. Within a frame the noise
    is i.i.d. Gaussian; at any pixel, two frames see independent values unless their offsets
    are equal (probability 1/76,800 per pair of frames at 640 x 480).
    """

    def __init__(
        self,
        *,
        R_b_c: FloatArray,
        p_b_c: FloatArray,
        blur_sigma_px: float = 0.7,
        noise_grey: float = 2.0,
    ) -> None:
        if not (math.isfinite(blur_sigma_px) and blur_sigma_px >= 0):
            raise ValueError(f"blur_sigma_px must be >= 0, got {blur_sigma_px}")
        if not (math.isfinite(noise_grey) and noise_grey >= 0):
            raise ValueError(f"noise_grey must be >= 0, got {noise_grey}")
        self.R_b_c = np.asarray(R_b_c, dtype=np.float64)
        self.p_b_c = np.asarray(p_b_c, dtype=np.float64)
        self.blur_sigma_px = float(blur_sigma_px)
        self.noise_grey = float(noise_grey)
        self._field: NDArray[np.float32] | None = None

    def image(self, render: Render, t_ns: int, truth: Any, rng: np.random.Generator) -> Image:
        """Render at the true pose, blur, add noise, round and clip to 8 bits."""
        import cv2

        p_w_c, R_w_c = camera_pose(truth.p_w_b, truth.R_w_b, self.R_b_c, self.p_b_c)
        img = render(p_w_c, R_w_c)
        h, w = img.shape
        if self.blur_sigma_px > 0:
            # cv2.GaussianBlur of the float image (its kernel: 4 sigma each side for floats),
            # 8 bits in, float32 out, in one call
            k = cv2.getGaussianKernel(round(8 * self.blur_sigma_px + 1) | 1,
                                      self.blur_sigma_px, cv2.CV_32F)  # fmt: skip
            blurred = cv2.sepFilter2D(img, cv2.CV_32F, k, k, borderType=cv2.BORDER_REFLECT_101)
        else:
            blurred = img.astype(np.float32)
        if self.noise_grey > 0:
            if self._field is None:
                self._field = rng.standard_normal((2 * h, 2 * w), dtype=np.float32) * np.float32(
                    self.noise_grey
                )
            oy, ox = (int(v) for v in rng.integers(0, (h, w), endpoint=True))
            noise = self._field[oy : oy + h, ox : ox + w]
        else:
            noise = np.zeros((h, w), np.float32)
        # sum, rounded to nearest and saturated to 0..255
        return np.asarray(cv2.add(blurred, noise, dtype=cv2.CV_8U), dtype=np.uint8)


def render_pinhole(renderer: CameraRenderer, p_w_c: FloatArray, R_w_c: FloatArray) -> Image:
    """:meth:`CameraRenderer.render` for a camera without distortion, by one homography warp.

    The pad plane ``z = 0`` maps to a distortion-free image by the homography
    ``u ~ K R_w_c^T [e1 e2 -p_w_c]`` (pad metres, camera pose in ``w``), so one
    :func:`cv2.warpPerspective` (bilinear, from the same pyramid level the renderer picks, in
    the renderer's texture mapping) replaces its per-pixel ray cast, 10-30 times faster. On the
    finest level the two images are equal. On a coarser level ``k`` the texel ``j`` is centred
    on finest texel ``2^k j``, as :func:`cv2.pyrDown` made it; the ray cast (of ``vislog
    simulate --video``) maps it as a texture of its own size, half a finest texel off per level
    (0.2-0.5 px in the image at 2-6 m). A camera with distortion, or a view that reaches the
    horizon, falls back to the ray cast.
    """
    import cv2

    camera = renderer.camera
    if camera.has_distortion or not _sees_only_ground(renderer, R_w_c):
        return renderer.render(p_w_c, R_w_c)
    height = max(-float(p_w_c[2]), 1e-3)
    texel_m = 2.0 * renderer.pad.half_extent_m / renderer.texture_px
    level = int(
        np.clip(
            np.floor(np.log2(max(height / float(camera.fx) / texel_m, 1.0))),
            0,
            len(renderer.levels) - 1,
        )
    )
    tex = renderer.levels[level]
    # image pixel <- pad (x, y, 1) <- texture pixel (u_t, v_t, 1)
    M = (
        np.diag([0.5**level, 0.5**level, 1.0])
        @ TextureMapping(renderer.texture_px, renderer.pad.half_extent_m).matrix_pixel_from_pad()
    )
    R_c_w = np.asarray(R_w_c, dtype=np.float64).T
    t_c = -R_c_w @ np.asarray(p_w_c, dtype=np.float64)
    H_img_pad = camera.K @ np.column_stack([R_c_w[:, 0], R_c_w[:, 1], t_c])
    H = H_img_pad @ np.linalg.inv(M)
    out = cv2.warpPerspective(
        tex, H / H[2, 2], (camera.width, camera.height), flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=GROUND_GREY,
    )  # fmt: skip
    return np.asarray(out, dtype=np.uint8)


def _sees_only_ground(renderer: CameraRenderer, R_w_c: FloatArray) -> bool:
    """True when the rays of the four image corners all point down (``z_w > 0``)."""
    rays = renderer.rays_c[[0, 0, -1, -1], [0, -1, 0, -1]] @ np.asarray(R_w_c).T
    return bool(np.all(rays[:, 2] > 1e-6))


class ImageCameraSim:
    """The measurement source of ``vision = "images"`` (module docstring, steps 1-4).

    Parameters
    ----------
    config : CameraSimConfig
        Camera, mount, rate, the additive noise ``noise_px`` / ``flow_noise_pxps`` and the
        dropouts (as points mode).
    rng : numpy.random.Generator
        The camera's seeded generator: the additive noise and dropouts (the draws of
        :class:`~vislog.sim.camera_sim.CameraSim`); the image noise comes from a generator
        spawned from it (:meth:`numpy.random.Generator.spawn`).
    pad : Pad
    reference : Reference
        The estimators' reference: the pad's features seen from ``c0`` (the tracker's reference
        image is rendered there) or a board reference (its markers are detected).
    renderer : CameraRenderer
        Renders the pad for ``config.camera`` (the default pad's texture or a board's).
    frontend : FrontEndConfig, optional
        Front-end settings (``vislog track``'s defaults).
    image_model : ImageModel, optional
        Default :class:`SensorImage` with the camera's mount.
    reference_image : (height, width) uint8, optional
        The reference image of the tracker (default: rendered noise-free from ``c0``).
    """

    def __init__(
        self,
        config: CameraSimConfig,
        rng: np.random.Generator,
        pad: Pad,
        reference: Reference,
        *,
        renderer: CameraRenderer,
        frontend: FrontEndConfig | None = None,
        image_model: ImageModel | None = None,
        reference_image: Image | None = None,
    ) -> None:
        self.config = config
        self.pad = pad
        self.rng = rng
        self.image_rng = rng.spawn(1)[0]
        self.renderer = renderer
        self.image_model: ImageModel = image_model or SensorImage(
            R_b_c=config.R_b_c, p_b_c=config.p_b_c
        )
        self.tracker = _tracker(reference, config.camera, frontend or IN_LOOP_FRONTEND,
                                renderer, reference_image)  # fmt: skip
        self._index = {int(f): i for i, f in enumerate(pad.feature_ids)}
        self._log = _FrameLog()
        self._frame = 0
        #: Per frame: the tracker's status (``vislog.video.frontend.STATUS_NAMES`` index, -1
        #: for a dropped frame) and the found pixels' error against the true projections
        #: before the additive noise (px, ``(K, 2)``): the detector's own error.
        self.status: list[int] = []
        self.detector_error_px: list[FloatArray] = []

    @property
    def camera(self) -> CameraModel:
        return self.config.camera

    def render(self, p_w_c: FloatArray, R_w_c: FloatArray) -> Image:
        """The noise-free view from a camera pose (:func:`render_pinhole`)."""
        return render_pinhole(self.renderer, p_w_c, R_w_c)

    def measure(self, t_ns: int, truth: Any) -> FrameMeasurement:
        """Render the frame at ``t_ns`` from the true state and return what the front end finds
        (plus the additive noise); a dropped frame is not seen by the tracker at all."""
        cfg = self.config
        M = self.pad.n_features
        noise_uv = self.rng.standard_normal((M, 2)) * cfg.noise_px
        noise_duv = self.rng.standard_normal((M, 2)) * cfg.flow_sigma_pxps
        keep_draw = self.rng.random(M) >= cfg.dropout_prob
        keep_frame = bool(self.rng.random() >= cfg.frame_dropout_prob)
        frame = self._frame
        self._frame += 1
        if not keep_frame:
            self.status.append(-1)
            self.detector_error_px.append(np.zeros((0, 2)))
            return self._empty(t_ns, frame)
        img = self.image_model.image(self.render, int(t_ns), truth, self.image_rng)
        ft: FrameTracks = self.tracker.track(img)
        self.status.append(int(ft.status))
        self._log.add(frame, int(t_ns), ft.status, ft.detected, ft.feature_id, ft.uv_px)
        tl = self._log.take(final=True)
        found = tl.feature_id >= 0
        fid = tl.feature_id[found]
        uv_found = np.stack([tl.u_px[found], tl.v_px[found]], axis=-1)
        assert tl.du_pxps is not None and tl.dv_pxps is not None
        duv_found = np.stack([tl.du_pxps[found], tl.dv_pxps[found]], axis=-1)
        idx = np.array([self._index[int(f)] for f in fid], dtype=np.int64)
        uv_true, duv_true, _ = project_velocities(
            cfg.camera, self.pad.points_w[idx], truth.p_w_b, truth.v_w, truth.R_w_b,
            truth.omega_b, cfg.R_b_c, cfg.p_b_c,
        )  # fmt: skip
        self.detector_error_px.append(uv_found - uv_true)
        uv_meas = quantize(uv_found + noise_uv[idx], cfg.quantum_px)
        duv_meas = quantize(duv_found + noise_duv[idx], cfg.quantum_px)
        keep = keep_draw[idx] & cfg.camera.in_image(uv_meas)
        return FrameMeasurement(
            t_ns=int(t_ns), frame=frame, feature_id=fid[keep], uv_px=uv_meas[keep],
            duv_pxps=duv_meas[keep], uv_true_px=uv_true[keep], duv_true_pxps=duv_true[keep],
            velocity_lag_s=0.5 / cfg.rate_hz,
        )  # fmt: skip

    def _empty(self, t_ns: int, frame: int) -> FrameMeasurement:
        z = np.zeros((0, 2))
        return FrameMeasurement(
            t_ns=int(t_ns), frame=frame, feature_id=np.zeros(0, dtype=np.int64), uv_px=z,
            duv_pxps=z, uv_true_px=z, duv_true_pxps=z,
        )  # fmt: skip

    def stats(self) -> dict[str, float | int]:
        """Frames tracked and lost, and the detector's own pixel error over the found features
        (RMS per coordinate, median and 95th percentile of the 2-D error, px)."""
        st = np.asarray(self.status, dtype=np.int64)
        err = np.concatenate(self.detector_error_px) if self.detector_error_px else np.zeros((0, 2))
        norm = np.linalg.norm(err, axis=1)
        n = int(norm.size)
        return {
            "frames": int(st.size),
            "frames_tracked": int(np.sum(st == 0)),
            "frames_lost": int(np.sum(st > 0)),
            "frames_dropped": int(np.sum(st < 0)),
            "features_found": n,
            "detector_error_rms_px": float(np.sqrt(np.mean(err**2))) if n else math.nan,
            "detector_error_median_px": float(np.median(norm)) if n else math.nan,
            "detector_error_p95_px": float(np.percentile(norm, 95)) if n else math.nan,
        }


def _tracker(
    reference: Reference,
    camera: CameraModel,
    frontend: FrontEndConfig,
    renderer: CameraRenderer,
    reference_image: Image | None,
) -> Any:
    """The front end ``vislog track`` builds for this reference
    (:class:`~vislog.video.pipeline.TrackingRun`): a board's detector, or the reference-image
    tracker on the reference's listed features."""
    if reference.board is not None:
        from vislog.video.board_frontend import BoardTracker, board_reference

        return BoardTracker(board_reference(reference, camera), camera, frontend)
    if reference_image is None:
        assert reference.p_w_c0 is not None and reference.R_w_c0 is not None
        reference_image = render_pinhole(renderer, reference.p_w_c0, reference.R_w_c0)
    ref, _ = reference_features(reference, reference_image, frontend)
    return PadTracker(reference_image, ref.feature_ids, ref.uv_px, camera, frontend)


def image_measurement_source(
    *,
    board: Any = None,
    texture_px: int = TEXTURE_PX,
    frontend: FrontEndConfig | None = None,
    image_model: Callable[[CameraSimConfig], ImageModel] | None = None,
) -> MeasurementSourceFactory:
    """The ``measurement_source`` of :func:`vislog.sim.observers.build_observer` for images.

    Parameters
    ----------
    board : vislog.geometry.board.Board, optional
        Render this printed board's markers (``vislog simulate --pad board.yaml``) instead of
        the pad's own texture.
    texture_px : int
        Side of the renderer's finest texture level, px (:data:`TEXTURE_PX`).
    frontend : FrontEndConfig, optional
        Front-end settings (:data:`IN_LOOP_FRONTEND`).
    image_model : callable, optional
        ``image_model(config) -> ImageModel`` (default :class:`SensorImage` with the mount).

    Returns
    -------
    callable
        ``(config, rng, pad, reference) -> ImageCameraSim``. The renderer (its texture
        pyramid) and the reference image are built once per camera, pad and reference object and
        shared by the sources it makes (the flights of a campaign chunk).
    """
    renderers: dict[tuple[Any, ...], CameraRenderer] = {}  # a renderer keeps its pad alive
    # the reference is kept with its image, so that its id is not reused while cached
    ref_images: dict[tuple[int, tuple[Any, ...]], tuple[Reference, Image]] = {}

    def make(
        config: CameraSimConfig, rng: np.random.Generator, pad: Pad, reference: Reference
    ) -> ImageCameraSim:
        cam = config.camera
        key = (id(pad), cam.model, cam.width, cam.height, cam.K.tobytes(), cam.D.tobytes())
        renderer = renderers.get(key)
        if renderer is None:
            texture = None if board is None else board_texture(board, texture_px)
            renderer = CameraRenderer(cam, pad, texture_px=texture_px, texture=texture)
            renderers[key] = renderer
        ref_image = None
        if reference.board is None:
            rkey = (id(reference), key)
            if rkey not in ref_images:
                assert reference.p_w_c0 is not None and reference.R_w_c0 is not None
                image = render_pinhole(renderer, reference.p_w_c0, reference.R_w_c0)
                ref_images[rkey] = (reference, image)
            ref_image = ref_images[rkey][1]
        return ImageCameraSim(
            config, rng, pad, reference, renderer=renderer, frontend=frontend,
            image_model=None if image_model is None else image_model(config),
            reference_image=ref_image,
        )  # fmt: skip

    return make
