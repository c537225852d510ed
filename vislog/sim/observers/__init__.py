"""Observers of the closed loop: truth, pure vision, IMU-aided vision and a Kalman filter.

Every observer implements :class:`~vislog.sim.observers.base.Observer` (the contract of
:func:`vislog.sim.closed_loop.run_closed_loop`, ``docs/simulation-vision.md``):

- :mod:`~vislog.sim.observers.base`: :class:`StateEstimate`, :class:`Observer`,
  :class:`TruthObserver`, :func:`predict_estimate` and :class:`VisionObserverBase` (camera
  simulation, estimator call, logs of tracks and outputs);
- :mod:`~vislog.sim.observers.vision`: :class:`VisionObserver`, the paper's pure-vision loop;
- :mod:`~vislog.sim.observers.imu`: :class:`SimulatedImu` and :class:`ImuAidedObserver`;
- :mod:`~vislog.sim.observers.kalman`: :class:`KalmanObserver`, the vision estimates filtered;
- :mod:`~vislog.sim.observers.kalman_model`: :class:`ModelKalmanObserver`, the same with its
  attitude and rates filtered on the commanded moments
  (:mod:`~vislog.sim.observers.attitude_model`).

:func:`build_observer` makes any of them for a :class:`~vislog.sim.scenario.Scenario`, seeded.
Each module imports only ``base`` (``kalman`` also the IMU model, ``imu`` its attitude filter
:mod:`~vislog.sim.observers.ahrs`), so there is no import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.sim.camera_sim import (
    CameraSim,
    CameraSimConfig,
    MeasurementSource,
    MeasurementSourceFactory,
    make_reference,
)
from vislog.sim.dynamics import hover_state
from vislog.sim.observers.ahrs import AhrsGains
from vislog.sim.observers.attitude_model import (
    AttitudeFilterConfig,
    CommandedAcceleration,
    ModelAttitudeFilter,
)
from vislog.sim.observers.base import (
    Observer,
    StateEstimate,
    TruthObserver,
    VisionObserverBase,
    predict_estimate,
)
from vislog.sim.observers.imu import ImuAidedObserver, ImuConfig, SimulatedImu
from vislog.sim.observers.kalman import ConstantVelocityKalman, KalmanConfig, KalmanObserver
from vislog.sim.observers.kalman_model import ModelKalmanObserver
from vislog.sim.observers.vision import VisionObserver
from vislog.sim.pad import Pad, default_pad
from vislog.sim.params import HelicopterParams
from vislog.sim.plant import actuator_config
from vislog.sim.scenario import Scenario

__all__ = [
    "OBSERVER_KINDS",
    "AhrsGains",
    "AttitudeFilterConfig",
    "CommandedAcceleration",
    "ConstantVelocityKalman",
    "ImuAidedObserver",
    "ImuConfig",
    "KalmanConfig",
    "KalmanObserver",
    "ModelAttitudeFilter",
    "ModelKalmanObserver",
    "Observer",
    "SimulatedImu",
    "StateEstimate",
    "TruthObserver",
    "VisionObserver",
    "VisionObserverBase",
    "VisionSetup",
    "build_observer",
    "camera_config_from_scenario",
    "predict_estimate",
]

#: White acceleration of the ``kalman`` position filter about the commanded thrust's
#: (``kalman_position = "model"``), m/s² per sqrt(Hz) (``docs/simulation.md`` §9).
MODEL_ACCEL_STD_MPS2 = 0.3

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

    observer: Observer
    camera_config: CameraSimConfig
    reference: Reference
    pad: Pad
    vision: VisionObserverBase | None
    shadow_camera: CameraSim | None


def camera_config_from_scenario(
    scenario: Scenario,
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
    scenario: Scenario,
    *,
    seed: int,
    flow_noise_pxps: float | None = None,
    feature_dropout_prob: float = 0.0,
    pad: Pad | None = None,
    imu: ImuConfig | None = None,
    reference: Reference | None = None,
    measurement_source: MeasurementSourceFactory | None = None,
    design_params: HelicopterParams | None = None,
) -> VisionSetup:
    """Make the observer ``kind`` (:data:`OBSERVER_KINDS`) for a scenario, seeded.

    The camera and the IMU draw from independent streams spawned from ``seed``
    (:class:`numpy.random.SeedSequence`), so a seed gives the same camera noise whatever the
    observer. ``kalman`` uses the vision attitude (pure vision, filtered); the reference image
    is taken at the scenario's ``p_d_m`` and ``psi_d_rad`` unless ``reference`` is given (with
    pixels for the scenario's camera, e.g. a board reference's
    :meth:`~vislog.data.Reference.with_pixels`; ``vislog simulate --pad board.yaml``).

    With ``scenario.vision == "images"`` the camera of the vision observers is
    ``measurement_source(config, rng, pad, reference)`` (required then; the image-based source
    of :mod:`vislog.video.sim_camera`, which the core cannot import), drawing from the same
    seeded camera stream; ``truth`` keeps the point camera for the log's tracks.

    The ``imu`` observer's IMU is timed from the scenario (``imu_rate_hz``, the gyro's and the
    accelerometer's noise densities and bias random walks: :meth:`ImuConfig.from_densities`;
    its attitude from ``imu_attitude`` and the ``ahrs_*`` gains) unless ``imu`` is given; its
    attitude filter gets each frame's heading ``exposure_s / 2 + camera_latency_s`` after the
    frame's stamp.

    ``kalman`` with ``scenario.kalman_attitude == "model"`` is
    :class:`~vislog.sim.observers.kalman_model.ModelKalmanObserver`: its attitude filter's
    process model is ``design_params`` (default :class:`~vislog.sim.params.HelicopterParams`,
    the controller's default design model) behind the scenario's servo and rotor lags, stepped
    at the physics step from the hover trim at the start.
    """
    if kind not in OBSERVER_KINDS:
        raise ValueError(f"unknown observer {kind!r}; expected one of {', '.join(OBSERVER_KINDS)}")
    images = scenario.vision == "images" and kind != "truth"
    if images and measurement_source is None:
        raise ValueError(
            "vision = 'images' needs an image measurement source "
            "(vislog.video.sim_camera.image_measurement_source)"
        )
    pad = default_pad() if pad is None else pad
    cfg = camera_config_from_scenario(
        scenario, flow_noise_pxps=flow_noise_pxps, feature_dropout_prob=feature_dropout_prob
    )
    cam_seq, imu_seq = np.random.SeedSequence(int(seed)).spawn(2)
    cam_rng = np.random.default_rng(cam_seq)
    if reference is None:
        reference = make_reference(
            cfg.camera,
            pad,
            R_b_c=cfg.R_b_c,
            p_b_c=cfg.p_b_c,
            p_d_w=np.asarray(scenario.p_d_m, dtype=np.float64),
            yaw_d=float(scenario.psi_d_rad),
        )
    imu_cfg = _imu_config(scenario) if imu is None else imu
    vision: VisionObserverBase | None
    if kind == "truth":
        return VisionSetup(
            observer=TruthObserver(rate_hz=float(scenario.control_hz)),
            camera_config=cfg,
            reference=reference,
            pad=pad,
            vision=None,
            shadow_camera=CameraSim(cfg, cam_rng, pad=pad),
        )
    cam: MeasurementSource
    if images:
        assert measurement_source is not None
        cam = measurement_source(cfg, cam_rng, pad, reference)
    else:
        cam = CameraSim(cfg, cam_rng, pad=pad)
    if kind == "vision":
        vision = VisionObserver(cam, reference)
    elif kind == "imu":
        vision = ImuAidedObserver(
            cam,
            reference,
            SimulatedImu(imu_cfg, np.random.default_rng(imu_seq)),
            heading_delay_s=0.5 * scenario.exposure_s + scenario.camera_latency_s,
        )
    elif scenario.kalman_attitude == "model":
        vision = _model_kalman(cam, reference, scenario, design_params)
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


def _imu_config(scenario: Scenario) -> ImuConfig:
    """The ``imu`` observer's IMU as the scenario times it (:meth:`ImuConfig.from_densities`)."""
    return ImuConfig.from_densities(
        scenario.imu_rate_hz,
        scenario.gyro_noise_rad_s_rthz,
        scenario.gyro_bias_rw_rad_s2_rthz,
        accel_noise_mps2_rthz=scenario.accel_noise_mps2_rthz,
        accel_bias_rw_mps3_rthz=scenario.accel_bias_rw_mps3_rthz,
        attitude=scenario.imu_attitude,
        ahrs=AhrsGains(
            tilt_kp_per_s=scenario.ahrs_tilt_kp_per_s,
            tilt_ki_per_s2=scenario.ahrs_tilt_ki_per_s2,
            heading_kp_per_s=scenario.ahrs_heading_kp_per_s,
            heading_ki_per_s2=scenario.ahrs_heading_ki_per_s2,
        ),
    )


def _model_kalman(
    cam: MeasurementSource,
    reference: Reference,
    scenario: Scenario,
    design_params: HelicopterParams | None,
) -> ModelKalmanObserver:
    """The ``kalman`` observer with ``kalman_attitude = "model"``: its attitude filter on the
    commanded moments of ``design_params`` (default :class:`HelicopterParams`)."""
    design = HelicopterParams() if design_params is None else design_params
    _, u_trim = hover_state(scenario.start_p_w_b, scenario.psi0_rad, design)
    accel = CommandedAcceleration(
        design, actuator_config(scenario), scenario.physics_dt_ns, trim=u_trim.as_tuple()
    )
    position_model = scenario.kalman_position == "model"
    return ModelKalmanObserver(
        cam,
        reference,
        accel,
        KalmanConfig(accel_std_mps2=MODEL_ACCEL_STD_MPS2) if position_model else None,
        position_model=position_model,
    )
