"""Observers that put simulated vision in the closed loop (:class:`~vislog.sim.observer.Observer`).

Each observer owns a :class:`~vislog.sim.camera_sim.CameraSim` (seeded), turns the true state
into a frame of noisy tracks at ``rate_hz``, estimates the state from it and keeps everything it
produced: :attr:`VisionObserverBase.frames` (the track log), :attr:`VisionObserverBase.results`
(the estimator output of each frame) and :attr:`VisionObserverBase.outputs` (what it returned).

- :class:`VisionObserver`: pure vision, the paper's loop. Pose from the discrete (reference
  homography) estimate, body velocities from the differential estimate, both by
  :func:`vislog.estimation.planar.estimate_tracks` on one frame at a time (F = 1);
  ``v_w = R_w_b v_b``.
- :class:`ImuAidedObserver`: attitude and body rates from a simulated IMU; position and velocity
  from vision. ``method="attitude_aided"`` (default) solves the attitude-aided linear least
  squares of helicopter.md section 4 (:func:`attitude_aided_position`,
  :func:`attitude_aided_velocity`), which is well conditioned far from the pad;
  ``method="planar"`` uses the paper's estimates and only replaces the attitude and rates.

Frames with too few features or an unusable estimate return ``None`` (the closed loop keeps its
last estimate).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import exp_so3, hat
from vislog.sim.camera_sim import (
    CameraSim,
    CameraSimConfig,
    FrameMeasurement,
    make_reference,
    tracklog_from_frames,
)
from vislog.sim.observer import StateEstimate
from vislog.sim.pad import Pad
from vislog.sim.state import RigidBodyState

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Fewest features the attitude-aided least squares accepts (2 would do; 3 gives redundancy).
MIN_AIDED_POINTS = 3


def pad_points_from_reference(
    reference: Reference, camera: CameraModel
) -> tuple[IntArray, FloatArray]:
    """Pad-frame coordinates of the reference features, from the reference image and ``d0``.

    Back-projects each reference pixel onto the plane ``n_c0^T X = d0``:
    ``X_c0 = d0 x0 / (n_c0^T x0)``, ``X_w = R_w_c0 X_c0 + p_w_c0``.

    Returns
    -------
    feature_ids : (M,) int64
    points_w : (M, 3) float64
        m, in the pad frame ``w``.
    """
    xy = camera.normalized_from_pixel(reference.uv_px)
    x0 = np.column_stack([xy, np.ones(xy.shape[0])])
    X_c0 = reference.distance_m * x0 / (x0 @ reference.normal_c0)[:, None]
    assert reference.R_w_c0 is not None and reference.p_w_c0 is not None
    return reference.feature_ids.copy(), X_c0 @ reference.R_w_c0.T + reference.p_w_c0


def attitude_aided_position(
    x_norm: FloatArray, points_w: FloatArray, R_w_c: FloatArray
) -> tuple[FloatArray, float]:
    """Camera position from bearings to known pad points and a known camera attitude.

    Solves ``hat(x_i) R_w_c^T (X_i - p_w_c) = 0`` for ``p_w_c`` by linear least squares
    (helicopter.md section 4): two independent rows per point, three unknowns.

    Parameters
    ----------
    x_norm : (K, 2)
        Normalized image points (undistorted) of the visible features.
    points_w : (K, 3)
        Their pad-frame positions, m.
    R_w_c : (3, 3)
        Camera attitude (e.g. IMU attitude times the mount ``R_b_c``).

    Returns
    -------
    p_w_c : (3,)
        m.
    cond : float
        Condition number of the normal matrix (inf when it is singular).
    """
    x = np.column_stack([x_norm, np.ones(x_norm.shape[0])])
    S = hat(x)  # (K, 3, 3)
    A = S @ R_w_c.T  # (K, 3, 3): rows multiply p
    b = np.einsum("kij,kj->ki", A, points_w)
    A2 = A.reshape(-1, 3)
    b2 = b.reshape(-1)
    N = A2.T @ A2
    sv = np.linalg.svd(N, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    p, *_ = np.linalg.lstsq(A2, b2, rcond=None)
    return p, cond


def attitude_aided_velocity(
    x_norm: FloatArray,
    xdot_norm: FloatArray,
    depth_m: FloatArray,
    omega_c: FloatArray,
) -> FloatArray:
    """Camera linear velocity in ``c`` from image velocities, known depths and known rates.

    From paper eq. (2), ``dX/dt = -hat(omega_c) X - v_c`` with ``X = Z x``, the image motion is
    ``Z dx = (I - x e3^T)(-hat(omega_c) X - v_c)`` (first two rows); this is linear in ``v_c``
    and solved by least squares over the visible points.

    Parameters
    ----------
    x_norm, xdot_norm : (K, 2)
        Normalized image points and their velocities (1/s).
    depth_m : (K,)
        Depths ``Z`` (m), e.g. from :func:`attitude_aided_position`.
    omega_c : (3,)
        Camera angular velocity in ``c``, rad/s.

    Returns
    -------
    (3,) float64
        ``v_c = R_w_c^T dp_w_c/dt``, m/s.
    """
    K = x_norm.shape[0]
    x = np.column_stack([x_norm, np.ones(K)])
    P = np.zeros((K, 2, 3))
    P[:, 0, 0] = 1.0
    P[:, 1, 1] = 1.0
    P[:, :, 2] = -x_norm  # rows 1-2 of (I - x e3^T)
    X = depth_m[:, None] * x
    rot = -np.cross(omega_c, X)  # -hat(omega) X
    rhs = np.einsum("kij,kj->ki", P, rot) - depth_m[:, None] * xdot_norm  # = P v_c
    v, *_ = np.linalg.lstsq(P.reshape(-1, 3), rhs.reshape(-1), rcond=None)
    return np.asarray(v)


@dataclass(frozen=True, slots=True, kw_only=True)
class ImuConfig:
    """Simulated IMU attitude and gyro (white Gaussian errors, no bias).

    Attributes
    ----------
    attitude_noise_rad : float
        Std of each component of the attitude error rotation vector, rad (default 0.3 deg).
    gyro_noise_radps : float
        Std of each gyro component, rad/s.
    """

    attitude_noise_rad: float = float(np.deg2rad(0.3))
    gyro_noise_radps: float = 0.005


class SimulatedImu:
    """``R_meas = R_w_b exp(hat(n_R))``, ``omega_meas = omega_b + n_w`` from a seeded rng."""

    def __init__(self, config: ImuConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng

    def measure(self, truth: RigidBodyState) -> tuple[FloatArray, FloatArray]:
        """``(R_w_b (3, 3), omega_b (3,) rad/s)`` as measured."""
        n_R = self.rng.standard_normal(3) * self.config.attitude_noise_rad
        n_w = self.rng.standard_normal(3) * self.config.gyro_noise_radps
        return truth.R_w_b @ exp_so3(n_R), truth.omega_b + n_w


class VisionObserverBase:
    """Shared bookkeeping: camera simulation, estimator call, logs of tracks and outputs."""

    #: Name used in logs and summaries.
    name = "vision"

    def __init__(
        self,
        camera_sim: CameraSim,
        reference: Reference,
        *,
        refine: bool = True,
        robust: bool = False,
    ) -> None:
        self.camera_sim = camera_sim
        self.reference = reference
        self.refine = refine
        self.robust = robust
        self.rate_hz = float(camera_sim.config.rate_hz)
        self.frames: list[FrameMeasurement] = []
        self.results: list[Any] = []
        self.outputs: list[StateEstimate] = []

    @property
    def camera(self) -> CameraModel:
        return self.camera_sim.camera

    def tracks(self) -> TrackLog:
        """All tracks produced so far (the log's ``/vision/tracks``)."""
        return tracklog_from_frames(self.frames)

    def estimate_columns(self) -> dict[str, np.ndarray]:
        """The estimator's output table of every frame with observations (in-loop, in order)."""
        tables = [r.columns() for r in self.results if r is not None and len(r.frame)]
        if not tables:
            return {}
        return {k: np.concatenate([t[k] for t in tables]) for k in tables[0]}

    def _planar(self, m: FrameMeasurement) -> Any:
        """The paper's discrete + differential estimates of one frame (F = 1), or None."""
        if m.n_features == 0:
            return None
        from vislog.estimation.planar import estimate_tracks

        return estimate_tracks(
            m.as_tracklog(),
            self.camera,
            self.reference,
            refine=self.refine,
            robust=self.robust,
            velocity_method="planar",
        )

    def _record(self, est: StateEstimate | None) -> StateEstimate | None:
        if est is not None:
            self.outputs.append(est)
        return est


class VisionObserver(VisionObserverBase):
    """Pure vision in the loop (the paper's Fig. 4): every state component from the camera."""

    name = "vision"

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        """Simulate one frame and return the vision estimate (``None`` if unusable)."""
        m = self.camera_sim.measure(t_ns, truth)
        self.frames.append(m)
        res = self._planar(m)
        self.results.append(res)
        if res is None or not (bool(res.pose_ok[0]) and bool(res.velocity_ok[0])):
            return None
        R_w_b = np.asarray(res.R_w_b[0])
        return self._record(
            StateEstimate(
                t_ns=int(t_ns),
                p_w_b=np.asarray(res.p_w_b[0], dtype=np.float64),
                v_w=R_w_b @ np.asarray(res.v_b[0]),
                R_w_b=R_w_b,
                omega_b=np.asarray(res.omega_b[0], dtype=np.float64),
            )
        )


class ImuAidedObserver(VisionObserverBase):
    """Vision position and velocity, attitude and body rates from a simulated IMU.

    Parameters
    ----------
    camera_sim, reference :
        As for :class:`VisionObserver`.
    imu : SimulatedImu
    method : {"attitude_aided", "planar"}
        How vision gives position and velocity (module docstring).
    """

    name = "imu"

    def __init__(
        self,
        camera_sim: CameraSim,
        reference: Reference,
        imu: SimulatedImu,
        *,
        method: str = "attitude_aided",
        refine: bool = True,
        robust: bool = False,
    ) -> None:
        super().__init__(camera_sim, reference, refine=refine, robust=robust)
        if method not in ("attitude_aided", "planar"):
            raise ValueError(f"unknown IMU-aided method {method!r}")
        self.imu = imu
        self.method = method
        self._ids, self._points_w = pad_points_from_reference(reference, self.camera)

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        """Simulate one frame and an IMU sample; fuse them into a state estimate."""
        m = self.camera_sim.measure(t_ns, truth)
        self.frames.append(m)
        R_w_b, omega_b = self.imu.measure(truth)
        if self.method == "planar":
            res = self._planar(m)
            self.results.append(res)
            if res is None or not (bool(res.pose_ok[0]) and bool(res.velocity_ok[0])):
                return None
            p_w_b = np.asarray(res.p_w_b[0], dtype=np.float64)
            v_w = R_w_b @ np.asarray(res.v_b[0])
        else:
            self.results.append(None)
            pv = self._aided(m, R_w_b, omega_b)
            if pv is None:
                return None
            p_w_b, v_w = pv
        return self._record(
            StateEstimate(t_ns=int(t_ns), p_w_b=p_w_b, v_w=v_w, R_w_b=R_w_b, omega_b=omega_b)
        )

    def _aided(
        self, m: FrameMeasurement, R_w_b: FloatArray, omega_b: FloatArray
    ) -> tuple[FloatArray, FloatArray] | None:
        known = np.isin(m.feature_id, self._ids)
        if int(known.sum()) < MIN_AIDED_POINTS:
            return None
        idx = np.searchsorted(self._ids, m.feature_id[known])
        X_w = self._points_w[idx]
        cfg = self.camera_sim.config
        R_w_c = R_w_b @ cfg.R_b_c
        x = self.camera.normalized_from_pixel(m.uv_px[known])
        xdot = self.camera.normalized_velocity_from_pixel(m.uv_px[known], m.duv_pxps[known])
        p_w_c, cond = attitude_aided_position(x, X_w, R_w_c)
        if not np.isfinite(cond) or cond > 1e8:
            return None
        depth = (X_w - p_w_c) @ R_w_c[:, 2]
        if np.any(depth <= 0):
            return None
        omega_c = cfg.R_b_c.T @ omega_b
        v_c = attitude_aided_velocity(x, xdot, depth, omega_c)
        p_w_b = p_w_c - R_w_b @ cfg.p_b_c
        # dp_w_c/dt = v_w + R_w_b (omega_b x p_b_c)
        v_w = R_w_c @ v_c - R_w_b @ np.cross(omega_b, cfg.p_b_c)
        return p_w_b, v_w


#: Observer kinds of :func:`build_observer` (and ``vislog simulate --observer``).
OBSERVER_KINDS = ("vision", "truth", "imu", "kalman")


@dataclass(frozen=True, slots=True, kw_only=True)
class VisionSetup:
    """What :func:`build_observer` made: the observer and the sensors behind it.

    Attributes
    ----------
    observer : Observer
        Ready for :func:`vislog.sim.closed_loop.run_closed_loop`.
    camera_config : CameraSimConfig
    reference : Reference
        The stored reference image (also for ``--observer truth``, so the log is complete).
    pad : Pad
    vision : VisionObserverBase or None
        The observer again when it uses vision (it holds the tracks and estimates), else
        ``None`` (truth: a shadow camera still records the tracks, see ``shadow_camera``).
    shadow_camera : CameraSim or None
        For ``truth``: a camera that is not in the loop, sampled by the caller only to write
        realistic tracks into the log.
    """

    observer: Any
    camera_config: CameraSimConfig
    reference: Reference
    pad: Pad
    vision: VisionObserverBase | None
    shadow_camera: CameraSim | None


def camera_config_from_scenario(
    scenario: Any,
    *,
    flow_noise_pxps: float | None = None,
    feature_dropout_prob: float = 0.0,
) -> CameraSimConfig:
    """The simulated camera of a :class:`vislog.sim.scenario.Scenario`.

    Uses the scenario's ``camera_f_px``, image size, ``camera_hz``, ``noise_px``,
    ``flow_noise_pxps`` (unless ``flow_noise_pxps`` is given here) and ``dropout_prob`` (as the
    whole-frame dropout); ``feature_dropout_prob`` is per feature. Note that the
    :class:`~vislog.sim.scenario.Scenario` default ``flow_noise_pxps = 60`` (2 px per frame)
    is too noisy for the pure-vision loop; ``vislog simulate`` uses ``noise_px`` in px/s
    instead (:mod:`vislog.sim.camera_sim` explains why).
    """
    camera = CameraModel.pinhole(
        float(scenario.camera_f_px), int(scenario.image_width_px), int(scenario.image_height_px)
    )
    return CameraSimConfig(
        camera=camera,
        rate_hz=float(scenario.camera_hz),
        noise_px=float(scenario.noise_px),
        flow_noise_pxps=float(
            scenario.flow_noise_pxps if flow_noise_pxps is None else flow_noise_pxps
        ),
        dropout_prob=float(feature_dropout_prob),
        frame_dropout_prob=float(scenario.dropout_prob),
    )


def build_observer(
    kind: str,
    scenario: Any,
    *,
    seed: int,
    flow_noise_pxps: float | None = None,
    feature_dropout_prob: float = 0.0,
    pad: Pad | None = None,
    imu: ImuConfig | None = None,
) -> VisionSetup:
    """Make the observer ``kind`` (:data:`OBSERVER_KINDS`) for a scenario, seeded.

    The camera and the IMU draw from independent streams spawned from ``seed``
    (:class:`numpy.random.SeedSequence`), so a seed gives the same camera noise whatever the
    observer. ``kalman`` uses the vision attitude (pure vision, filtered); the reference image
    is taken at the scenario's ``p_d_m`` and ``psi_d_rad``.
    """
    from vislog.sim.kalman import KalmanObserver
    from vislog.sim.observer import TruthObserver
    from vislog.sim.pad import default_pad

    if kind not in OBSERVER_KINDS:
        raise ValueError(f"unknown observer {kind!r}; expected one of {', '.join(OBSERVER_KINDS)}")
    pad = default_pad() if pad is None else pad
    cfg = camera_config_from_scenario(
        scenario, flow_noise_pxps=flow_noise_pxps, feature_dropout_prob=feature_dropout_prob
    )
    cam_seq, imu_seq = np.random.SeedSequence(int(seed)).spawn(2)
    cam = CameraSim(cfg, np.random.default_rng(cam_seq), pad=pad)
    reference = make_reference(
        cfg.camera,
        pad,
        R_b_c=cfg.R_b_c,
        p_b_c=cfg.p_b_c,
        p_d_w=np.asarray(scenario.p_d_m, dtype=np.float64),
        yaw_d=float(scenario.psi_d_rad),
    )
    imu_cfg = ImuConfig() if imu is None else imu
    vision: VisionObserverBase | None
    if kind == "truth":
        return VisionSetup(
            observer=TruthObserver(rate_hz=float(scenario.control_hz)),
            camera_config=cfg,
            reference=reference,
            pad=pad,
            vision=None,
            shadow_camera=cam,
        )
    if kind == "vision":
        vision = VisionObserver(cam, reference)
    elif kind == "imu":
        vision = ImuAidedObserver(
            cam, reference, SimulatedImu(imu_cfg, np.random.default_rng(imu_seq))
        )
    else:
        vision = KalmanObserver(cam, reference)
    return VisionSetup(
        observer=vision,
        camera_config=cfg,
        reference=reference,
        pad=pad,
        vision=vision,
        shadow_camera=None,
    )


def shadow_frames(camera_sim: CameraSim, result: Any) -> list[FrameMeasurement]:
    """Camera frames along a finished run's recorded truth (for observers without a camera).

    ``result`` is a :class:`vislog.sim.closed_loop.SimResult`; its samples are at the camera
    rate, so these are the frames a camera would have seen, though not used in the loop.
    """
    frames = []
    for i in range(len(result.t_ns)):
        truth = RigidBodyState(
            p_w_b=result.p_w_b[i],
            v_w=result.v_w[i],
            R_w_b=result.R_w_b[i],
            omega_b=result.omega_b[i],
        )
        frames.append(camera_sim.measure(int(result.t_ns[i]), truth))
    return frames


_NAN_ERRORS: dict[str, float | int] = {
    "n": 0,
    "position_rms_m": float("nan"),
    "position_max_m": float("nan"),
    "velocity_rms_mps": float("nan"),
    "attitude_rms_deg": float("nan"),
    "omega_rms_radps": float("nan"),
}


def error_stats(
    est: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    truth: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> dict[str, float | int]:
    """RMS and max errors of ``(p_w_b (N,3), v_w (N,3), R_w_b (N,3,3), omega_b (N,3))`` stacks.

    Rows with a non-finite estimate are skipped. Keys: ``n``, ``position_rms_m``,
    ``position_max_m``, ``velocity_rms_mps`` (in ``w``), ``attitude_rms_deg`` (geodesic angle),
    ``omega_rms_radps``; NaN when ``n = 0``.
    """
    p, v, R, w = (np.asarray(a, dtype=np.float64) for a in est)
    pt, vt, Rt, wt = (np.asarray(a, dtype=np.float64) for a in truth)
    ok = (
        np.all(np.isfinite(p), axis=-1)
        & np.all(np.isfinite(v), axis=-1)
        & np.all(np.isfinite(R), axis=(-1, -2))
        & np.all(np.isfinite(w), axis=-1)
    )
    n = int(np.count_nonzero(ok))
    if n == 0:
        return dict(_NAN_ERRORS)
    ep = np.linalg.norm(p[ok] - pt[ok], axis=1)
    ev = np.linalg.norm(v[ok] - vt[ok], axis=1)
    dR = np.einsum("nji,njk->nik", Rt[ok], R[ok])
    cos = np.clip((np.trace(dR, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    ea = np.degrees(np.arccos(cos))
    ew = np.linalg.norm(w[ok] - wt[ok], axis=1)

    def rms(e: FloatArray) -> float:
        return float(np.sqrt(np.mean(e * e)))

    return {
        "n": n,
        "position_rms_m": rms(ep),
        "position_max_m": float(np.max(ep)),
        "velocity_rms_mps": rms(ev),
        "attitude_rms_deg": rms(ea),
        "omega_rms_radps": rms(ew),
    }


def estimate_errors(result: Any, outputs: list[StateEstimate]) -> dict[str, float | int]:
    """Errors of an observer's valid outputs against the recorded truth at the same ``t_ns``.

    ``result`` is a :class:`~vislog.sim.closed_loop.SimResult`; observer and recorder share the
    camera-rate grid, and outputs at other times are skipped. See :func:`error_stats`.
    """
    t_rec = np.asarray(result.t_ns, dtype=np.int64)
    valid = [o for o in outputs if o.valid]
    if not valid or t_rec.size == 0:
        return dict(_NAN_ERRORS)
    t_out = np.array([o.t_ns for o in valid], dtype=np.int64)
    idx = np.clip(np.searchsorted(t_rec, t_out), 0, t_rec.size - 1)
    match = t_rec[idx] == t_out
    sel = [o for o, m in zip(valid, match, strict=True) if m]
    if not sel:
        return dict(_NAN_ERRORS)
    j = idx[match]
    est = (
        np.array([o.p_w_b for o in sel]),
        np.array([o.v_w for o in sel]),
        np.array([o.R_w_b for o in sel]),
        np.array([o.omega_b for o in sel]),
    )
    return error_stats(est, (result.p_w_b[j], result.v_w[j], result.R_w_b[j], result.omega_b[j]))


def used_estimate_errors(result: Any) -> dict[str, float | int]:
    """Errors of the estimate the controller used (``SimResult.est_*``, predicted to the tick)."""
    return error_stats(
        (result.est_p_w_b, result.est_v_w, result.est_R_w_b, result.est_omega_b),
        (result.p_w_b, result.v_w, result.R_w_b, result.omega_b),
    )


def flight_summary(result: Any, setup: VisionSetup, *, kind: str, seed: int) -> dict[str, Any]:
    """The ``summary.json`` content of a run: touchdown, outcome, estimate errors, settings.

    ``estimate_error`` compares the observer's own outputs with the truth at the same instants
    (for ``truth``: the estimates the controller used); ``estimate_error_in_loop`` compares the
    estimate the controller actually used at each recorded instant (the last output, predicted
    to the control tick).
    """
    td = result.touchdown
    touchdown = None
    if td is not None:
        touchdown = {
            "time_s": float(td.time_s),
            "position_m": [float(v) for v in td.position_m],
            "vertical_speed_mps": float(td.vertical_speed_mps),
            "tilt_deg": float(td.tilt_deg),
            "horizontal_error_m": float(td.horizontal_error_m),
            "success": bool(td.success),
            "reason": str(td.reason),
        }
    in_loop = used_estimate_errors(result)
    own = in_loop if setup.vision is None else estimate_errors(result, setup.vision.outputs)
    cfg = setup.camera_config
    sc = result.scenario
    return {
        "touchdown": touchdown,
        "outcome": str(result.outcome),
        "success": bool(result.success),
        "observer": kind,
        "estimate_error": own,
        "estimate_error_in_loop": in_loop,
        "n_frames": len(result.t_ns),
        "n_observations": int(result.n_observations),
        "n_dropouts": int(result.n_dropouts),
        "simulation": {
            "observer": kind,
            "seed": int(seed),
            "noise_px": float(cfg.noise_px),
            "flow_noise_pxps": float(cfg.flow_sigma_pxps),
            "feature_dropout_prob": float(cfg.dropout_prob),
            "frame_dropout_prob": float(cfg.frame_dropout_prob),
            "camera_hz": float(cfg.rate_hz),
            "camera_f_px": float(cfg.camera.fx),
            "image_size_px": [int(cfg.camera.width), int(cfg.camera.height)],
            "pad_features": int(setup.pad.n_features),
            "duration_s": float(sc.duration_s),
            "start_offset_m": [float(v) for v in sc.start_offset_m],
            "p_d_m": [float(v) for v in sc.p_d_m],
            "psi0_rad": float(sc.psi0_rad),
        },
    }
